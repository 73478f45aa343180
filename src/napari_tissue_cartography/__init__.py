"""napari-tissue-cartography: tissue cartography for napari and Python.

Segment the surface of a curved tissue in a 3D/4D microscopy volume, mesh it, unwrap it to a
UV map, project the volume onto the UV plane in several layers along the normals, carry the
map through a time-lapse, and measure in 2D with the map's distortion corrected.

All public names live here and import without Qt or napari::

    import napari_tissue_cartography as ntc

Coordinates: volumes are (C, Z, Y, X); ``spacing`` is µm per voxel (Z, Y, X); mesh vertices
are µm in (Z, Y, X) order with voxel ``i`` at ``i * spacing``; UVs live in the unit square.
"""

from ._version import __version__
from .errors import InputError, InputFileNotFoundError, InputWarning, OutputExistsError, TissueCartographyError
from .types import Mesh, Projection, Volume
from .mesh import (
    boundary_loops,
    connected_components,
    face_areas,
    largest_component,
    mesh_hash,
    orient_outward,
    remove_unreferenced_vertices,
    split_seams,
    surface_area,
    vertex_normals,
)
from .io import (
    n_frames,
    read_ilastik,
    read_obj,
    read_projection,
    read_volume,
    write_obj,
    write_projection,
    write_projection_btc,
    write_table,
)
from .segmentation import segment
from .segmentation import downsample
from .surface import (
    decimate,
    fill_small_holes,
    marching_cubes,
    mesh_quality,
    mesh_thin_shell,
    remesh_isotropic,
    remove_small_components,
    smooth_taubin,
    triangle_quality,
)
from .uv import (
    closest_vertices,
    cut_along_path,
    face_to_vertex,
    geodesic_path,
    normalize_uv,
    principal_poles,
    uv_atlas,
    uv_axis,
    uv_cylindrical,
    uv_disk,
    uv_from_seam,
    uv_quality,
    uv_spherical,
    uv_tube,
)
from .project import project, project_vertices, uv_to_3d
from .transfer import plot_qc, propagate_uv, qc_table, rigid_align, transfer_qc, transfer_uv
from .measure import (
    angle_distortion,
    area_factor,
    labels_to_vertex_values,
    measure_labels,
    mesh_distortion,
    metric_tensor,
    path_length_3d,
    pixel_jacobian,
    pixel_to_uv,
    points_3d_to_uv,
    points_to_3d,
    tracks_to_3d,
    uv_to_pixel,
)
from .calculus import (
    pixel_field_to_vertices,
    surface_curl,
    surface_divergence,
    surface_gradient,
    tangent_normal_split,
    uv_field_to_3d,
)
from .batch import batch_project, iter_batch_projection, transfer_meshes
from . import datasets

__all__ = [
    "__version__",
    "InputError",
    "TissueCartographyError",
    "InputFileNotFoundError",
    "OutputExistsError",
    "InputWarning",
    "Mesh",
    "Volume",
    "Projection",
    "read_volume",
    "read_ilastik",
    "n_frames",
    "read_obj",
    "write_obj",
    "write_projection",
    "write_projection_btc",
    "read_projection",
    "write_table",
    "segment",
    "marching_cubes",
    "mesh_quality",
    "mesh_thin_shell",
    "smooth_taubin",
    "remesh_isotropic",
    "decimate",
    "remove_small_components",
    "fill_small_holes",
    "triangle_quality",
    "downsample",
    "uv_quality",
    "uv_atlas",
    "uv_disk",
    "uv_from_seam",
    "uv_tube",
    "uv_axis",
    "uv_cylindrical",
    "uv_spherical",
    "normalize_uv",
    "face_to_vertex",
    "closest_vertices",
    "principal_poles",
    "geodesic_path",
    "cut_along_path",
    "uv_to_3d",
    "project",
    "project_vertices",
    "transfer_uv",
    "propagate_uv",
    "rigid_align",
    "transfer_qc",
    "qc_table",
    "plot_qc",
    "batch_project",
    "iter_batch_projection",
    "transfer_meshes",
    "area_factor",
    "measure_labels",
    "surface_gradient",
    "surface_divergence",
    "surface_curl",
    "tangent_normal_split",
    "uv_field_to_3d",
    "pixel_field_to_vertices",
    "metric_tensor",
    "angle_distortion",
    "mesh_distortion",
    "pixel_jacobian",
    "path_length_3d",
    "points_to_3d",
    "tracks_to_3d",
    "points_3d_to_uv",
    "labels_to_vertex_values",
    "uv_to_pixel",
    "pixel_to_uv",
    "boundary_loops",
    "connected_components",
    "face_areas",
    "largest_component",
    "mesh_hash",
    "orient_outward",
    "remove_unreferenced_vertices",
    "split_seams",
    "surface_area",
    "vertex_normals",
    "datasets",
]
