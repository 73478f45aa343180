"""UV maps: computed parametrisations, seams and cuts, and the quality of a map.

Every function here is pure: it returns a new :class:`~napari_tissue_cartography.types.Mesh`
with ``uv`` and ``uv_faces`` set and leaves ``vertices`` and ``faces`` of the input as they
are. A seam (a cut through a closed surface, the wrap of a cylindrical map, a chart border)
never changes ``faces``: it is expressed through ``uv_faces``, where a vertex on the seam has
several UV copies.

Every map is normalised into the unit square with its aspect ratio kept (physical
proportions: a cylinder of radius r and length L becomes a 2πr : L rectangle), centred.

Orientation. Disk, seam and tube maps are counter-clockwise in UV for the faces' winding, so
a mesh oriented outward (see :func:`~napari_tissue_cartography.mesh.orient_outward`) is seen
from outside. Axis-aligned projections follow the image convention (u along the image
columns, v up), like napari shows the volume. Cylindrical and spherical maps are seen from
outside the axis whatever the winding. Mirrored maps are legal everywhere;
:func:`uv_quality` counts flipped triangles relative to the majority orientation.

Maps (one private module per family)
----
- :func:`uv_disk`: a disk-topology surface (one boundary loop) with libigl: harmonic, LSCM,
  ARAP or SLIM, the boundary free (not for harmonic), on a circle or on a square;
- :func:`uv_from_seam`: a closed genus-0 surface cut open along a vertex path
  (:func:`geodesic_path` through points snapped with :func:`closest_vertices`, or between
  the :func:`principal_poles`), then
  :func:`uv_disk`; the cut itself is :func:`cut_along_path`;
- :func:`uv_from_seams`: several seams (:func:`seam_paths` from points picked on the surface,
  joined into one tree) cut with :func:`cut_along_paths`, then :func:`uv_disk`'s solvers
  (:data:`DISK_METHODS`) and boundaries (:data:`DISK_BOUNDARIES`);
- :func:`uv_tube`: a tube (two boundary loops, or closed with two caps) to a rectangle;
- :func:`uv_axis`, :func:`uv_cylindrical`, :func:`uv_spherical`: the projections of btc's
  Blender workflow (view / cylinder / sphere projection), with proper seams and poles;
- :func:`uv_atlas`: an automatic multi-chart atlas with xatlas, or packing of existing charts.

Bad input raises :class:`~napari_tissue_cartography.errors.InputError` naming the argument
(including a mesh whose winding is inconsistent: fix it with
:func:`~napari_tissue_cartography.mesh.orient_consistently`); a solver that fails or returns
non-finite UVs raises :class:`~napari_tissue_cartography.errors.ComputationError`.
"""

from ._atlas import ATLAS_WARN_FACES, uv_atlas
from ._common import DISK_BOUNDARIES, DISK_METHODS, normalize_uv
from ._disk import uv_disk
from ._projections import uv_axis, uv_cylindrical, uv_spherical
from ._quality import face_to_vertex, uv_quality
from ._seam import closest_vertices, cut_along_path, geodesic_path, principal_poles, uv_from_seam
from ._seams import cut_along_paths, seam_paths, seam_uv_edges, uv_from_seams
from ._tube import uv_tube

__all__ = [
    "uv_quality",
    "face_to_vertex",
    "normalize_uv",
    "uv_disk",
    "closest_vertices",
    "principal_poles",
    "geodesic_path",
    "cut_along_path",
    "uv_from_seam",
    "seam_paths",
    "cut_along_paths",
    "uv_from_seams",
    "seam_uv_edges",
    "DISK_METHODS",
    "DISK_BOUNDARIES",
    "uv_tube",
    "uv_axis",
    "uv_cylindrical",
    "uv_spherical",
    "uv_atlas",
    "ATLAS_WARN_FACES",
]
