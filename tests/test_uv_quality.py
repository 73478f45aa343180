"""Tests of uv._quality (uv_quality, face_to_vertex) and uv._common (normalize_uv)."""

from __future__ import annotations

import numpy as np
import pytest

from napari_tissue_cartography import uv as U
from napari_tissue_cartography.types import InputError, Mesh
from _uv_meshes import plane_grid


def test_quality_identity_and_affine_stretch():
    m = plane_grid()
    yx = m.vertices[:, 1:]
    ident = m.copy(uv=yx[:, ::-1] / 10.0, uv_faces=m.faces)  # u = X, v = Y: an isometry
    q = U.uv_quality(ident)
    assert q["n_flipped"] == 0 and not q["mirrored"]
    np.testing.assert_allclose(q["conformal_distortion_per_face"], 1.0, atol=1e-12)
    np.testing.assert_allclose(q["area_distortion_per_face"], 0.0, atol=1e-12)
    assert q["uv_per_um"] == pytest.approx(0.1)
    # an affine stretch by 3 along u: sigma1/sigma2 = 3 everywhere, no area distortion
    st = m.copy(uv=np.stack([3 * yx[:, 1], yx[:, 0]], 1) / 30.0, uv_faces=m.faces)
    q = U.uv_quality(st)
    np.testing.assert_allclose(q["conformal_distortion_per_face"], 3.0, rtol=1e-12)
    assert q["conformal_mean"] == pytest.approx(3.0) and q["conformal_p95"] == pytest.approx(3.0)
    np.testing.assert_allclose(q["area_distortion_per_face"], 0.0, atol=1e-12)
    # a mirrored map is legal: no flipped triangles, reported as mirrored
    mir = m.copy(uv=np.stack([-yx[:, 1], yx[:, 0]], 1), uv_faces=m.faces)
    q = U.uv_quality(mir)
    assert q["mirrored"] and q["n_flipped"] == 0


def test_quality_area_ratio_of_two_scaled_halves():
    # left half of the plane mapped at scale 1, right half at scale 2 (separate charts):
    # shares of UV area are 1/5 and 4/5 of halves with equal 3D area -> r = 2/5 and 8/5
    m = plane_grid(nx=10, ny=4)
    cen = m.vertices[m.faces].mean(1)
    right = cen[:, 2] > 5
    uv_left = m.vertices[:, [2, 1]]
    uv_right = m.vertices[:, [2, 1]] * 2 + np.array([20.0, 0.0])
    uv = np.concatenate([uv_left, uv_right])
    uvf = np.where(right[:, None], m.faces + m.n_vertices, m.faces)
    q = U.uv_quality(m.copy(uv=uv, uv_faces=uvf))
    np.testing.assert_allclose(q["area_ratio_per_face"][~right], 2 / 5, rtol=1e-12)
    np.testing.assert_allclose(q["area_ratio_per_face"][right], 8 / 5, rtol=1e-12)
    assert q["area_log_min"] == pytest.approx(np.log(0.4))
    assert q["area_log_max"] == pytest.approx(np.log(1.6))
    np.testing.assert_allclose(q["conformal_distortion_per_face"], 1.0, atol=1e-12)
    assert q["n_charts"] == 2 and q["n_uv_boundary_loops"] == 2


def test_quality_counts_flipped_faces_and_missing_uv():
    m = plane_grid()
    uvf = m.faces.copy()
    bad = np.array([3, 17, 40])
    uvf[bad] = uvf[bad][:, [0, 2, 1]]  # these three are drawn clockwise
    q = U.uv_quality(m.copy(uv=m.vertices[:, [2, 1]], uv_faces=uvf))
    assert q["n_flipped"] == 3
    assert np.array_equal(np.flatnonzero(q["flipped"]), bad)
    # faces without UV: NaN, excluded
    uvf2 = m.faces.copy()
    uvf2[:5] = -1
    q = U.uv_quality(m.copy(uv=m.vertices[:, [2, 1]], uv_faces=uvf2))
    assert q["n_faces_without_uv"] == 5
    assert np.isnan(q["conformal_distortion_per_face"][:5]).all()
    assert np.isfinite(q["conformal_distortion_per_face"][5:]).all()
    with pytest.raises(InputError, match="no UV"):
        U.uv_quality(m)


