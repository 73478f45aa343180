"""File formats: Wavefront OBJ meshes, tif / h5 / ilastik volumes and movies, projection tifs."""

from ._files import write_table
from .obj import read_obj, write_obj
from .mesh import read_mesh
from .ilastik import export_for_ilastik
from .volume import n_frames, read_ilastik, read_volume
from .movie import is_ilastik_export, read_frames
from .projection import projection_paths, read_projection, write_projection, write_projection_btc

__all__ = ["read_obj", "write_obj", "read_mesh", "export_for_ilastik", "read_volume", "read_ilastik", "write_projection", "write_projection_btc",
    "read_projection", "projection_paths", "write_table", "n_frames", "read_frames", "is_ilastik_export"]
