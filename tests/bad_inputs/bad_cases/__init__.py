"""The corpus cases, one module per stage; importing this package registers them all."""

from . import (  # noqa: F401
    c_io,
    c_segmentation,
    c_meshing,
    c_cleanup,
    c_mesh_utils,
    c_uv,
    c_projection,
    c_transfer,
    c_batch,
    c_measurement,
    c_calculus,
    c_writers,
    c_cli,
    c_types,
)
