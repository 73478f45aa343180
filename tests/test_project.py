"""Tests of the projection stage: UV→3D bake, multilayer sampling, vertex shading.

Oracles: btc's own bakes in ../shared/data (btc grid); analytic surfaces (a UV sphere and a
cylinder with exact UV maps) sampled in volumes whose intensity is a known function (default
grid); the numpy reference implementations in ``_kernels`` (the compiled kernels must agree).
"""

from __future__ import annotations

import importlib
import warnings

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography import _kernels as K
from napari_tissue_cartography.datasets import ellipsoid_mesh
from napari_tissue_cartography.types import InputError

P = importlib.import_module("napari_tissue_cartography._project")


# -- helpers -------------------------------------------------------------------------------


def cylinder_mesh(center_yx=(30.0, 31.0), radius=12.0, z0=5.0, height=40.0, n_z=16, n_phi=48):
    """Open cylinder along Z with the analytic UV u = φ/2π, v = (z - z0)/height (seam at φ=0)."""
    phi = 2 * np.pi * np.arange(n_phi) / n_phi
    zz = z0 + height * np.arange(n_z + 1) / n_z
    Z, PH = np.meshgrid(zz, phi, indexing="ij")
    verts = np.stack([Z, center_yx[0] + radius * np.cos(PH), center_yx[1] + radius * np.sin(PH)], -1).reshape(-1, 3)
    uu = np.arange(n_phi + 1) / n_phi
    vv = np.arange(n_z + 1) / n_z
    UU, VV = np.meshgrid(uu, vv, indexing="xy")
    uv = np.stack([UU, VV], -1).reshape(-1, 2)

    def vid(i, j):
        return i * n_phi + (j % n_phi)

    def tid(i, j):
        return i * (n_phi + 1) + j

    i, j = np.meshgrid(np.arange(n_z), np.arange(n_phi), indexing="ij")
    i, j = i.ravel(), j.ravel()
    faces = np.concatenate([np.stack([vid(i, j), vid(i, j + 1), vid(i + 1, j + 1)], 1),
                            np.stack([vid(i, j), vid(i + 1, j + 1), vid(i + 1, j)], 1)])
    uvf = np.concatenate([np.stack([tid(i, j), tid(i, j + 1), tid(i + 1, j + 1)], 1),
                          np.stack([tid(i, j), tid(i + 1, j + 1), tid(i + 1, j)], 1)])
    m = ntc.Mesh(verts, faces, uv=uv, uv_faces=uvf)
    # make the normals point away from the axis
    radial = m.vertices - np.array([m.vertices[:, 0].mean(), *center_yx])
    radial[:, 0] = 0
    if np.sum(m.normals * radial) < 0:
        m = ntc.Mesh(verts, faces[:, ::-1], uv=uv, uv_faces=uvf[:, ::-1])
    return m


def uv_grid(h, w, grid):
    au, bu, av, bv = K.grid_affine(h, w, grid)
    return np.meshgrid(au * np.arange(w) + bu, av * np.arange(h) + bv)


def btc_closest_point_bake(mesh, n, values):
    """btc's algorithm (libigl closest point on the flat UV mesh), as an independent oracle."""
    igl = pytest.importorskip("igl")
    U, V = uv_grid(n, n, "btc")
    pts = np.stack([U.ravel(), V.ravel(), np.zeros(U.size)], 1)
    uv3 = np.pad(mesh.uv, ((0, 0), (0, 1)))
    d2, idx, cp = igl.point_mesh_squared_distance(pts, uv3, mesh.uv_faces)
    tri = uv3[mesh.uv_faces[idx]]
    bc = igl.barycentric_coordinates(np.ascontiguousarray(cp), *[np.ascontiguousarray(tri[:, k]) for k in range(3)])
    vals = np.einsum("pk,pkc->pc", bc, values[mesh.faces[idx]])
    vals[d2 > 1e-4] = np.nan
    return vals.T.reshape(-1, n, n)


def sphere_unit(U, V, mesh):
    """Unit vectors of the analytic lat-long map of ``ellipsoid_mesh(polar_axis=1)`` at (U, V).

    θ = π(1 - v); φ = 2πu, or 2π(1 - u) where the sample mirrors u to keep the map
    counter-clockwise seen from outside (decided from the mesh: vertex 2 sits at φ = 2π/n_lon).
    """
    n_lon = int(np.sum(np.isclose(mesh.uv[:, 1], 1.0)))  # one north-pole UV per segment
    f = np.flatnonzero((mesh.faces == 2).any(1))[0]
    u2 = mesh.uv[mesh.uv_faces[f][mesh.faces[f] == 2][0], 0]
    assert np.isclose(u2, 1 / n_lon) or np.isclose(u2, 1 - 1 / n_lon)
    mirrored = bool(np.isclose(u2, 1 - 1 / n_lon))
    theta, phi = np.pi * (1 - V), 2 * np.pi * ((1 - U) if mirrored else U)
    # Y = cos θ, Z = sin θ cos φ, X = sin θ sin φ
    return np.stack([np.sin(theta) * np.cos(phi), np.cos(theta), np.sin(theta) * np.sin(phi)])


