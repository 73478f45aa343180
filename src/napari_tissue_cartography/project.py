"""PLACEHOLDER: being written (replace this whole file)."""


def uv_to_3d(*args, **kwargs):
    raise NotImplementedError("uv_to_3d")


def project(*args, **kwargs):
    raise NotImplementedError("project")


def project_vertices(*args, **kwargs):
    raise NotImplementedError("project_vertices")
