"""Isotropic remeshing and decimation."""

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography import surface as S
from napari_tissue_cartography.mesh import signed_volume, surface_area
from _surface_shared import SPACING, ellipsoid_area, ellipsoid_g, grid_um, mc_sphere, sphere_checks, sphere_sdf


def test_remesh_isotropic_good_triangles_on_sphere():
    m, c, r = mc_sphere()
    q0 = S.mesh_quality(m)
    L = 1.2
    out = S.remesh_isotropic(m, L)
    q = S.mesh_quality(out)
    assert q0["quality_min"] < 0.1  # marching cubes slivers to fix
    assert q["quality_min"] > 0.4 and q["quality_mean"] > 0.9 and q["frac_quality_below_0_5"] < 0.005
    assert q["edge_mean"] == pytest.approx(L, rel=0.15)
    assert q["closed"] and q["genus"] == 0 and q["outward"] and q["edge_manifold"] and q["vertex_manifold"]
    assert np.abs(np.linalg.norm(out.vertices - c, axis=1) - r).max() < 0.25 * SPACING.min()
    with pytest.raises(ntc.InputError, match="longer edge"):
        S.remesh_isotropic(m, 1e-4)
    # refining (target below the input's edge length) also works
    fine = S.remesh_isotropic(out, 0.6, iterations=4)
    qf = S.mesh_quality(fine)
    assert qf["edge_mean"] == pytest.approx(0.6, rel=0.15) and qf["quality_min"] > 0.3 and qf["closed"]


@pytest.mark.parametrize("method", ["pymeshlab", "gpytoolbox"])
def test_remesh_optional_backends(method):
    pytest.importorskip(method)
    m, c, r = mc_sphere()
    out = S.remesh_isotropic(m, 1.2, method=method)
    q = S.mesh_quality(out)
    assert q["closed"] and q["genus"] == 0 and q["outward"] and q["quality_mean"] > 0.9
    assert q["edge_mean"] == pytest.approx(1.2, rel=0.2)


def test_remesh_open_surface_keeps_boundary():
    m, c, r = mc_sphere()
    cut = m.vertices[m.faces].mean(axis=1)[:, 0] < c[0] + 4.0
    from napari_tissue_cartography.mesh import submesh

    cap = submesh(m, cut)
    out = S.remesh_isotropic(cap, 1.2)
    q = S.mesh_quality(out)
    assert q["n_boundary_loops"] == 1 and q["genus"] == 0 and q["n_components"] == 1
    assert q["quality_mean"] > 0.85
    assert np.abs(np.linalg.norm(out.vertices - c, axis=1) - r).max() < 0.25 * SPACING.min()
    # the open cap keeps its outward orientation (no closed-volume test applies)
    assert np.einsum("ij,ij->i", out.normals, out.vertices - c).min() > 0
    dec = S.decimate(cap, 300)
    assert np.einsum("ij,ij->i", dec.normals, dec.vertices - c).min() > 0


def test_decimate_methods():
    import importlib.util

    m, c, r = mc_sphere()
    methods = ["igl", "qslim", "auto"]
    if importlib.util.find_spec("fast_simplification"):  # optional extra
        methods.append("fast_simplification")
    for method in methods:
        d = S.decimate(m, 1000, method=method)
        assert abs(d.n_faces - 1000) <= 20
        q = S.mesh_quality(d)
        assert q["closed"] and q["outward"] and q["genus"] == 0
        assert np.abs(np.linalg.norm(d.vertices - c, axis=1) - r).max() < 0.1 * r


def folded_sheet(n=20):
    """A flat manifold grid sheet with one extra triangle folded back (180 degrees) over a
    border edge, lying on the sheet."""
    y, x = np.mgrid[:n, :n].astype(float)
    v = np.stack([np.zeros(n * n), y.ravel(), x.ravel()], 1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    f = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    v = np.vstack([v, [[0.0, 1.0, 5.5]]])
    f = np.vstack([f, [[idx[0, 6], idx[0, 5], len(v) - 1]]])
    return ntc.Mesh(v, f)


def test_folded_triangle_is_refused_before_libigl_collapses():
    m = folded_sheet()
    q = S.mesh_quality(m)
    assert q["edge_manifold"] and q["vertex_manifold"] and q["oriented"] and q["n_boundary_loops"] == 1
    for method in ("igl", "qslim"):
        with pytest.raises(ntc.InputError, match="folded back flat"):
            S.decimate(m, 100, method=method)
    with pytest.raises(ntc.InputError, match="folded back flat"):
        S.remesh_isotropic(m, 1.5)
    # without the fold both run and keep the sheet
    flat = ntc.Mesh(m.vertices[:-1], m.faces[:-1])
    assert abs(S.decimate(flat, 100).n_faces - 100) <= 2
    assert S.mesh_quality(S.remesh_isotropic(flat, 1.5))["n_boundary_loops"] == 1


def test_remesh_growth_is_bounded(monkeypatch):
    from napari_tissue_cartography.surface import _remesh

    m, _, _ = mc_sphere()
    real = _remesh._split_long

    def runaway(v, f, max_len):  # a split step that keeps adding faces
        v2, f2, n = real(v, f, 0.0)
        return v2, f2, n

    monkeypatch.setattr(_remesh, "_split_long", runaway)
    from napari_tissue_cartography.errors import ComputationError

    with pytest.raises(ComputationError, match="grew to"):
        S.remesh_isotropic(m, 1.2, iterations=20)


def test_remesh_target_longer_than_the_mesh_names_the_size():
    m, c, r = mc_sphere()
    # the old code returned a 2-face "sphere"
    with pytest.raises(ntc.InputError, match=r"target_edge_length: 1000 µm is too long for this mesh \(area 1514 µm², extent 21.99 x"):
        S.remesh_isotropic(m, 1000.0)
    for bad in (float("nan"), -1.0, 0.0, "long"):
        with pytest.raises(ntc.InputError, match="target_edge_length"):
            S.remesh_isotropic(m, bad)
    with pytest.raises(ntc.InputError, match="iterations"):
        S.remesh_isotropic(m, 1.2, iterations=float("nan"))


def test_decimate_nan_target_raises_input_error():
    m, _, _ = mc_sphere()
    for bad in (float("nan"), 2.5, 3, "many"):
        with pytest.raises(ntc.InputError, match="target_faces"):
            S.decimate(m, bad)
    with pytest.raises(ntc.InputError, match="method"):
        S.decimate(m, 100, method="magic")


def test_avg_edge_length_matches_the_half_edge_mean():
    import igl

    m, _, _ = mc_sphere()
    e = m.vertices[m.faces[:, [1, 2, 0]]] - m.vertices[m.faces]
    assert igl.avg_edge_length(m.vertices, m.faces) == pytest.approx(np.linalg.norm(e, axis=2).mean(), rel=1e-12)
    from napari_tissue_cartography._geometry import vertex_adjacency
    from napari_tissue_cartography.surface._remesh import _adjacency

    a, b = _adjacency(m.n_vertices + 3, m.faces), vertex_adjacency(m.n_vertices + 3, m.faces)
    assert a.shape == b.shape and (a != b).nnz == 0
