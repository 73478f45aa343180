"""PLACEHOLDER: being written (replace this whole file)."""


def uv_quality(*args, **kwargs):
    raise NotImplementedError("uv_quality")
