"""The corpus cases, one module per stage; importing this package registers them all."""

from . import (  # noqa: F401
    c_io,
    c_io_formats,
    c_segmentation,
    c_classifier,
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
    c_viewer,
    c_flow,
    c_tissues,
)


# Cases that fail today carry an xfail mark (non-strict): name -> the reason. Empty: every case
# passes. A new case that documents a known, unfixed failure goes here with its reason.
from _harness import CASES  # noqa: E402

XFAIL: dict[str, str] = {}

for _name, _reason in XFAIL.items():
    CASES[_name].xfail = _reason