@pytest.fixture(scope="module")
def sphere():
    return ellipsoid_mesh(center=(30.0, 32.0, 34.0), semi_axes=(20.0, 20.0, 20.0), n_lat=48, n_lon=96)


# -- btc oracles ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "folder, stem, n",
    [("drosophila", "Drosophila_CAAX-mCherry", 512), ("basics", "basics_example", 256)],
)
def test_btc_bake_reproduced(shared_data, folder, stem, n):
    import tifffile

    mesh = ntc.read_obj(shared_data / folder / f"{stem}_mesh_uv.obj")
    pos, nrm = ntc.uv_to_3d(mesh, n, grid="btc")
    ref_pos = tifffile.imread(shared_data / folder / f"{stem}_3d_coordinates.tif")
    ref_nrm = tifffile.imread(shared_data / folder / f"{stem}_normals.tif")
    assert pos.shape == ref_pos.shape == (3, n, n) and pos.dtype == np.float64
    np.testing.assert_array_equal(np.isnan(pos), np.isnan(ref_pos))
    np.testing.assert_array_equal(np.isnan(nrm), np.isnan(ref_nrm))
    inside = ~np.isnan(ref_pos[0])
    assert inside.sum() > 0.5 * n * n
    assert np.abs(pos[:, inside] - ref_pos[:, inside]).max() < 1e-3
    assert np.abs(nrm[:, inside] - ref_nrm[:, inside]).max() < 1e-4
    # the oracle needs btc's band of grid points outside the triangles, and un-normalised normals
    _, info = P._bake(mesh, n, n, "btc", np.float64)
    assert info["n_band_pixels"] > 0 and info["n_layout_pixels"] == inside.sum()
    assert np.abs(np.linalg.norm(nrm[:, inside], axis=0) - 1).max() > 1e-4


def test_btc_grid_matches_libigl_closest_point(sphere):
    """Band and interior on a second mesh (the UV sphere), against btc's libigl algorithm."""
    n = 41
    pos, nrm = ntc.uv_to_3d(sphere, n, grid="btc")
    ref = btc_closest_point_bake(sphere, n, np.concatenate([sphere.vertices, sphere.normals], 1))
    np.testing.assert_array_equal(np.isnan(pos[0]), np.isnan(ref[0]))
    np.testing.assert_allclose(pos, ref[:3], atol=1e-9, equal_nan=True)
    np.testing.assert_allclose(nrm, ref[3:], atol=1e-9, equal_nan=True)


