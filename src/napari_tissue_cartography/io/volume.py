"""PLACEHOLDER: being written (replace this whole file)."""


def read_volume(*args, **kwargs):
    raise NotImplementedError("read_volume")


def read_ilastik(*args, **kwargs):
    raise NotImplementedError("read_ilastik")
