"""PLACEHOLDER: being written (replace this whole file)."""


def write_projection(*args, **kwargs):
    raise NotImplementedError("write_projection")


def write_projection_btc(*args, **kwargs):
    raise NotImplementedError("write_projection_btc")
