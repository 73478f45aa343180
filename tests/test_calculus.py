"""Surface vector calculus on triangle meshes: analytic fields on spheres, cylinders, planes."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh

import napari_tissue_cartography as ntc
from napari_tissue_cartography import calculus as C
from napari_tissue_cartography.datasets import ellipsoid_mesh
from napari_tissue_cartography.types import InputError

R = 10.0
CENTER = np.array([5.0, 6.0, 7.0])
OMEGA = np.array([0.3, -0.5, 0.8])  # rad / time
A = np.array([1.0, 2.0, -0.5])


def icosphere(sub):
    t = trimesh.creation.icosphere(subdivisions=sub, radius=R)
    return ntc.Mesh(t.vertices + CENTER, t.faces)


def _errors(sub):
    m = icosphere(sub)
    x = m.vertices - CENTER
    n = x / R
    rot = np.cross(OMEGA, x)  # rigid rotation, µm / time
    curl = ntc.surface_curl(m, rot)
    div = ntc.surface_divergence(m, rot)
    w = np.linalg.norm(OMEGA)
    e_curl = np.abs(curl - 2 * n @ OMEGA).max() / (2 * w)
    e_div = np.abs(div).max() / (2 * w)
    g = ntc.surface_gradient(m, x @ A)
    e_grad = np.linalg.norm(g - (A - (n @ A)[:, None] * n), axis=1).max() / np.linalg.norm(A)
    pt = A - (n @ A)[:, None] * n
    dpt = ntc.surface_divergence(m, pt)
    e_dpt = np.abs(dpt + 2 * (n @ A) / R).max() / (2 * np.linalg.norm(A) / R)
    return np.array([e_curl, e_div, e_grad, e_dpt]), m, curl, div


def test_rigid_rotation_and_linear_fields_converge_on_icosphere():
    e3, m, curl, div = _errors(3)
    e4, *_ = _errors(4)
    # max-norm relative errors: a few percent at 642 vertices ...
    assert np.all(e3 < 0.02), e3
    # ... halving with the edge length (first order in h on the irregular icosphere)
    rate = np.log2(e3 / e4)
    assert np.all(rate > 0.85), rate
    # Gauss: the lumped integral of a weak divergence over a closed surface is zero
    area = ntc.face_areas(m.vertices, m.faces)
    mass = np.bincount(m.faces.ravel(), weights=np.repeat(area / 3, 3), minlength=m.n_vertices)
    assert abs(mass @ div) < 1e-10 * mass.sum()
    assert abs(mass @ curl) < 1e-10 * mass.sum()


def test_curl_sign_and_plane():
    # the planar rotation (-y, x) about +normal: curl +2, divergence 0; (x, y): divergence 2
    n = 21
    g = np.linspace(-1, 1, n)
    yy, xx = np.meshgrid(g, g, indexing="ij")
    verts = np.stack([np.zeros(n * n), yy.ravel(), xx.ravel()], 1)  # plane Z = 0
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate([np.stack([a, c, d], 1), np.stack([a, d, b], 1)])
    m = ntc.Mesh(verts, faces)
    if m.normals[0, 0] < 0:
        m = ntc.Mesh(verts, faces[:, ::-1])
    nz = m.normals[0]
    # the in-plane rotation counter-clockwise about the normal: ω = +normal
    rot = np.cross(nz, verts)
    # boundary vertices included: the conormal flux term makes these exact for linear fields
    np.testing.assert_allclose(ntc.surface_curl(m, rot), 2.0, atol=1e-10)
    np.testing.assert_allclose(ntc.surface_divergence(m, rot), 0.0, atol=1e-10)
    radial = verts.copy()
    np.testing.assert_allclose(ntc.surface_divergence(m, radial), 2.0, atol=1e-10)
    np.testing.assert_allclose(ntc.surface_curl(m, radial), 0.0, atol=1e-10)
    # the gradient of a linear function is exact
    np.testing.assert_allclose(ntc.surface_gradient(m, 3 * verts[:, 1] - verts[:, 2]), [[0, 3, -1]] * (n * n), atol=1e-12)


def _band(n_lat):
    """The band |z| < 0.75 R of a lat-long sphere: an open tube with two boundary loops."""
    from napari_tissue_cartography.mesh import submesh

    m = ellipsoid_mesh((0, 0, 0), (R, R, R), n_lat, 2 * n_lat, polar_axis=0)
    keep = np.all(np.abs(m.vertices[m.faces][:, :, 0]) < 0.75 * R, axis=1)
    return submesh(m, keep)


def test_open_band_boundary_flux():
    from napari_tissue_cartography.mesh import boundary_edges

    errs = []
    for n_lat in (24, 48):
        tube = _band(n_lat)
        x = tube.vertices
        spin = np.cross([1.0, 0, 0], x)  # rotation about the band's axis: tangent
        t, fn = C.tangent_normal_split(tube, spin)
        # (the diagonal triangulation tilts the vertex normals of this band by ~1 %)
        assert np.abs(fn).max() < 3e-2 * R
        d = ntc.surface_divergence(tube, spin, check_tangent=False)
        assert np.abs(d).max() < 1e-10  # exact: the spin is divergence-free edge by edge
        # the axial unit field projected to the tangent plane: div(P_T e_z) = -2 n_z / R,
        # exact normals (a field built from O(h)-tilted normals has O(1) wrong derivatives)
        n = x / R
        ez = np.array([1.0, 0, 0])
        pt = ez - (n @ ez)[:, None] * n
        dd = ntc.surface_divergence(tube, pt, normals=n)
        exact = -2 * (n @ ez) / R
        b = np.zeros(tube.n_vertices, bool)
        b[boundary_edges(tube.faces).ravel()] = True
        assert b.sum() == 4 * n_lat
        errs.append((np.abs(dd - exact)[~b].max(), np.abs(dd - exact)[b].max()))
    (i1, b1), (i2, b2) = errs
    assert i1 < 0.01 * 2 / R and b1 < 0.1 * 2 / R
    # the boundary vertices (conormal flux term) converge at first order, the interior faster
    assert b1 / b2 > 1.8 and i1 / i2 > 1.8


def test_tangent_normal_split_and_warning():
    m = icosphere(2)
    x = m.vertices - CENTER
    n = m.normals
    f = np.cross(OMEGA, x) + 0.5 * x  # rotation + a radial part
    t, fn = C.tangent_normal_split(m, f)
    np.testing.assert_allclose(np.einsum("vk,vk->v", t, n), 0, atol=1e-12)
    np.testing.assert_allclose(t + fn[:, None] * n, f, atol=1e-12)
    with pytest.warns(UserWarning, match="not tangent"):
        ntc.surface_divergence(m, f)
    with pytest.warns(UserWarning, match="tangent_normal_split"):
        ntc.surface_curl(m, f)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ntc.surface_divergence(m, t)
        ntc.surface_divergence(m, f, check_tangent=False)
    with pytest.raises(InputError, match=r"\(V, 3\)"):
        ntc.surface_divergence(m, np.zeros((m.n_vertices, 2)))
    with pytest.raises(InputError, match="one scalar per vertex"):
        ntc.surface_gradient(m, np.zeros(3))


def test_gradient_operator_matches_igl():
    import igl

    m = icosphere(1)
    g = C.gradient_operator(m)
    gi = igl.grad(m.vertices, m.faces)
    np.testing.assert_allclose(g.toarray(), gi.toarray(), atol=1e-12)


def _cylinder_projection(n, radius=8.0):
    i, j = np.mgrid[0:n, 0:n].astype(np.float64)
    u, v = (j + 0.5) / n, 1 - (i + 0.5) / n
    a = 2 * np.pi * u
    pos = np.stack([v * 2 * np.pi * radius, radius * np.cos(a), radius * np.sin(a)])
    nrm = np.stack([0 * a, np.cos(a), np.sin(a)])
    return ntc.Projection(data=pos[None, :1], positions=pos, normals=nrm, offsets=[0.0])


def test_uv_field_push_forward_units_and_order():
    n, rc = 128, 8.0
    proj = _cylinder_projection(n, rc)
    s = 2 * np.pi * rc / n  # µm per pixel
    fld = np.zeros((2, n, n))
    fld[0] = 2.0  # 2 px / frame downwards (decreasing v): -Z
    v3 = C.uv_field_to_3d(proj, fld)
    np.testing.assert_allclose(v3[0], -2.0 * s, rtol=1e-4)
    np.testing.assert_allclose(v3[1:], 0, atol=1e-6)
    # order="xy": (d_col, d_row-up): +1 px/frame up is +Z
    xy = np.stack([np.zeros((n, n)), np.ones((n, n))])
    np.testing.assert_allclose(C.uv_field_to_3d(proj, xy, order="xy")[0], s, rtol=1e-4)
    # a sideways flow: tangent to the circle, speed s µm per px
    side = np.stack([np.zeros((n, n)), np.ones((n, n))])
    v3 = C.uv_field_to_3d(proj, side)
    speed = np.linalg.norm(v3, axis=0)
    np.testing.assert_allclose(speed, s, rtol=1e-3)
    radial = np.einsum("khw,khw->hw", v3, proj.normals.astype(float))
    assert np.abs(radial).max() < 1e-3 * s  # also at the edge columns (2nd-order one-sided)
    with pytest.raises(InputError, match=r"\(2, H, W\)"):
        C.uv_field_to_3d(proj, np.zeros((2, 4, 4)))


def test_pixel_field_to_vertices_and_divergence_on_sphere_projection():
    # a sphere mesh with lat-long UV, and a spin field given on its projection grid
    m = ellipsoid_mesh(CENTER, (R, R, R), 32, 64, polar_axis=0)
    n = 256
    i, j = np.mgrid[0:n, 0:n].astype(np.float64)
    u, v = (j + 0.5) / n, 1 - (i + 0.5) / n
    phi, th = 2 * np.pi * u, np.pi * (1 - v)
    unit = np.stack([np.cos(th), np.sin(th) * np.cos(phi), np.sin(th) * np.sin(phi)])
    proj = ntc.Projection(data=unit[None, :1], positions=CENTER[:, None, None] + R * unit, normals=unit, offsets=[0.0])
    # rotation about Z by ω: φ advances ω/(2π) * n px per time along columns
    w = 0.2
    fld = np.stack([np.zeros((n, n)), np.full((n, n), w * n / (2 * np.pi))])
    v3 = C.uv_field_to_3d(proj, fld)
    exact = np.cross([w, 0, 0], proj.positions.astype(float).reshape(3, -1).T - CENTER).T.reshape(3, n, n)
    inner = (slice(2, -2), slice(2, -2))
    np.testing.assert_allclose(v3[(slice(None),) + inner], exact[(slice(None),) + inner], atol=2e-3 * w * R)
    fv = C.pixel_field_to_vertices(m, proj, v3)
    assert fv.shape == (m.n_vertices, 3)
    ok = np.all(np.isfinite(fv), axis=1)
    assert ok.mean() > 0.95
    curl = ntc.surface_curl(m, np.nan_to_num(fv))
    nrm = m.normals
    away = ok & (np.abs(nrm[:, 0]) < 0.9)
    np.testing.assert_allclose(curl[away], 2 * w * nrm[away, 0], atol=0.05 * w)
    assert C.pixel_field_to_vertices(m, proj, v3[0]).shape == (m.n_vertices,)


def test_curl_follows_the_normals_not_the_winding():
    m = icosphere(2)
    x = m.vertices - CENTER
    rot = np.cross(OMEGA, x)
    ref = ntc.surface_curl(m, rot)
    inward = ntc.Mesh(m.vertices, m.faces[:, ::-1])  # inward winding, inward computed normals
    np.testing.assert_allclose(ntc.surface_curl(inward, rot), -ref, atol=1e-12)
    # inward winding but outward normals given (e.g. an OBJ's vn): the outward answer
    np.testing.assert_allclose(ntc.surface_curl(inward, rot, normals=x / R), ref, atol=1e-12)
    # the divergence does not depend on the winding
    np.testing.assert_allclose(ntc.surface_divergence(inward, rot), ntc.surface_divergence(m, rot), atol=1e-12)
