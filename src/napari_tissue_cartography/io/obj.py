"""PLACEHOLDER: being written (replace this whole file)."""


def read_obj(*args, **kwargs):
    raise NotImplementedError("read_obj")


def write_obj(*args, **kwargs):
    raise NotImplementedError("write_obj")
