"""The public API of napari_tissue_cartography, declared once.

``__init__.py`` loads these names lazily from this stub (``lazy_loader.attach_stub``, as
scikit-image does): importing the package is cheap, and each stage's module (with scipy,
libigl, numba, ...) is imported when one of its names is first used. Type checkers and IDEs
read this file as the package's interface.
"""

# the subpackages and modules, loaded on first attribute access (``ntc.transfer.transfer_qc``);
# ``as`` marks them re-exported for type checkers
from . import batch as batch
from . import calculus as calculus
from . import classifier as classifier
from . import cli as cli
from . import datasets as datasets
from . import demo as demo
from . import errors as errors
from . import flow as flow
from . import io as io
from . import measure as measure
from . import mesh as mesh
from . import pipeline as pipeline
from . import segmentation as segmentation
from . import surface as surface
from . import transfer as transfer
from . import types as types
from . import uv as uv
from . import viewer as viewer
from ._version import __version__
from .errors import (
    Cancelled,
    ComputationError,
    InputError,
    InputFileNotFoundError,
    InputWarning,
    OutputExistsError,
    TissueCartographyError,
)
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
    export_for_ilastik,
    n_frames,
    read_frames,
    read_ilastik,
    read_mesh,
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
    height_map,
    marching_cubes,
    mesh_quality,
    mesh_thin_shell,
    refine_to_signal,
    remesh_isotropic,
    remove_small_components,
    smooth_taubin,
    triangle_quality,
)
from .uv import (
    closest_vertices,
    cut_along_path,
    cut_along_paths,
    face_to_vertex,
    geodesic_path,
    normalize_uv,
    principal_poles,
    seam_paths,
    uv_atlas,
    uv_axis,
    uv_cylindrical,
    uv_disk,
    uv_from_seam,
    uv_from_seams,
    uv_quality,
    uv_spherical,
    uv_tube,
)
from ._project import project, project_vertices, uv_to_3d, vertex_field_to_uv
from ._curvature import curvature, thickness
from .transfer import plot_qc, propagate_uv, qc_table, rigid_align, transfer_qc, transfer_uv, transfer_with_report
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
from .batch import batch_project, console_progress, iter_batch_projection, transfer_meshes
from .io.zarr import open_movie
from .flow import area_rate, flow_maps, flow_movie, surface_velocity, velocity_curl, velocity_divergence
from .pipeline import MeshRecipe, mesh_from_volume, replay_session
from .classifier import PixelClassifier, load_pixel_classifier, predict_probabilities, train_pixel_classifier
from .classifier import PixelFeatures, compute_pixel_features

__all__ = [
    "__version__",
    "InputError",
    "TissueCartographyError",
    "InputFileNotFoundError",
    "OutputExistsError",
    "InputWarning",
    "ComputationError",
    "Cancelled",
    "Mesh",
    "Volume",
    "Projection",
    "read_volume",
    "read_ilastik",
    "n_frames",
    "read_obj",
    "read_mesh",
    "export_for_ilastik",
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
    "seam_paths",
    "cut_along_paths",
    "uv_from_seams",
    "uv_to_3d",
    "project",
    "project_vertices",
    "vertex_field_to_uv",
    "height_map",
    "refine_to_signal",
    "curvature",
    "thickness",
    "transfer_uv",
    "transfer_with_report",
    "propagate_uv",
    "rigid_align",
    "transfer_qc",
    "qc_table",
    "plot_qc",
    "batch_project",
    "console_progress",
    "open_movie",
    "surface_velocity",
    "velocity_divergence",
    "velocity_curl",
    "area_rate",
    "flow_maps",
    "flow_movie",
    "iter_batch_projection",
    "transfer_meshes",
    "MeshRecipe",
    "mesh_from_volume",
    "replay_session",
    "read_frames",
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
    "PixelClassifier",
    "train_pixel_classifier",
    "predict_probabilities",
    "load_pixel_classifier",
    "PixelFeatures",
    "compute_pixel_features",
]
