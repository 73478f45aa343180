"""The napari side of napari-tissue-cartography: the public viewer API, the npe2 reader, writers,
sample data and dock widgets.

Importing this subpackage imports napari (and Qt, for the widgets); the core package does not.
The viewer API is every widget action as a function of a viewer, for scripted sessions
(docs/scripting.md)::

    from napari_tissue_cartography import viewer as ntv

    ntv.load_volume(viewer, "embryo.tif")
    (surface,) = ntv.mesh_volume(viewer, viewer.layers["embryo"], sigma=2.0)
    ntv.compute_uv(viewer, surface, method="sphere")
    ntv.project_to_layers(viewer, viewer.layers["embryo"], surface, size=512, offsets=(-2, 0, 2))

Every parameter after the viewer and the layers is keyword-only; each function returns the
layers it added or updated.
"""

from ._api import (
    add_seam_points_layer,
    compute_flow,
    compute_uv,
    load_sample,
    load_volume,
    mesh_volume,
    pick_on_surface,
    project_to_layers,
    projection_of,
    save_results,
    segment_preview,
    shade_vertices,
    show_pipeline,
)
from ._measure import annotations_to_3d, measure_movie_labels
from ._steps import SEGMENT_METHODS, SURFACE_KINDS, UV_METHODS, parse_offsets, uv_distortion
from ._transfer import transfer_surfaces

__all__ = [
    "load_sample",
    "load_volume",
    "segment_preview",
    "mesh_volume",
    "compute_uv",
    "add_seam_points_layer",
    "pick_on_surface",
    "project_to_layers",
    "shade_vertices",
    "save_results",
    "projection_of",
    "measure_movie_labels",
    "annotations_to_3d",
    "show_pipeline",
    "compute_flow",
    "transfer_surfaces",
    "parse_offsets",
    "uv_distortion",
    "UV_METHODS",
    "SEGMENT_METHODS",
    "SURFACE_KINDS",
]
