"""Measuring on a projection with the map's distortion corrected, and mapping between 2D and 3D.

A cartographic projection is an (H, W) image of the UV plane; its ``positions`` map
(3, H, W) gives the 3D point (µm, Z, Y, X) of every pixel. Everything here is computed from
that map (or, optionally, from the mesh that made it), so what is measured in 2D is true in 3D:

* distortion: :func:`area_factor` (µm² of tissue per pixel), :func:`metric_tensor` (the
  induced metric g = JᵀJ), :func:`angle_distortion` (σ1/σ2 of the Jacobian, 1 = conformal),
  :func:`pixel_jacobian`, and per face / per vertex for a mesh, :func:`mesh_distortion`;
* measurements: :func:`measure_labels` (true area, perimeter, centroid, orientation,
  anisotropy and intensities of the labels of a 2D segmentation), :func:`path_length_3d`;
* 2D ↔ 3D: :func:`points_to_3d`, :func:`tracks_to_3d`, :func:`points_3d_to_uv`,
  :func:`labels_to_vertex_values`, :func:`uv_to_pixel`, :func:`pixel_to_uv`.

Pixel coordinates are (row, col) = (i, j), as napari's Points and Shapes store them for a 2D
image. The UV grid conventions (``docs/conventions.md``, :mod:`._grid`): ``grid="center"``: pixel (i, j)
is u = (j + 0.5) / W, v = 1 - (i + 0.5) / H; ``grid="btc"``: u = j / (W - 1),
v = 1 - i / (H - 1).
"""

from __future__ import annotations

from ._common import pixel_to_uv, uv_to_pixel, vertex_uv
from ._distortion import angle_distortion, area_factor, mesh_distortion, metric_tensor, pixel_jacobian
from ._labels import measure_labels, path_length_3d
from ._points import labels_to_vertex_values, points_3d_to_uv, points_to_3d, tracks_to_3d

__all__ = [
    "pixel_jacobian",
    "metric_tensor",
    "area_factor",
    "angle_distortion",
    "mesh_distortion",
    "measure_labels",
    "path_length_3d",
    "points_to_3d",
    "tracks_to_3d",
    "points_3d_to_uv",
    "labels_to_vertex_values",
    "uv_to_pixel",
    "pixel_to_uv",
    "vertex_uv",
]
