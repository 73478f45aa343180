"""PLACEHOLDER: being written (replace this whole file)."""


def area_factor(*args, **kwargs):
    raise NotImplementedError("area_factor")


def measure_labels(*args, **kwargs):
    raise NotImplementedError("measure_labels")
