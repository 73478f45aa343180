"""Bad input of the tissue additions: projection maps written as their own tifs, open sheets."""

from __future__ import annotations

import numpy as np
from _harness import case

from ._common import InputError, ntc, projection


@case("io", raises=(InputError, r"metadata\['maps'\].*shape"))
def write_projection_map_of_wrong_shape(tmp):
    p = projection(8)
    p.metadata["maps"] = {"thickness": np.zeros((5, 5), np.float32)}
    ntc.write_projection(p, tmp / "p.tif")


@case("io", raises=(InputError, r"metadata\['maps'\] name"))
def write_projection_map_name_not_a_file_name(tmp):
    p = projection(8)
    p.metadata["maps"] = {"a/b": np.zeros((8, 8), np.float32)}
    ntc.write_projection(p, tmp / "p.tif")


@case("io", raises=(InputError, r"p_thickness\.tif.*missing map"))
def read_projection_map_file_missing(tmp):
    p = projection(8)
    p.metadata["maps"] = {"thickness": np.ones((8, 8), np.float32)}
    paths = ntc.write_projection(p, tmp / "p.tif")
    paths["maps/thickness"].unlink()
    ntc.read_projection(tmp / "p.tif")


@case("meshing", raises=(InputError, r"poisson.*open"))
def thin_shell_poisson_on_an_open_sheet(tmp):
    from napari_tissue_cartography.surface import mesh_thin_shell

    m = np.zeros((12, 16, 16), bool)
    m[5:8] = True  # a slab the volume border cuts: an open sheet
    mesh_thin_shell(m, (1.0, 1.0, 1.0), method="poisson")


@case("meshing", raises=(InputError, r"open_at_border.*True or False"))
def mesh_recipe_open_at_border_not_bool(tmp):
    from napari_tissue_cartography.pipeline import MeshRecipe

    MeshRecipe(open_at_border="yes")
