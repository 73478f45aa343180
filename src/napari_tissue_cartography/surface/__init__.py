"""Surface meshing and mesh cleanup: marching cubes, smoothing, remeshing, holes, quality.

Every mesh made here is in µm, (Z, Y, X) axis order, voxel ``i`` at ``i * spacing + origin``
(see docs/conventions.md), with faces counter-clockwise seen from outside (normals point *out of
the object*).

What "outward" means for a scalar volume: the object is the region on one side of the level.
``inside="bright"`` (masks, probability maps, bright stains) takes the values above the level;
``inside="dark"`` the values below (a dark lumen in bright tissue); ``inside="auto"`` (default)
takes bool masks and float data within [0, 1] (probability maps) as bright inside, and for
other data treats the side holding most of the volume's border voxels as the outside, which
is right for any object that does not fill most of the border, bright or dark. Normals point from the object
into its surroundings: from high to low values for a bright object, from low to high for a
dark one.
"""

from ._cleanup import fill_small_holes, remove_small_components
from ._decimate import decimate
from ._height import height_map
from ._marching import marching_cubes
from ._quality import mesh_quality, triangle_quality
from ._refine import refine_to_signal
from ._remesh import remesh_isotropic
from ._shell import mesh_thin_shell
from ._smooth import smooth_taubin

__all__ = [
    "marching_cubes",
    "mesh_thin_shell",
    "smooth_taubin",
    "remesh_isotropic",
    "decimate",
    "remove_small_components",
    "fill_small_holes",
    "triangle_quality",
    "mesh_quality",
    "height_map",
    "refine_to_signal",
]
