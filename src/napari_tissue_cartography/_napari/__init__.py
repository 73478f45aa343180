"""The napari side of napari-tissue-cartography: readers, writers, sample data, dock widgets.

Importing this subpackage imports napari (and Qt, for the widgets); the core package does not.
The scripting functions (each widget action as a function of a viewer) are re-exported here::

    from napari_tissue_cartography._napari import load_volume, mesh_volume, compute_uv, project_to_layers
"""

from .scripting import (
    add_seam_points_layer,
    compute_uv,
    load_sample,
    load_volume,
    mesh_volume,
    parse_offsets,
    project_to_layers,
    save_results,
    segment_preview,
    shade_vertices,
    show_pipeline,
    uv_distortion,
)

__all__ = [
    "add_seam_points_layer",
    "compute_uv",
    "load_sample",
    "load_volume",
    "mesh_volume",
    "parse_offsets",
    "project_to_layers",
    "save_results",
    "segment_preview",
    "shade_vertices",
    "show_pipeline",
    "uv_distortion",
]
