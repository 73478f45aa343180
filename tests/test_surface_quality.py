"""Triangle quality and the mesh quality report."""

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography import surface as S
from napari_tissue_cartography.mesh import signed_volume, surface_area
from _surface_shared import SPACING, ellipsoid_area, ellipsoid_g, grid_um, mc_sphere, sphere_checks, sphere_sdf


def test_mesh_quality_topology_cases():
    # torus: genus 1
    sp = np.array([0.5, 0.5, 0.5])
    z, y, x = grid_um((24, 56, 56), sp)
    R, rr = 9.0, 3.0
    q = np.sqrt((np.sqrt((y - 14) ** 2 + (x - 14) ** 2) - R) ** 2 + (z - 6) ** 2)
    torus = ntc.marching_cubes((rr - q).astype(np.float32), 0.0, spacing=sp)
    rep = S.mesh_quality(torus)
    assert rep["genus"] == 1 and rep["euler_characteristic"] == 0 and rep["closed"] and rep["outward"]
    # a single triangle and a flipped copy of a sphere
    tri = ntc.Mesh([[0, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1, 2]])
    rt = S.mesh_quality(tri)
    assert rt["n_boundary_loops"] == 1 and rt["genus"] == 0 and not rt["closed"]
    assert rt["quality_min"] == pytest.approx(2 * (np.sqrt(2) - 1), rel=1e-9)  # right isoceles 2r/R
    m, _, _ = mc_sphere()
    flipped = ntc.Mesh(m.vertices, m.faces[:, ::-1])
    assert not S.mesh_quality(flipped)["outward"] and S.mesh_quality(flipped)["oriented"]
    mixed = m.faces.copy()
    mixed[:10] = mixed[:10, ::-1]
    assert not S.mesh_quality(ntc.Mesh(m.vertices, mixed))["oriented"]
    # non-manifold edge: three triangles on one edge
    nm = ntc.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], [[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    rn = S.mesh_quality(nm)
    assert not rn["edge_manifold"] and rn["n_nonmanifold_edges"] == 1
    # equilateral triangle: quality 1 in both measures
    eq = np.array([[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0]])
    for meas in ("radius_ratio", "area_edge"):
        assert S.triangle_quality(eq, [[0, 1, 2]], meas)[0] == pytest.approx(1.0)


def test_mesh_quality_with_unreferenced_vertices(shared_data):
    from napari_tissue_cartography.io import read_obj

    # btc's Drosophila UV mesh has one vertex no face uses (was an IndexError in the manifold check)
    m = read_obj(shared_data / "drosophila" / "Drosophila_CAAX-mCherry_mesh_uv.obj")
    q = S.mesh_quality(m)
    assert q["n_unreferenced_vertices"] == 1 and q["n_vertices"] == m.n_vertices
    assert q["closed"] and q["genus"] == 0 and q["vertex_manifold"] and q["edge_manifold"] and q["outward"]
    # the same report as for the mesh without that vertex, but for the vertex counts
    from napari_tissue_cartography.mesh import remove_unreferenced_vertices

    q2 = S.mesh_quality(remove_unreferenced_vertices(m)[0])
    assert {k: v for k, v in q.items() if k not in ("n_vertices", "n_unreferenced_vertices")} == {
        k: v for k, v in q2.items() if k not in ("n_vertices", "n_unreferenced_vertices")}
    # unreferenced vertices anywhere (first, middle, last) in a small mesh
    sph, _, _ = mc_sphere()
    v = np.vstack([[[1e3, 1e3, 1e3]], sph.vertices, [[5.0, 5.0, 5.0]]])
    qs = S.mesh_quality(ntc.Mesh(v, sph.faces + 1))
    assert qs["n_unreferenced_vertices"] == 2 and qs["closed"] and qs["vertex_manifold"] and qs["genus"] == 0
