"""PLACEHOLDER: being written (replace this whole file)."""


def segment(*args, **kwargs):
    raise NotImplementedError("segment")