def test_face_to_vertex_area_weighted():
    # two triangles sharing vertices 0 and 2, areas 1/2 and 2
    v = np.array([[0, 0, 0], [0, 0, 1], [0, 1, 0], [0, -2, 0]], float)
    m = Mesh(v, [[0, 1, 2], [0, 3, 1]])
    a = np.array([0.5, 1.0])
    assert np.allclose([0.5, 1.0], 0.5 * np.linalg.norm(np.cross(v[[1, 3]] - v[0], v[[2, 1]] - v[0]), axis=1))
    out = U.face_to_vertex(m, [1.0, 4.0])
    w = (1.0 * a[0] + 4.0 * a[1]) / a.sum()
    np.testing.assert_allclose(out, [w, w, 1.0, 4.0])
    out = U.face_to_vertex(m, [np.nan, 4.0])
    np.testing.assert_allclose(out, [4.0, 4.0, np.nan, 4.0])
    with pytest.raises(InputError):
        U.face_to_vertex(m, [1.0, 2.0, 3.0])


def test_normalize_uv_keeps_aspect_and_centres():
    uv = np.array([[10.0, 5.0], [14.0, 5.0], [14.0, 7.0]])
    out = U.normalize_uv(uv)
    np.testing.assert_allclose(out, [[0, 0.25], [1, 0.25], [1, 0.75]])
    out = U.normalize_uv(uv, margin=0.1)
    np.testing.assert_allclose(out, [[0.1, 0.3], [0.9, 0.3], [0.9, 0.7]])
    with pytest.raises(InputError):
        U.normalize_uv(np.ones((3, 2)))
    with pytest.raises(InputError):
        U.normalize_uv(uv, margin=0.5)


def _mirrored_map_with_big_flips():
    """A bumpy grid whose UV map is mirrored (clockwise) and sheared, except three faces that
    are wound counter-clockwise and blown up 30x: they hold most of the UV area, the
    clockwise faces most of the 3D area."""
    rng = np.random.default_rng(3)
    m = plane_grid()
    v = m.vertices.copy()
    v[:, 0] = 0.2 * rng.standard_normal(len(v))  # bumps: conformal ratios differ per face
    uv = np.stack([-(1.7 * v[:, 2] + 0.3 * v[:, 1]), v[:, 1]], axis=1)
    bad = np.array([3, 17, 40])
    uvf = m.faces.copy()
    extra = []
    for k, fi in enumerate(bad):
        q = uv[m.faces[fi]]
        q = (q - q.mean(0)) * 30 + q.mean(0)
        extra.append(q[[0, 2, 1]])  # the corners in reversed order: counter-clockwise
        uvf[fi] = len(uv) + 3 * k + np.arange(3)
    uv = np.concatenate([uv] + extra)
    return Mesh(v, m.faces, uv=uv, uv_faces=uvf), bad


def test_one_definition_of_flips_and_conformal_distortion():
    from napari_tissue_cartography._geometry import map_distortion, signed_uv_area
    from napari_tissue_cartography.measure import mesh_distortion

    m, bad = _mirrored_map_with_big_flips()

    sa = signed_uv_area(m.uv, m.uv_faces)
    assert np.all(sa[bad] > 0) and np.sum(sa > 0) == 3
    assert sa[sa > 0].sum() > -sa[sa < 0].sum()  # by UV area the majority is counter-clockwise
    md = map_distortion(m.vertices, m.faces, m.uv, m.uv_faces)
    q = U.uv_quality(m)
    d = mesh_distortion(m)
    # by 3D area it is clockwise (mirrored): the three big faces are the flipped ones
    assert md["mirrored"] and q["mirrored"]
    assert np.array_equal(np.flatnonzero(md["flipped"]), bad)
    assert q["n_flipped"] == 3 == d["flipped_face"].sum()
    assert np.array_equal(q["flipped"], md["flipped"])
    assert np.array_equal(d["flipped_face"], md["flipped"])
    conf = md["conformal"]
    assert np.ptp(conf) > 0.1  # not trivially 1
    np.testing.assert_allclose(q["conformal_distortion_per_face"], conf, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d["conformal_face"], conf, rtol=0, atol=1e-12)


def test_collapsed_uv_triangle_is_degenerate_with_infinite_conformal_ratio():
    m = plane_grid(nx=4, ny=2)
    uv = m.vertices[:, [2, 1]].copy()
    uvf = m.faces.copy()
    uv = np.concatenate([uv, [[1.0, 1.0], [2.0, 1.0], [3.0, 1.0]]])  # three collinear UVs
    uvf[2] = len(uv) - 3 + np.arange(3)
    q = U.uv_quality(m.copy(uv=uv, uv_faces=uvf))
    assert q["n_degenerate_uv"] == 1 and q["n_flipped"] == 0
    assert np.isinf(q["conformal_distortion_per_face"][2]) and q["conformal_max"] == np.inf
    assert np.isneginf(q["area_distortion_per_face"][2])