def test_btc_band_on_a_small_disk():
    """A square layout inside the unit square: grid points just outside take the boundary value."""
    uv = np.array([[0.305, 0.305], [0.695, 0.305], [0.695, 0.695], [0.305, 0.695]])
    verts = np.array([[0.0, 0, 0], [0, 0, 4], [0, 4, 4], [0, 4, 0]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    m = ntc.Mesh(verts, faces, uv=uv, normals=np.tile([1.0, 0, 0], (4, 1)))
    n = 101  # grid step 0.01; grid points 0.005 outside are in the band, 0.015 outside are not
    pos, _ = ntc.uv_to_3d(m, n, grid="btc")
    ref = btc_closest_point_bake(m, n, np.concatenate([m.vertices, m.normals], 1))
    np.testing.assert_array_equal(np.isnan(pos[0]), np.isnan(ref[0]))
    np.testing.assert_allclose(pos, ref[:3], atol=1e-9, equal_nan=True)
    # u in [0.30, 0.70] with the band: 41 columns, v likewise (corners at 0.007 are inside)
    finite = np.isfinite(pos[0])
    assert finite.sum() == 41 * 41 and finite[30:71, 30:71].all()
    # row v = 0.70 (i = 30) is above the top edge: clamped onto it (y = 4)
    np.testing.assert_allclose(pos[1, 30, 30:71], 4.0)
    np.testing.assert_allclose(pos[2, 30, 31:70], 4 * (np.arange(31, 70) / 100 - 0.305) / 0.39)


# -- kernels against numpy references ------------------------------------------------------


@pytest.mark.parametrize("grid", ["center", "btc"])
def test_kernels_match_references(sphere, grid):
    h, w = 37, 53
    corner_uv, ok = P._uv_corners(sphere)
    cv = np.concatenate([sphere.vertices[sphere.faces], sphere.normals[sphere.faces]], 2)
    out, _ = P._bake(sphere, h, w, grid, np.float64)
    ref, face_id = K.rasterize_reference(corner_uv, cv, ok, h, w, grid, renormalize=3 if grid == "center" else None)
    if grid == "btc":
        eu, ev = P._boundary_edges(sphere, ok, corner_uv, cv)
        K.boundary_band_reference(eu, ev, h, w, grid, P.BTC_BAND_D2, ref, face_id)
    np.testing.assert_array_equal(np.isnan(out), np.isnan(ref))
    np.testing.assert_allclose(out, ref, atol=1e-9, equal_nan=True)


@pytest.mark.parametrize("dtype", [np.float64, np.uint16])
def test_sample_kernel_matches_map_coordinates(rng, dtype):
    vol = (rng.random((9, 11, 13)) * 1000).astype(dtype)
    sp = np.array([2.0, 0.5, 1.0])
    ext = (np.array(vol.shape) - 1) * sp
    pos = rng.uniform(-0.1 * ext, 1.1 * ext, size=(40, 30, 3)).transpose(2, 0, 1).copy()
    pos[:, 0, :3] = np.array([[0, 0, 0], ext, [0, ext[1], 0]]).T  # exactly on the volume's faces
    pos[:, 1, 0] = np.nan
    nrm = rng.normal(size=(3, 40, 30)) * 3  # not unit: the kernel normalises
    offs = np.array([-1.5, 0.0, 2.0])
    out = np.empty((3, 40, 30), np.float32)
    K.sample_kernel(vol, pos, nrm, offs, sp, 1, out)
    ref = K.sample_reference(vol, pos, nrm, offs, sp)
    np.testing.assert_array_equal(np.isnan(out), np.isnan(ref))
    assert np.isfinite(out).sum() > 1000
    np.testing.assert_allclose(out, ref, rtol=1e-6, atol=1e-6 * 1000, equal_nan=True)
    np.testing.assert_allclose(out[1, 0, :3], [vol[0, 0, 0], vol[-1, -1, -1], vol[0, -1, 0]], rtol=1e-6)


def test_sample_kernel_nearest_and_flat_axis(rng):
    vol = rng.random((1, 6, 7))  # one z plane: only z = 0 is inside
    pos = np.zeros((3, 1, 3))
    pos[1:, 0, :] = [[1.2, 2.6, 4.0], [3.4, 0.4, 6.0]]
    pos[0, 0, 2] = 0.3
    nrm = np.zeros((3, 1, 3))
    nrm[0] = 1
    out = np.empty((1, 1, 3), np.float32)
    K.sample_kernel(vol, pos, nrm, np.array([0.0]), np.ones(3), 0, out)
    np.testing.assert_allclose(out[0, 0, :2], [vol[0, 1, 3], vol[0, 3, 0]], rtol=1e-6)
    assert np.isnan(out[0, 0, 2])
    K.sample_kernel(vol, pos, nrm, np.array([0.0]), np.ones(3), 1, out)
    ref = K.sample_reference(vol, pos, nrm, [0.0], np.ones(3))
    np.testing.assert_allclose(out, ref, rtol=1e-6, equal_nan=True)


# -- analytic surfaces (default grid) ------------------------------------------------------


def linear_f(z, y, x):
    return 100.0 + 2.0 * z + 1.5 * y - 1.0 * x


def test_sphere_positions_match_the_analytic_uv_map(sphere):
    h, w = 64, 128
    pos, nrm = ntc.uv_to_3d(sphere, (h, w))
    U, V = uv_grid(h, w, "center")
    theta, phi = np.pi * (1 - V), 2 * np.pi * (1 - U)
    c = np.array([30.0, 32.0, 34.0])[:, None, None]
    # ellipsoid_mesh(polar_axis=1): Y = cos θ, Z = sin θ cos φ, X = sin θ sin φ, u = 1 - φ/2π
    unit = np.stack([np.sin(theta) * np.cos(phi), np.cos(theta), np.sin(theta) * np.sin(phi)])
    inside = np.isfinite(pos[0])
    # the whole lat-long square is covered except thin slivers at the poles' triangle fans
    assert inside.mean() > 0.97 and inside[h // 2].all()
    err = np.linalg.norm(pos - (c + 20 * unit), axis=0)[inside]
    assert err.max() < 0.1  # chord error of a 48x96 UV sphere of radius 20 µm
    assert np.abs(np.linalg.norm(nrm[:, inside], axis=0) - 1).max() < 1e-12
    assert np.einsum("khw,khw->hw", nrm, unit)[inside].min() > 0.999


@pytest.mark.parametrize("offset", [-3.0, 0.0, 2.5])
def test_sphere_layers_lie_on_concentric_spheres(sphere, offset):
    shape, sp = (32, 66, 70), np.array([2.0, 1.0, 1.0])
    zz, yy, xx = np.meshgrid(*[np.arange(n) * s for n, s in zip(shape, sp)], indexing="ij")
    vol = ntc.Volume(linear_f(zz, yy, xx), spacing=sp)
    proj = ntc.project(vol, sphere, 96, offsets=[offset])
    assert proj.data.shape == (1, 1, 96, 96) and proj.data.dtype == np.float32
    p = proj.positions.astype(np.float64)
    n = proj.normals.astype(np.float64)
    q = p + offset * n / np.linalg.norm(n, axis=0)
    r = np.linalg.norm(q - np.array([30.0, 32.0, 34.0])[:, None, None], axis=0)
    inside = np.isfinite(p[0])
    assert np.abs(r[inside] - (20 + offset)).max() < 0.1
    # linear intensity: trilinear is exact, so the samples are f at the layer points
    np.testing.assert_allclose(proj.data[0, 0][inside], linear_f(*q[:, inside]), rtol=1e-5)


def test_sphere_sine_intensity(sphere):
    shape = (56, 56, 60)
    zz, yy, xx = np.meshgrid(*[np.arange(n, dtype=float) for n in shape], indexing="ij")

    def f(z, y, x):
        return np.sin(z / 6.0) + np.cos(y / 5.0) * np.sin(x / 7.0)

    proj = ntc.project(f(zz, yy, xx), sphere, 80, offsets=[-2.0, 0.0, 2.0], spacing=1.0)
    U, V = uv_grid(80, 80, "center")
    theta, phi = np.pi * (1 - V), 2 * np.pi * (1 - U)  # ellipsoid_mesh: u = 1 - φ/2π
    unit = np.stack([np.sin(theta) * np.cos(phi), np.cos(theta), np.sin(theta) * np.sin(phi)])
    inside = proj.mask
    for li, o in enumerate([-2.0, 0.0, 2.0]):
        exact = f(*(np.array([30.0, 32.0, 34.0])[:, None, None] + (20 + o) * unit))
        err = np.abs(proj.data[0, li] - exact)[inside]
        # trilinear error (h²/8 |f''| ≈ 0.01) plus the chord and normal error of the mesh
        assert err.max() < 0.05 and np.median(err) < 0.01


def test_cylinder_analytic():
    R, z0, height = 12.0, 5.0, 40.0
    m = cylinder_mesh(radius=R, z0=z0, height=height)
    pos, nrm = ntc.uv_to_3d(m, (50, 72))
    U, V = uv_grid(50, 72, "center")
    assert np.isfinite(pos).all()  # the UV map covers the whole square
    np.testing.assert_allclose(pos[0], z0 + height * V, atol=1e-9)  # z is linear in v: exact
    # around the axis each pixel lies on the chord between the two vertex columns around it
    k = np.floor(U * 48)
    t = U * 48 - k
    for ax, fn, c in ((1, np.cos, 30.0), (2, np.sin, 31.0)):
        chord = c + R * ((1 - t) * fn(2 * np.pi * k / 48) + t * fn(2 * np.pi * (k + 1) / 48))
        np.testing.assert_allclose(pos[ax], chord, atol=1e-9)
    rr = np.hypot(pos[1] - 30.0, pos[2] - 31.0)
    assert R * np.cos(np.pi / 48) - 1e-9 < rr.min() and rr.max() <= R + 1e-9
    np.testing.assert_allclose(nrm[0], 0.0, atol=1e-12)

    shape = (50, 50, 50)
    zz, yy, xx = np.meshgrid(*[np.arange(n, dtype=float) for n in shape], indexing="ij")
    offs = [-2.0, 0.0, 1.0, 3.0]
    proj = ntc.project(ntc.Volume(linear_f(zz, yy, xx)), m, (50, 72), offsets=offs)
    for li, o in enumerate(offs):
        q = pos + o * nrm
        np.testing.assert_allclose(np.hypot(q[1] - 30, q[2] - 31), rr + o, atol=0.05)
        np.testing.assert_allclose(proj.data[0, li], linear_f(*q), rtol=1e-5)


def test_mirrored_uv_map_is_legal(sphere):
    mirrored = sphere.copy(uv=np.column_stack([1 - sphere.uv[:, 0], sphere.uv[:, 1]]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pm, nm = ntc.uv_to_3d(mirrored, 64)
    p, n = ntc.uv_to_3d(sphere, 64)
    np.testing.assert_allclose(pm, p[:, :, ::-1], atol=1e-9, equal_nan=True)
    np.testing.assert_allclose(nm, n[:, :, ::-1], atol=1e-9, equal_nan=True)


def test_overlapping_triangles_warn_and_lowest_index_wins():
    uv = np.array([[0.1, 0.1], [0.9, 0.1], [0.1, 0.9]])
    verts = np.array([[0.0, 0, 0], [0, 0, 8], [0, 8, 0], [5, 0, 0], [5, 0, 8], [5, 8, 0]])
    faces = np.array([[0, 1, 2], [3, 4, 5]])
    m = ntc.Mesh(verts, faces, uv=uv, uv_faces=np.array([[0, 1, 2], [0, 1, 2]]))
    with pytest.warns(UserWarning, match="overlaps itself.*lowest index wins"):
        pos, _ = ntc.uv_to_3d(m, 32)
    inside = np.isfinite(pos[0])
    assert inside.sum() > 100
    np.testing.assert_array_equal(pos[0][inside], 0.0)  # face 0 (z = 0), not face 1 (z = 5)


def test_faces_without_uv_are_skipped(sphere):
    uvf = sphere.uv_faces.copy()
    north = sphere.uv[uvf].mean(1)[:, 1] > 0.5
    uvf[north] = -1
    half = sphere.copy(uv_faces=uvf)
    p_half, _ = ntc.uv_to_3d(half, 64)
    p_full, _ = ntc.uv_to_3d(sphere, 64)
    assert np.isnan(p_half[:, :32]).all()
    np.testing.assert_allclose(p_half[:, 32:], p_full[:, 32:], equal_nan=True)


def test_dilation_extends_the_layout(sphere):
    from scipy.ndimage import distance_transform_edt

    p0, _ = ntc.uv_to_3d(sphere, 64)
    p2, n2 = ntc.uv_to_3d(sphere, 64, dilate=2)
    m0, m2 = np.isfinite(p0[0]), np.isfinite(p2[0])
    assert (m2 & ~m0).sum() > 0 and (m0 <= m2).all()
    np.testing.assert_array_equal(m2, distance_transform_edt(~m0) <= 2)
    np.testing.assert_array_equal(p2[:, m0], p0[:, m0])


@pytest.mark.parametrize("grid", ["center", "btc"])
@pytest.mark.parametrize("size", [(7, 13), (13, 7), (2, 5)])
def test_grid_convention_of_non_square_sizes(grid, size):
    """(H, W) with H != W, written out independently of grid_affine: a flat square whose
    position is (0, 10 u, 10 v) shows each pixel's (u, v) directly."""
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    m = ntc.Mesh(np.c_[np.zeros(4), 10 * uv], np.array([[0, 1, 2], [0, 2, 3]]), uv=uv)
    h, w = size
    pos, _ = ntc.uv_to_3d(m, size, grid=grid)
    assert pos.shape == (3, h, w) and np.isfinite(pos).all()
    i, j = np.mgrid[:h, :w]
    if grid == "btc":  # both ends included: u = j/(W-1), v = 1 - i/(H-1)
        u, v = j / (w - 1), 1 - i / (h - 1)
    else:  # pixel centres: u = (j + 0.5)/W, v = 1 - (i + 0.5)/H
        u, v = (j + 0.5) / w, 1 - (i + 0.5) / h
    np.testing.assert_allclose(pos[1], 10 * u, atol=1e-12)
    np.testing.assert_allclose(pos[2], 10 * v, atol=1e-12)
    assert pos[1, 0, 0] < pos[1, 0, -1] and pos[2, 0, 0] > pos[2, -1, 0]  # u along columns, row 0 at the top


def test_center_grid_normals_are_unit_and_btc_not(sphere):
    _, nc = ntc.uv_to_3d(sphere, 64)
    _, nb = ntc.uv_to_3d(sphere, 64, grid="btc")
    lc = np.linalg.norm(nc, axis=0)[np.isfinite(nc[0])]
    lb = np.linalg.norm(nb, axis=0)[np.isfinite(nb[0])]
    np.testing.assert_allclose(lc, 1.0, atol=1e-12)
    assert lb.min() < 1 - 1e-4 and lb.max() <= 1 + 1e-12


# -- project: channels, dask, metadata -----------------------------------------------------


def test_project_channels_dask_and_metadata(sphere):
    da = pytest.importorskip("dask.array")
    shape = (60, 64, 68)
    zz, yy, xx = np.meshgrid(*[np.arange(n, dtype=float) for n in shape], indexing="ij")
    data = np.stack([linear_f(zz, yy, xx), 3 * zz]).astype(np.float32)
    vol = ntc.Volume(data, spacing=(1.0, 1.0, 1.0), channel_names=["a", "b"])
    proj = ntc.project(vol, sphere, 48, offsets=(-1.0, 1.0), grid="btc")
    assert proj.data.shape == (2, 2, 48, 48) and proj.channel_names == ["a", "b"]
    assert proj.grid == "btc" and proj.offsets.tolist() == [-1.0, 1.0]
    assert proj.metadata["mesh_hash"] == ntc.mesh_hash(sphere)
    assert proj.metadata["size"] == [48, 48] and proj.metadata["grid"] == "btc"
    ref = K.sample_reference(data[1], proj.positions, proj.normals, proj.offsets, np.ones(3))
    np.testing.assert_allclose(proj.data[1], ref, rtol=1e-6, atol=1e-4, equal_nan=True)
    lazy = ntc.Volume(da.from_array(data, chunks=(1, 20, 64, 68)), channel_names=["a", "b"])
    only_b = ntc.project(lazy, sphere, 48, offsets=(-1.0, 1.0), grid="btc", channels="b")
    assert only_b.channel_names == ["b"]
    np.testing.assert_array_equal(only_b.data[0], proj.data[1])


def test_project_vertices(sphere):
    shape = (60, 64, 68)
    sp = np.array([1.0, 0.5, 1.0])
    zz, yy, xx = np.meshgrid(*[np.arange(n) * s for n, s in zip(shape, sp)], indexing="ij")
    vol = linear_f(zz, yy, xx)
    offs = [-2.0, 0.0, 2.0]
    out = ntc.project_vertices(vol, sphere, offs, spacing=sp)
    assert out.shape == (1, 3, sphere.n_vertices)
    for li, o in enumerate(offs):
        q = sphere.vertices + o * sphere.normals
        inside = np.all((q >= 0) & (q <= (np.array(shape) - 1) * sp), axis=1)
        np.testing.assert_allclose(out[0, li][inside], linear_f(*q[inside].T), rtol=1e-5)
        assert np.isnan(out[0, li][~inside]).all()


# -- bad input -----------------------------------------------------------------------------


def test_mesh_without_uv_is_an_error(sphere):
    no_uv = ntc.Mesh(sphere.vertices, sphere.faces)
    with pytest.raises(InputError, match="no UV map"):
        ntc.uv_to_3d(no_uv, 32)
    with pytest.raises(InputError, match="no UV map"):
        ntc.project(np.zeros((4, 4, 4)), no_uv, 32)
    none = sphere.copy(uv_faces=np.full_like(sphere.uv_faces, -1))
    with pytest.raises(InputError, match="no face has UV"):
        ntc.uv_to_3d(none, 32)
    # vertex shading needs no UV
    assert ntc.project_vertices(np.ones((70, 70, 70)), no_uv).shape == (1, 1, no_uv.n_vertices)


def test_uv_outside_unit_square_warns(sphere):
    shifted = sphere.copy(uv=sphere.uv * 1.2)
    with pytest.warns(UserWarning, match="outside the unit square"):
        pos, _ = ntc.uv_to_3d(shifted, 32)
    assert np.isfinite(pos[0]).all() or np.isfinite(pos[0]).mean() > 0.9


def test_mesh_and_volume_do_not_overlap(sphere):
    far = sphere.copy(vertices=sphere.vertices + 1000.0)
    with pytest.warns(UserWarning, match="do not overlap"):
        proj = ntc.project(np.ones((20, 20, 20)), far, 32)
    assert np.isnan(proj.data).all() and proj.mask.sum() > 0
    with pytest.warns(UserWarning, match="do not overlap"):
        assert np.isnan(ntc.project_vertices(np.ones((20, 20, 20)), far)).all()


@pytest.mark.parametrize("size", [0, -4, 16385, 512.0, 12.5, "256", (10,), (0, 5), True, None, (3, 2.0)])
def test_bad_sizes(sphere, size):
    with pytest.raises(InputError, match="size"):
        ntc.uv_to_3d(sphere, size)


def test_bad_arguments(sphere):
    vol = np.ones((8, 8, 8))
    with pytest.raises(InputError, match="size"):
        ntc.uv_to_3d(sphere, 1, grid="btc")  # btc's grid includes both ends: needs 2 pixels
    assert ntc.uv_to_3d(sphere, (1, 3))[0].shape == (3, 1, 3)
    for offs in ([np.nan], [0.0, np.inf], [], "abc", [[1.0, 2.0], [3.0, 4.0]]):
        with pytest.raises(InputError, match="offsets"):
            ntc.project(vol, sphere, 8, offsets=offs)
    with pytest.raises(InputError, match="grid"):
        ntc.uv_to_3d(sphere, 8, grid="corner")
    with pytest.raises(InputError, match="order"):
        ntc.project(vol, sphere, 8, order=3)
    with pytest.raises(InputError, match="channels"):
        ntc.project(vol, sphere, 8, channels=[2])
    with pytest.raises(InputError, match="mesh"):
        ntc.project(vol, "mesh.obj", 8)
    with pytest.raises(InputError, match="dilate"):
        ntc.uv_to_3d(sphere, 8, dilate=-1)
    with pytest.raises(InputError, match="spacing"):
        ntc.project(vol, sphere, 8, spacing=(1.0, 0.0, 1.0))
    with pytest.raises(InputError, match="real-valued"):
        ntc.project(vol.astype(complex), sphere, 8)
    with pytest.warns(UserWarning, match="covers no pixel"):
        ntc.uv_to_3d(ntc.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]], [[0, 1, 2]],
                              uv=[[0.01, 0.01], [0.02, 0.01], [0.01, 0.02]]), 4)


def test_request_larger_than_memory_is_refused(sphere, monkeypatch):
    monkeypatch.setattr(P, "_physical_memory", lambda: 2**30)  # pretend a 1 GiB machine
    with pytest.raises(InputError, match="GiB"):
        ntc.uv_to_3d(sphere, 8192)
    with pytest.raises(InputError, match="GiB"):
        ntc.project(np.ones((4, 4, 4)), sphere, 4096, offsets=np.arange(20.0))
    assert ntc.uv_to_3d(sphere, 64)[0].shape == (3, 64, 64)


@pytest.mark.parametrize("grid", ["center", "btc"])
def test_threaded_and_serial_kernels_agree(sphere, rng, grid):
    """Bands on all threads give bit-identical results to one thread (deterministic rule)."""
    corner_uv, ok = P._uv_corners(sphere)
    cv = np.concatenate([sphere.vertices[sphere.faces], sphere.normals[sphere.faces]], 2)
    au, bu, av, bv = K.grid_affine(70, 90, grid)
    res = []
    for par in (False, True):
        out, fid = np.empty((6, 70, 90)), np.empty((70, 90), np.int32)
        n = K.rasterize_kernel(corner_uv, cv, ok, au, bu, av, bv, out, fid, 3, parallel=par)
        data = np.empty((2, 70, 90), np.float32)
        vol = rng.random((60, 64, 70)) if not res else res[0][3]
        K.sample_kernel(vol, out[:3], out[3:], np.array([-1.0, 2.0]), np.ones(3), 1, data, parallel=par)
        res.append((out, fid, n, vol, data))
    (o1, f1, n1, _, d1), (o2, f2, n2, _, d2) = res
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(f1, f2)
    np.testing.assert_array_equal(d1, d2)
    assert n1 == n2 and np.isfinite(d1).sum() > 1000


# -- onion aggregation (reduce=) and per-vertex fields on the UV grid -------------------------


def _onion_case():
    m = ellipsoid_mesh(semi_axes=(12.0, 10.0, 9.0), center=(20.0, 21.0, 22.0), n_lat=24, n_lon=48)
    rng = np.random.default_rng(0)
    vol = rng.random((2, 40, 42, 44)).astype(np.float32) * 100
    return m, ntc.Volume(vol, spacing=(1.0, 1.0, 1.0)), (-3.0, -1.5, 0.0, 1.5, 3.0)


def test_reduce_max_mean_sum_equal_the_reductions_over_the_layers():
    m, vol, offs = _onion_case()
    full = ntc.project(vol, m, 48, offsets=offs)
    for how, ref in (("max", np.max), ("mean", np.mean), ("sum", np.sum)):
        red = ntc.project(vol, m, 48, offsets=offs, reduce=how)
        assert red.data.shape == (2, 1, 48, 48)
        inside = full.mask
        np.testing.assert_allclose(red.data[:, 0][:, inside], ref(full.data, axis=1)[:, inside], rtol=1e-6)
        assert np.all(np.isnan(red.data[:, 0][:, ~inside]))
        # the geometry is the surface's, so measurement works on the result
        np.testing.assert_array_equal(red.positions, full.positions)
        np.testing.assert_array_equal(red.normals, full.normals)
        assert red.offsets.tolist() == [0.0]
        assert red.metadata["reduce"] == how and red.metadata["layer_offsets_um"] == list(offs)
    assert ntc.area_factor(red).shape == (48, 48)


def test_reduce_skips_layers_outside_the_volume():
    m, vol, _ = _onion_case()
    offs = (0.0, 40.0)  # the second layer is outside the volume everywhere
    red = ntc.project(vol, m, 32, offsets=offs, reduce="mean")
    first = ntc.project(vol, m, 32, offsets=(0.0,))
    np.testing.assert_allclose(red.data, first.data, rtol=1e-6)


def test_best_focus_picks_the_sharp_layer():
    m, _, offs = _onion_case()
    # a textured shell at +1.5 µm, a blurred copy elsewhere: the sharp layer is index 3
    z, y, x = np.meshgrid(*[np.arange(n, dtype=float) for n in (40, 42, 44)], indexing="ij")
    rng = np.random.default_rng(1)
    tex = rng.random((40, 42, 44)) * 100
    from scipy.ndimage import gaussian_filter

    blurred = gaussian_filter(tex, 3)
    # a thin shell near the +1.5 µm offset surface (approximated by the ellipsoid of semi-axes + 1.5)
    gz = ((z - 20) / 13.5) ** 2 + ((y - 21) / 11.5) ** 2 + ((x - 22) / 10.5) ** 2
    sharp = np.abs(np.sqrt(gz) - 1) < 0.06
    vol = np.where(sharp, tex, blurred).astype(np.float32)[None]
    full = ntc.project(vol, m, 64, offsets=offs, spacing=1.0)
    bf = ntc.project(vol, m, 64, offsets=offs, spacing=1.0, reduce="best_focus")
    layer = bf.metadata["best_focus_layer"]
    assert layer.shape == (1, 64, 64) and layer.dtype == np.int16
    inside = full.mask
    assert np.all(layer[0][~inside] == -1)
    # the value is the chosen layer's
    li = np.clip(layer[0], 0, None)
    chosen = np.take_along_axis(full.data[0], li[None], axis=0)[0]
    np.testing.assert_array_equal(bf.data[0, 0][inside], chosen[inside])
    # the sharp shell (offsets +1.5 µm from the 12/10/9 µm ellipsoid) wins on most pixels
    assert np.mean(layer[0][inside] == 3) > 0.6
    # one focus map for every channel
    two = np.concatenate([vol, vol[:, ::-1]], axis=0)
    bf2 = ntc.project(two, m, 64, offsets=offs, spacing=1.0, reduce="best_focus", focus_channel=0)
    np.testing.assert_array_equal(bf2.metadata["best_focus_layer"][0], bf2.metadata["best_focus_layer"][1])


def test_reduce_none_is_unchanged_and_bad_reduce():
    m, vol, offs = _onion_case()
    a = ntc.project(vol, m, 32, offsets=offs)
    b = ntc.project(vol, m, 32, offsets=offs, reduce=None)
    np.testing.assert_array_equal(a.data, b.data)
    assert "reduce" not in a.metadata
    with pytest.raises(InputError, match="reduce"):
        ntc.project(vol, m, 32, offsets=offs, reduce="median")
    with pytest.raises(InputError, match="focus_window"):
        ntc.project(vol, m, 32, offsets=offs, reduce="best_focus", focus_window=0)


def test_vertex_field_to_uv_matches_the_bake():
    m = cylinder_mesh()
    for grid in ("center", "btc"):
        pos, nrm = ntc.uv_to_3d(m, (40, 60), grid=grid)
        img = ntc.vertex_field_to_uv(m, m.vertices, (40, 60), grid=grid)
        assert img.shape == (3, 40, 60)
        np.testing.assert_allclose(img, pos, atol=1e-9, equal_nan=True)
        one = ntc.vertex_field_to_uv(m, m.vertices[:, 0], (40, 60), grid=grid)
        assert one.shape == (40, 60)
        np.testing.assert_allclose(one, pos[0], atol=1e-9, equal_nan=True)
    with pytest.raises(InputError, match="values"):
        ntc.vertex_field_to_uv(m, np.zeros(3), 16)
