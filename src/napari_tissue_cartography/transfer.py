"""PLACEHOLDER: being written (replace this whole file)."""


def transfer_uv(*args, **kwargs):
    raise NotImplementedError("transfer_uv")
