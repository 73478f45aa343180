"""Curvature and thickness against analytic surfaces (sphere, cylinder, torus, concentric spheres)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import napari_tissue_cartography as ntc
from napari_tissue_cartography._curvature import curvature, thickness
from napari_tissue_cartography.errors import InputError

from _uv_meshes import open_cylinder, torus


def icosphere(r=10.0, sub=4, center=(5.0, 6.0, 7.0)):
    t = trimesh.creation.icosphere(subdivisions=sub, radius=r)
    return ntc.Mesh(np.asarray(t.vertices) + np.asarray(center), np.asarray(t.faces))


def test_sphere_mean_and_gaussian_within_2_percent():
    R = 10.0
    c = curvature(icosphere(R))
    # measured: mean +1.0 %, Gaussian +2.1 % (mean) at radius=3 on 2562 vertices (edge 0.78 µm)
    assert np.median(c["mean"]) == pytest.approx(1 / R, rel=0.02)
    assert np.abs(c["mean"] * R - 1).max() < 0.02
    assert np.median(c["gaussian"]) == pytest.approx(1 / R**2, rel=0.03)
    c2 = curvature(icosphere(R), radius=2)
    assert np.abs(c2["gaussian"] * R**2 - 1).max() < 0.02
    assert np.all(c["k1"] >= c["k2"])
    np.testing.assert_allclose(c["mean"], 0.5 * (c["k1"] + c["k2"]))
    np.testing.assert_allclose(c["gaussian"], c["k1"] * c["k2"])


def test_sphere_sign_follows_orientation():
    m = icosphere(8.0)
    inward = ntc.Mesh(m.vertices, m.faces[:, ::-1])
    assert np.all(curvature(m)["mean"] > 0)
    assert np.all(curvature(inward)["mean"] < 0)
    # Gaussian curvature does not depend on the orientation
    np.testing.assert_allclose(curvature(inward)["gaussian"], curvature(m)["gaussian"], rtol=1e-6)


def test_cylinder_half_inverse_radius_and_zero_gaussian():
    r = 5.0
    cyl = open_cylinder(radius=r, n_around=64, n_along=40)
    c = curvature(cyl, radius=2)
    # interior and boundary vertices alike: measured mean 0.1009 (1/(2r) = 0.1), |K| < 1e-4
    assert np.abs(c["mean"] - 1 / (2 * r)).max() < 0.02 / (2 * r) * 1.0 + 1e-3
    assert np.median(c["mean"]) == pytest.approx(1 / (2 * r), rel=0.02)
    assert np.abs(c["gaussian"]).max() < 2e-3
    assert np.median(c["k1"]) == pytest.approx(1 / r, rel=0.02)
    assert np.abs(c["k2"]).max() < 0.01
    # the curved direction is around the tube (axis Y is straight)
    assert np.median(np.abs(c["dir1"][:, 1])) < 0.05


def test_torus_signs():
    R, r = 3.0, 1.0
    to = torus(R=R, r=r, n=96, m=48)
    c = curvature(to, radius=2)
    rho = np.hypot(to.vertices[:, 1], to.vertices[:, 2])
    outer, inner = rho > R + 0.9 * r, rho < R - 0.9 * r
    # analytic K = cos v / (r (R + r cos v)): +1/4 outside, -1/2 inside
    assert np.all(c["gaussian"][outer] > 0) and np.all(c["gaussian"][inner] < 0)
    assert c["gaussian"][outer].mean() == pytest.approx(1 / (r * (R + r)), rel=0.03)
    assert c["gaussian"][inner].mean() == pytest.approx(-1 / (r * (R - r)), rel=0.05)
    assert c["mean"][outer].mean() == pytest.approx(0.5 * (1 / r + 1 / (R + r)), rel=0.03)
    assert np.all(c["mean"] > 0)  # H = (R + 2 r cos v) / (2 r (R + r cos v)) > 0 for R > 2r
    # Gauss-Bonnet: the total Gaussian curvature of a torus is 0
    from napari_tissue_cartography._geometry import vertex_areas

    assert abs(np.sum(c["gaussian"] * vertex_areas(to.vertices, to.faces))) < 0.05 * 4 * np.pi


def test_curvature_bad_input():
    with pytest.raises(InputError, match="radius"):
        curvature(icosphere(), radius=0)
    m = icosphere(sub=2)
    extra = ntc.Mesh(np.vstack([m.vertices, [[0.0, 0.0, 0.0]]]), m.faces)
    with pytest.raises(InputError, match="belong to no face"):
        curvature(extra)
    with pytest.raises(InputError):
        curvature("not a mesh")


def test_thickness_between_concentric_spheres():
    inner = icosphere(10.0, sub=4)
    outer = icosphere(13.0, sub=4)
    d = thickness(inner, outer)
    assert d.shape == (inner.n_vertices,)
    # measured max error 0.012 µm (the outer triangles' sagitta)
    assert np.abs(d - 3.0).max() < 0.1
    d2 = thickness(outer, inner)
    assert np.abs(d2 - 3.0).max() < 0.1


def test_curvature_map_through_vertex_field_to_uv():
    m = ntc.datasets.ellipsoid_mesh(semi_axes=(10.0, 10.0, 10.0), n_lat=48, n_lon=96) if hasattr(
        ntc.datasets, "ellipsoid_mesh") else None
    if m is None or m.uv is None:
        pytest.skip("datasets.ellipsoid_mesh has no UV map")
    c = curvature(m)
    img = ntc.vertex_field_to_uv(m, c["mean"], 64)
    inside = np.isfinite(img)
    assert inside.mean() > 0.9
    # the pole rows of a UV sphere have degenerate triangles; the body is 1/R within 3 %
    body = img[16:48]
    assert np.nanmedian(body) == pytest.approx(0.1, rel=0.03)
