"""Small components and holes."""

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography import surface as S
from napari_tissue_cartography.mesh import signed_volume, surface_area
from _surface_shared import SPACING, ellipsoid_area, ellipsoid_g, grid_um, mc_sphere, sphere_checks, sphere_sdf


def test_remove_small_components_and_fill_holes():
    a = sphere_sdf(center=(19.3, 15.1, 14.8), r=9.0)
    b = sphere_sdf(center=(19.3, 15.1, 14.8), r=2.0)
    vol = np.maximum(np.minimum(a, -b), sphere_sdf(center=(30.0, 27.0, 27.0), r=2.0))
    m = ntc.marching_cubes(vol, 0.0, spacing=SPACING)  # big hollow sphere + cavity + a speck
    assert S.mesh_quality(m)["n_components"] == 3
    big = S.remove_small_components(m, min_area=100.0)
    assert S.mesh_quality(big)["n_components"] == 1
    assert S.mesh_quality(S.remove_small_components(m, min_faces=10))["n_components"] == 3
    with pytest.raises(ntc.InputError, match="no component"):
        S.remove_small_components(m, min_faces=10**7)
    # punch two holes and fill them
    m1, c, r = mc_sphere()
    centres = m1.vertices[m1.faces].mean(axis=1)
    holes = (np.linalg.norm(centres - (c + (r, 0, 0)), axis=1) < 1.5) | (
        np.linalg.norm(centres - (c - (0, r, 0)), axis=1) < 1.0
    )
    from napari_tissue_cartography.mesh import submesh

    holed = submesh(m1, ~holes)
    qh = S.mesh_quality(holed)
    assert qh["n_boundary_loops"] == 2 and not qh["closed"]
    filled = S.fill_small_holes(holed, max_hole_edges=200)
    qf = S.mesh_quality(filled)
    assert qf["closed"] and qf["genus"] == 0 and qf["oriented"] and qf["outward"] and qf["edge_manifold"]
    assert qf["area"] == pytest.approx(4 * np.pi * r * r, rel=0.01)
    assert S.mesh_quality(S.fill_small_holes(holed, max_hole_edges=3))["n_boundary_loops"] == 2
