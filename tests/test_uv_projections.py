"""Tests of uv._projections: axis, cylindrical and spherical projections."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from napari_tissue_cartography import datasets
from napari_tissue_cartography import uv as U
from napari_tissue_cartography.types import InputError, Mesh
from _uv_meshes import open_cylinder, plane_grid, unit_sphere


def test_axis_projection_of_a_height_field():
    m = plane_grid(nx=8, ny=4)
    v = m.vertices.copy()
    v[:, 0] = 0.3 * np.sin(v[:, 2]) + 0.1 * v[:, 1]  # z = f(y, x)
    hf = Mesh(v, m.faces)
    out = U.uv_axis(hf, axis=0)
    # u = X, v = -Y, scaled by 1/8 (X extent), centred
    np.testing.assert_allclose(out.uv[:, 0], v[:, 2] / 8)
    np.testing.assert_allclose(out.uv[:, 1], 0.5 + (2 - v[:, 1]) / 8)
    assert U.uv_quality(out)["n_flipped"] == 0
    # btc's project_from_axis(axis1, axis2): u, v along given directions
    d = U.uv_axis(hf, directions=[(0, 0, 2.0), (0, 1.0, 0)])
    np.testing.assert_allclose(d.uv[:, 0], v[:, 2] / 8)
    np.testing.assert_allclose(d.uv[:, 1], 0.5 + (v[:, 1] - 2) / 8)
    with pytest.raises(InputError, match="parallel"):
        U.uv_axis(hf, directions=[(0, 0, 1.0), (0, 0, 2.0)])
    with pytest.warns(UserWarning, match="fold back"):
        U.uv_axis(unit_sphere(12, 24), axis=1)


def test_cylindrical_map_of_a_cylinder():
    r, L, n = 5.0, 40.0, 32
    c = open_cylinder(r, L, n_around=n)
    for axis in (1, None):  # given, and the principal axis found by itself
        out = U.uv_cylindrical(c, axis=axis)
        q = U.uv_quality(out)
        assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0
        assert out.uv.min() >= 0 and out.uv.max() <= 1
        assert q["conformal_max"] < 1.01  # flat facets vs the arc: chord/arc ~ 0.998
        # a proper seam: one extra column of UVs, no face spans the map
        assert len(out.uv) == c.n_vertices + 21  # one column of n_along + 1 copies
        span = np.ptp(out.uv[out.uv_faces][:, :, 0], axis=1)
        assert span.max() < 1.5 / n
    # u proportional to the angle: within every face, du = (r / L) dtheta (the map is scaled
    # by 1/L, the longer side) with theta counter-clockwise about +Y, i.e. atan2(Z, X)
    out = U.uv_cylindrical(c, axis=1, center=(0, 0, 0))
    corner_uv = out.uv[out.uv_faces]  # (F, 3, 2)
    theta = np.arctan2(c.vertices[:, 0], c.vertices[:, 2])[c.faces]
    dth = np.angle(np.exp(1j * (theta[:, 1:] - theta[:, :1])))  # wrapped to (-pi, pi]
    du = corner_uv[:, 1:, 0] - corner_uv[:, :1, 0]
    np.testing.assert_allclose(du, r / L * dth, atol=1e-12)
    ext = out.uv.max(0) - out.uv.min(0)
    assert ext[0] / ext[1] == pytest.approx(2 * np.pi * r / L, rel=1e-9)
    vv = corner_uv[:, :, 1].ravel()
    np.testing.assert_allclose((vv - vv.min()) / ext[1], c.vertices[c.faces.ravel(), 1] / L, atol=1e-9)


def test_given_axis_is_aimed_through_the_poles():
    """A closed surface whose poles are off the given axis (a mesh from marching cubes, a
    slightly tilted embryo): the axis is re-aimed through the extreme vertices, so no face
    surrounds it (such a face is smeared across the whole map: a stray line, flipped)."""
    m = datasets.ellipsoid_mesh((0, 0, 0), (10, 30, 10), 16, 32, polar_axis=1)
    a = np.deg2rad(2.0)  # the long axis tilted from Y towards Z; poles ~1 µm off the Y line
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    tilted = Mesh(m.vertices @ rot.T + (1.0, 2.0, 3.0), m.faces)
    poles = [0, tilted.n_vertices - 1]
    for fn in (U.uv_cylindrical, U.uv_spherical):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # "faces surround the axis": smeared triangles
            out = fn(tilted, axis=1)
        q = U.uv_quality(out)
        assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0, fn.__name__
        span = np.ptp(out.uv[out.uv_faces][:, :, 0], axis=1)
        assert span.max() < 0.1, (fn.__name__, span.max())  # a face spans at most ~1/32 turn (+ pole fan)
        for p in poles:  # the poles are on the axis: one UV per face around them
            at = tilted.faces == p
            assert len(np.unique(out.uv_faces[at])) == at.sum(), fn.__name__
    # an explicit centre is kept as given (no re-aiming): the analytic frame of the user
    out = U.uv_cylindrical(m, axis=1, center=(0, 0, 0))
    assert U.uv_quality(out)["n_flipped"] == 0


def test_spherical_map_of_a_sphere_and_the_embryo():
    s = unit_sphere(24, 48)
    out = U.uv_spherical(s)
    q = U.uv_quality(out)
    assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0 and q["n_charts"] == 1
    assert np.array_equal(out.faces, s.faces)
    ext = out.uv.max(0) - out.uv.min(0)
    assert ext[0] / ext[1] == pytest.approx(2.0, rel=0.05)
    # v = 0.25 + 0.5 (1 - colatitude / pi) at every corner (the polar axis is Y)
    v_corner = out.uv[out.uv_faces][:, :, 1]
    colat = np.arccos(np.clip(s.vertices[s.faces][:, :, 1], -1, 1))
    np.testing.assert_allclose(v_corner, 0.25 + 0.5 * (1 - colat / np.pi), atol=1e-9)
    # each pole has one UV per face around it
    n_pole_faces = np.sum(s.faces == 0)
    assert len(np.unique(out.uv_faces[s.faces == 0])) == n_pole_faces
    # the synthetic embryo: long axis Y found as the polar axis, flip-free
    emb = datasets.embryo_mesh(24, 48)
    qe = U.uv_quality(U.uv_spherical(emb))
    assert qe["n_flipped"] == 0 and qe["n_degenerate_uv"] == 0
    with pytest.raises(InputError, match="axis"):
        U.uv_spherical(s, axis=(0, 0, 0))
