"""PLACEHOLDER: being written (replace this whole file)."""


def marching_cubes(*args, **kwargs):
    raise NotImplementedError("marching_cubes")


def mesh_quality(*args, **kwargs):
    raise NotImplementedError("mesh_quality")
