"""PLACEHOLDER: being written (replace this whole file)."""


def surface_gradient(*args, **kwargs):
    raise NotImplementedError("surface_gradient")


def surface_divergence(*args, **kwargs):
    raise NotImplementedError("surface_divergence")


def surface_curl(*args, **kwargs):
    raise NotImplementedError("surface_curl")
