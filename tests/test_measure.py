"""Distortion maps, corrected label measurements and 2D <-> 3D mapping, on analytic surfaces."""

from __future__ import annotations

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography import measure as M
from napari_tissue_cartography.measure import _distortion
from napari_tissue_cartography.datasets import ellipsoid_mesh
from napari_tissue_cartography.types import InputError

R = 10.0
CENTER = np.array([50.0, 60.0, 70.0])


def grid_uv(h, w, grid):
    i, j = np.mgrid[0:h, 0:w].astype(np.float64)
    if grid == "center":
        return (j + 0.5) / w, 1 - (i + 0.5) / h
    return j / (w - 1), 1 - i / (h - 1)


def sphere_projection(n, grid="center", radius=R):
    """Sphere, lat-long UV (u = φ/2π, v = 1 - θ/π), polar axis Z, one layer = z."""
    u, v = grid_uv(n, n, grid)
    phi, th = 2 * np.pi * u, np.pi * (1 - v)
    unit = np.stack([np.cos(th), np.sin(th) * np.cos(phi), np.sin(th) * np.sin(phi)])
    pos = CENTER[:, None, None] + radius * unit
    data = np.stack([pos[:1], 2 * pos[:1]])  # 2 channels, 1 layer: z and 2z
    return ntc.Projection(data=data, positions=pos, normals=unit, offsets=[0.0], grid=grid)


def cylinder_projection(n, radius=8.0, grid="center"):
    """Cylinder along Z, u = angle/2π, v = z / (2πR): isometric up to the scale 2πR/n."""
    u, v = grid_uv(n, n, grid)
    a = 2 * np.pi * u
    pos = np.stack([v * 2 * np.pi * radius, radius * np.cos(a), radius * np.sin(a)])
    nrm = np.stack([0 * a, np.cos(a), np.sin(a)])
    return ntc.Projection(data=pos[None, :1] * 0 + 3.0, positions=pos, normals=nrm, offsets=[0.0], grid=grid)


@pytest.mark.parametrize("grid", ["center", "btc"])
def test_sphere_area_factor_sums_to_4_pi_r2(grid):
    a = ntc.area_factor(sphere_projection(1024, grid))
    assert a.shape == (1024, 1024)
    assert abs(a.sum() / (4 * np.pi * R**2) - 1) < 1e-3
    # per pixel against the analytic R² sinθ dθ dφ (away from the poles and the edge columns)
    n = 1024
    u, v = grid_uv(n, n, grid)
    d = (n - 1) if grid == "btc" else n
    exact = R**2 * np.sin(np.pi * (1 - v)) * (np.pi / d) * (2 * np.pi / d)
    inner = (slice(10, -10), slice(2, -2))
    # float32 positions (the Projection's storage) carry ~1e-4 relative rounding per difference
    np.testing.assert_allclose(a[inner], exact[inner], rtol=3e-3)
    # float64 positions: the central differences are accurate to O(h²)
    pos64 = CENTER[:, None, None] + R * np.stack(
        [np.cos(np.pi * (1 - v)), np.sin(np.pi * (1 - v)) * np.cos(2 * np.pi * u), np.sin(np.pi * (1 - v)) * np.sin(2 * np.pi * u)]
    )
    a64 = ntc.area_factor(pos64, grid=grid)
    np.testing.assert_allclose(a64[inner], exact[inner], rtol=1e-5)
    assert abs(a64.sum() / (4 * np.pi * R**2) - 1) < 1e-4


@pytest.mark.parametrize("grid", ["center", "btc"])
def test_label_tiling_sums_to_sphere_area(grid):
    n = 1024
    proj = sphere_projection(n, grid)
    lab = (np.arange(n)[:, None] * 4 // n) * 4 + (np.arange(n)[None, :] * 4 // n) + 1
    df = ntc.measure_labels(proj, lab)
    assert list(df["label"]) == list(range(1, 17))
    assert df["area_px"].sum() == n * n
    assert abs(df["area_um2"].sum() / (4 * np.pi * R**2) - 1) < 1e-3
    # a band of latitude [θ0, θ1] x a quarter of longitude: area (π/2) R² (cos θ0 - cos θ1)
    th = np.linspace(0, np.pi, 5)
    exact = np.repeat((np.pi / 2) * R**2 * (np.cos(th[:-1]) - np.cos(th[1:])), 4)
    np.testing.assert_allclose(df["area_um2"], exact, rtol=5e-3)
    # the centroid of a polar cap quadrant lies on the analytic axis side
    assert np.all(df["centroid_z"].to_numpy()[:4] > CENTER[0])


def test_disk_on_cylinder_area_perimeter_orientation():
    n, rc = 512, 8.0
    proj = cylinder_projection(n, rc)
    s = 2 * np.pi * rc / n  # µm per pixel along both axes (isometric)
    yy, xx = np.mgrid[:n, :n]
    r = 40.3
    lab = (((yy - 200.3) ** 2 + (xx - 300.7) ** 2) <= r * r).astype(np.int64)
    # a thin bar along the cylinder axis (rows) and one along the circumference (columns)
    lab[(np.abs(yy - 330) < 40) & (np.abs(xx - 80) < 4)] = 2
    lab[(np.abs(yy - 450) < 4) & (np.abs(xx - 300) < 20)] = 3
    df = ntc.measure_labels(proj, lab).set_index("label")
    assert abs(df.loc[1, "area_um2"] / (np.pi * r * r * s * s) - 1) < 0.01
    assert abs(df.loc[1, "perimeter_um"] / (2 * np.pi * r * s) - 1) < 0.01
    # the bars: exact pixel-area rectangles; orientation along Z for bar 2, tangent for bar 3
    assert df.loc[2, "area_um2"] == pytest.approx(79 * 7 * s * s, rel=1e-4)  # chord vs arc: Δ²/6
    assert abs(df.loc[2, "orient_z"]) > 0.999
    assert df.loc[2, "anisotropy"] > 0.95
    o3 = df.loc[3, ["orient_z", "orient_y", "orient_x"]].to_numpy(float)
    a3 = 2 * np.pi * (300 + 0.5) / n
    tangent = np.array([0, -np.sin(a3), np.cos(a3)])
    assert abs(o3 @ tangent) > 0.99
    # the tangent-plane angle from the u direction (image right) towards v (image up)
    assert abs(df.loc[2, "orientation"]) == pytest.approx(np.pi / 2, abs=1e-6)
    assert df.loc[3, "orientation"] == pytest.approx(0, abs=1e-6)
    # the normal is the cylinder's radial direction at the centroid
    assert df.loc[3, "normal_z"] == pytest.approx(0, abs=1e-6)
    assert df.loc[1, "touches_edge"] == False  # noqa: E712
    # intensity: the constant channel
    assert df.loc[1, "mean_c0_l0"] == pytest.approx(3.0)


def test_perimeter_of_a_square_block_and_raw_contour():
    n, rc = 256, 8.0
    proj = cylinder_projection(n, rc)
    s = 2 * np.pi * rc / n
    lab = np.zeros((n, n), int)
    lab[50:110, 60:120] = 7
    df = ntc.measure_labels(proj, lab)
    # the pixel-edge square has side 60 px; marching squares cuts each corner by a diagonal
    # with legs of half a pixel, and the simplification keeps the straight sides and corners
    expect = (4 * 60 - 4 * (1 - np.sqrt(0.5))) * s
    # (the simplification may cut a corner by up to its 1 px tolerance)
    assert df["perimeter_um"][0] == pytest.approx(expect, rel=5e-3)
    assert df["area_px"][0] == 3600
    raw = ntc.measure_labels(proj, lab, perimeter_tolerance=0)
    assert raw["perimeter_um"][0] == pytest.approx(expect, rel=1e-3)
    # a digitised disk: the raw staircase outline is ~5 % too long, the simplified one ~1 %
    yy, xx = np.mgrid[:n, :n]
    disk = (((yy - 128.3) ** 2 + (xx - 127.6) ** 2) <= 30.0**2).astype(int)
    p_raw = ntc.measure_labels(proj, disk, perimeter_tolerance=0)["perimeter_um"][0]
    p_dp = ntc.measure_labels(proj, disk)["perimeter_um"][0]
    exact = 2 * np.pi * 30.0 * s
    assert 0.03 < p_raw / exact - 1 < 0.07
    assert abs(p_dp / exact - 1) < 0.01


def test_intensity_columns_area_weighted():
    proj = sphere_projection(128)
    lab = np.zeros((128, 128), int)
    lab[:64] = 1  # northern hemisphere: z > center
    lab[64:] = 2
    df = ntc.measure_labels(proj, lab)
    # area-weighted mean of z over a hemisphere = center ± R/2 (Archimedes)
    assert df["mean_c0_l0"][0] == pytest.approx(CENTER[0] + R / 2, rel=1e-3)
    assert df["mean_c1_l0"][1] == pytest.approx(2 * (CENTER[0] - R / 2), rel=1e-3)
    assert df["centroid_z"][0] == pytest.approx(CENTER[0] + R / 2, rel=1e-3)
    assert df.attrs["intensity_columns"]["mean_c1_l0"]["channel"] == "channel 1"
    no = ntc.measure_labels(proj, lab, intensity=False)
    assert not any(c.startswith("mean_") for c in no.columns)


def test_path_length_and_points():
    n, rc = 256, 8.0
    proj = cylinder_projection(n, rc)
    s = 2 * np.pi * rc / n
    path = np.array([[10.0, 10.0], [10.0, 110.0], [90.0, 110.0]])
    assert M.path_length_3d(proj, path) == pytest.approx(180 * s, rel=1e-4)
    # a full circle around the cylinder along one row: the circumference (chord error tiny)
    ring = np.array([[100.0, 0.0], [100.0, n - 1.0]])
    assert M.path_length_3d(proj, ring) == pytest.approx(2 * np.pi * rc * (n - 1) / n, rel=1e-4)
    # on the sphere: a meridian from pole to pole is πR
    sp = sphere_projection(512)
    mer = np.array([[0.0, 100.0], [511.0, 100.0]])
    assert M.path_length_3d(sp, mer) == pytest.approx(np.pi * R * 511 / 512, rel=1e-3)
    pts = M.points_to_3d(sp, [[255.5, 0.0 - 0.5 + 128]])  # equator, u = 0.25 -> φ = π/2
    np.testing.assert_allclose(pts[0], CENTER + [0, 0, R], atol=1e-3)
    assert np.isnan(M.points_to_3d(sp, [[-5.0, 3.0]])).all()
    # leading (layer) coordinates of napari points are dropped
    np.testing.assert_allclose(M.points_to_3d(sp, [[0, 255.5, 127.5]]), pts)


def test_tracks_to_3d_per_frame():
    p0 = cylinder_projection(64, 8.0)
    p1 = cylinder_projection(64, 16.0)  # the tissue grew
    tracks = np.array([[1, 0, 31.5, 0.0], [1, 1, 31.5, 0.0]])
    out = M.tracks_to_3d([p0, p1], tracks)
    assert out.shape == (2, 5)
    np.testing.assert_allclose(out[:, 3], [8.0 * np.cos(np.pi / 64), 16.0 * np.cos(np.pi / 64)], rtol=1e-6)
    np.testing.assert_allclose(out[:, :2], tracks[:, :2])
    out1 = M.tracks_to_3d(p0, tracks[:, 1:])
    assert out1.shape == (2, 4)
    with pytest.raises(InputError, match="frame 2"):
        M.tracks_to_3d([p0, p1], [[0, 2, 1.0, 1.0]])


def test_uv_pixel_round_trip_both_grids():
    uv = np.array([[0.0, 0.0], [1.0, 1.0], [0.25, 0.75]])
    rc = M.uv_to_pixel(uv, (100, 200), "btc")
    np.testing.assert_allclose(rc, [[99, 0], [0, 199], [24.75, 49.75]])
    rc = M.uv_to_pixel(uv, (100, 200), "center")
    np.testing.assert_allclose(rc, [[99.5, -0.5], [-0.5, 199.5], [24.5, 49.5]])
    for grid in ("center", "btc"):
        np.testing.assert_allclose(M.pixel_to_uv(M.uv_to_pixel(uv, 64, grid), 64, grid), uv, atol=1e-12)
    with pytest.raises(InputError, match="grid"):
        M.uv_to_pixel(uv, 64, "corner")


def test_points_3d_to_uv_and_labels_to_vertices():
    m = ellipsoid_mesh(CENTER, (R, R, R), 24, 48, polar_axis=0)
    th, ph = 1.0, 2.0
    p = CENTER + 1.3 * R * np.array([np.cos(th), np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph)])
    uv, dist = M.points_3d_to_uv(m, p[None], return_distance=True)
    np.testing.assert_allclose(uv[0], [ph / (2 * np.pi), 1 - th / np.pi], atol=5e-3)
    # the distance is to the polyhedral mesh, a little inside the sphere (chordal error)
    assert 0.3 * R <= dist[0] <= 0.3 * R + R * (1 - np.cos(np.pi / 24))
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        M.points_3d_to_uv(m, np.zeros((4, 2)))
    # labels: left half of the UV square = 1, right half = 2
    proj = sphere_projection(128)
    lab = np.ones((128, 128), int)
    lab[:, 64:] = 2
    vals = M.labels_to_vertex_values(m, proj, lab)
    u = M.vertex_uv(m)[:, 0]
    assert vals.shape == (m.n_vertices,)
    inner = (np.abs(u - 0.5) > 0.02) & (u > 0.02) & (u < 0.98)
    np.testing.assert_array_equal(vals[inner], np.where(u[inner] < 0.5, 1, 2))


def test_mesh_jacobian_area_and_distortion():
    m = ellipsoid_mesh(CENTER, (R, R, R), 48, 96, polar_axis=0)
    d = M.mesh_distortion(m)
    area = ntc.surface_area(m)
    assert (d["area_factor_face"] * d["area_uv"]).sum() == pytest.approx(area, rel=1e-12)
    assert d["area_factor_total"] == pytest.approx(area / d["area_uv"].sum())
    assert not d["flipped_face"].any()
    # lat-long: at the equator 2πR along u vs πR along v -> σ1/σ2 = 2
    eq = np.abs(m.vertices[:, 0] - CENTER[0]) < 0.05 * R
    np.testing.assert_allclose(d["conformal_vertex"][eq], 2.0, rtol=0.01)
    # rasterised per-face Jacobian: the pixel areas add up to the mesh's area (where the UV
    # faces cover the square: the lat-long mesh leaves small gaps at the poles)
    proj = sphere_projection(256)
    a = ntc.area_factor(proj, mesh=m)
    assert a.sum() == pytest.approx(area, rel=2e-3)
    fi = _distortion._rasterize_faces(m, (256, 256), "center")
    covered = fi >= 0
    expect = (d["area_factor_face"][fi[covered]] / 256**2).sum()
    assert a[covered].sum() == pytest.approx(expect, rel=1e-9)


def test_metric_and_angle_distortion():
    n = 256
    cyl = cylinder_projection(n, 8.0)
    g = M.metric_tensor(cyl)
    s2 = (2 * np.pi * 8.0 / n) ** 2
    np.testing.assert_allclose(g[0, 0][2:-2, 2:-2], s2, rtol=1e-4)  # float32 positions
    np.testing.assert_allclose(g[1, 1][2:-2, 2:-2], s2, rtol=1e-3)  # chord vs arc
    np.testing.assert_allclose(g[0, 1][2:-2, 2:-2], 0, atol=1e-9)
    ad = M.angle_distortion(cyl)
    np.testing.assert_allclose(ad[2:-2, 2:-2], 1.0, atol=1e-3)
    sp = sphere_projection(n)
    ad = M.angle_distortion(sp)
    # lat-long on a square image: σ1/σ2 = 2 sinθ ∨ 1/(2 sinθ)
    th = np.pi * (np.arange(n) + 0.5) / n
    exact = np.maximum(2 * np.sin(th), 1 / (2 * np.sin(th)))
    np.testing.assert_allclose(ad[:, n // 3], exact, rtol=2e-3)


def test_seam_jump_uses_continuous_side():
    """Two UV islands touching inside the image: the jump must not leak into the area."""
    n = 128
    proj = cylinder_projection(n, 8.0)
    pos = proj.positions.astype(np.float64).copy()
    pos[:, :, 64:] += np.array([100.0, 0, 0])[:, None, None]  # right half moved far away
    a = M.area_factor(pos)
    ref = M.area_factor(proj.positions.astype(np.float64))
    # the columns beside the jump take the one-sided difference on their own side
    # (the one-sided chord of one step is cos(Δ/2) ≈ 1 - 3e-4 of the central one here), as
    # the image's edge columns 0 and -1 do
    ref1 = ref.copy()
    ref1[:, 63] = ref[:, 0]
    ref1[:, 64] = ref[:, -1]
    np.testing.assert_allclose(a, ref1, rtol=1e-9)
    assert np.isfinite(a).all()


def test_layout_edges_with_nan():
    n = 128
    proj = cylinder_projection(n, 8.0)
    pos = proj.positions.copy()
    pos[:, :20] = np.nan
    pos[:, :, 100:] = np.nan
    a = M.area_factor(pos)
    assert np.isnan(a[:20]).all() and np.isnan(a[:, 100:]).all()
    s2 = (2 * np.pi * 8.0 / n) ** 2
    np.testing.assert_allclose(a[20:, :100], s2, rtol=1e-3)
    # a label reaching the NaN edge is flagged
    lab = np.zeros((n, n), int)
    lab[20:40, 10:30] = 1
    lab[60:70, 50:60] = 2
    df = ntc.measure_labels(pos, lab)
    assert list(df["touches_edge"]) == [True, False]
    assert not any(c.startswith("mean_") for c in df.columns)


def test_bad_input():
    proj = sphere_projection(64)
    with pytest.raises(InputError, match=r"\(H, W\) = \(64, 64\)"):
        ntc.measure_labels(proj, np.zeros((32, 64), int))
    with pytest.raises(InputError, match="integer"):
        ntc.measure_labels(proj, np.full((64, 64), 0.5))
    nanproj = ntc.Projection(
        data=np.zeros((1, 1, 8, 8)), positions=np.full((3, 8, 8), np.nan), normals=np.full((3, 8, 8), np.nan),
        offsets=[0.0],
    )
    with pytest.raises(InputError, match="all NaN"):
        ntc.area_factor(nanproj)
    with pytest.raises(InputError, match="all NaN"):
        ntc.measure_labels(nanproj, np.zeros((8, 8), int))

    class NoPositions:
        positions = None

    with pytest.raises(InputError, match="no positions"):
        ntc.area_factor(NoPositions())
    with pytest.raises(InputError, match=r"\(3, H, W\)"):
        ntc.area_factor(np.zeros((2, 8, 8)))
    with pytest.raises(InputError, match="layer"):
        ntc.measure_labels(proj, np.ones((64, 64), int), layer=3)
    empty = ntc.measure_labels(proj, np.zeros((64, 64), int))
    assert len(empty) == 0 and "area_um2" in empty.columns


def test_baked_projection_of_a_mesh_round_trips():
    """With the package's own UV -> 3D bake: area = mesh area; pixel -> 3D -> UV -> pixel."""
    m = ntc.datasets.embryo_mesh(24, 48)
    area = ntc.surface_area(m)
    for grid in ("center", "btc"):
        pos, nrm = ntc.uv_to_3d(m, 256, grid=grid)
        proj = ntc.Projection(data=pos[None, :1], positions=pos, normals=nrm, offsets=[0.0], grid=grid)
        assert abs(np.nansum(ntc.area_factor(proj)) / area - 1) < 3e-3
        assert abs(np.nansum(ntc.area_factor(proj, mesh=m)) / area - 1) < 3e-3
        rc = np.array([[40.3, 17.2], [128.0, 128.0], [200.5, 250.1]])
        p3 = M.points_to_3d(proj, rc)
        uv = M.points_3d_to_uv(m, p3)
        np.testing.assert_allclose(M.uv_to_pixel(uv, 256, grid), rc, atol=0.05)


def test_btc_oracle_positions_area(shared_data):
    """btc's own 512² bake of the Drosophila mesh: the pixel areas add up to the mesh's area."""
    import tifffile

    d = shared_data / "drosophila"
    m = ntc.read_obj(d / "Drosophila_CAAX-mCherry_mesh_uv.obj")
    pos = tifffile.imread(d / "Drosophila_CAAX-mCherry_3d_coordinates.tif")
    area = ntc.surface_area(m)
    a = ntc.area_factor(pos, grid="btc")
    assert abs(np.nansum(a) / area - 1) < 1e-3
    assert np.array_equal(np.isnan(a), np.isnan(pos[0]))
    am = ntc.area_factor(pos, grid="btc", mesh=m)
    assert abs(np.nansum(am) / area - 1) < 1e-3
    # per pixel the two agree (btc's boundary-band pixels copy one boundary point: area 0)
    both = np.isfinite(a) & np.isfinite(am) & (am > 0)
    assert np.median(np.abs(a[both] / am[both] - 1)) < 0.01


def test_polygon_cell_perimeter_within_two_percent():
    """A hexagonal 'cell' (corners, like an epithelial cell) on the isometric cylinder."""
    from skimage.draw import polygon

    n, rc = 256, 8.0
    proj = cylinder_projection(n, rc)
    s = 2 * np.pi * rc / n
    for rad, ang in ((15.0, 0.1), (40.0, 0.5)):
        t = ang + 2 * np.pi * np.arange(6) / 6
        rr, cc = polygon(128.2 + rad * np.sin(t), 127.7 + rad * np.cos(t), (n, n))
        lab = np.zeros((n, n), int)
        lab[rr, cc] = 1
        df = ntc.measure_labels(proj, lab)
        exact = 6 * 2 * rad * np.sin(np.pi / 6) * s
        assert abs(df["perimeter_um"][0] / exact - 1) < 0.02
        assert abs(df["area_um2"][0] / (1.5 * np.sqrt(3) * rad**2 * s * s) - 1) < 0.03


def test_orientation_angle_and_large_label_ids():
    """Diagonal bars on the isometric cylinder: ±π/4; any label id (no table of size max id)."""
    n = 256
    proj = cylinder_projection(n, 8.0)
    lab = np.zeros((n, n), np.int64)
    t = np.linspace(-30, 30, 400)
    for dt in np.linspace(-3, 3, 13):
        s2 = np.sqrt(2)
        up_right = (np.rint(80 - (t - dt) / s2).astype(int), np.rint(128 + (t + dt) / s2).astype(int))
        down_right = (np.rint(180 + (t + dt) / s2).astype(int), np.rint(128 + (t - dt) / s2).astype(int))
        lab[up_right] = 10**15  # an id far beyond the image size (hashed or tracking ids)
        lab[down_right] = 5
    df = ntc.measure_labels(proj, lab).set_index("label")
    assert list(df.index) == [5, 10**15]
    assert df.loc[10**15, "orientation"] == pytest.approx(np.pi / 4, abs=0.02)
    assert df.loc[5, "orientation"] == pytest.approx(-np.pi / 4, abs=0.02)
    assert df.loc[5, "anisotropy"] > 0.9
    # the same measurements as with small ids
    small = ntc.measure_labels(proj, np.where(lab == 10**15, 7, lab)).set_index("label")
    np.testing.assert_allclose(df.loc[10**15].to_numpy(float), small.loc[7].to_numpy(float))


def test_outline_simplification_kernel_matches_its_reference():
    from scipy import ndimage as ndi
    from skimage.measure import find_contours

    import importlib

    M = importlib.import_module("napari_tissue_cartography.measure._labels")
    img = ndi.gaussian_filter(np.random.default_rng(0).random((256, 256)), 4) > 0.5

    from napari_tissue_cartography._polyline import douglas_peucker_kernel, douglas_peucker_reference

    raw = find_contours(np.pad(img.astype(float), 1), 0.5)
    assert len(raw) > 20
    for c in raw:
        np.testing.assert_array_equal(douglas_peucker_kernel(np.ascontiguousarray(c), 0.5),
                                      douglas_peucker_reference(c, 0.5))
    new = M._contours(img, 0.5)
    assert len(new) == len(raw) and all(len(a) <= len(b) for a, b in zip(new, raw))
    assert sum(len(a) for a in new) < 0.5 * sum(len(b) for b in raw)  # the staircase is simplified


def test_a_mesh_other_than_the_projections_is_refused():
    """mesh= must be the mesh that made the projection (its mesh_hash): another mesh's per-face
    Jacobian would silently describe another map (a 10 % too small ellipsoid gave areas 19 %
    off without a word)."""
    from napari_tissue_cartography.mesh import mesh_hash

    m = ellipsoid_mesh(CENTER, (R, R, R), 48, 96, polar_axis=0)
    other = ellipsoid_mesh(CENTER, (0.9 * R, R, R), 48, 96, polar_axis=0)
    proj = sphere_projection(64)
    proj.metadata = {"mesh_hash": mesh_hash(m)}
    ok = ntc.area_factor(proj, mesh=m)
    assert np.nansum(ok) == pytest.approx(ntc.surface_area(m), rel=5e-2)
    with pytest.raises(InputError, match=r"mesh: not the mesh that made the projection"):
        ntc.area_factor(proj, mesh=other)
    with pytest.raises(InputError, match=r"mesh: not the mesh that made the projection"):
        ntc.velocity_divergence(proj, np.zeros((3,) + proj.positions.shape[1:]), mesh=other)
    # without a recorded hash (a plain Projection built by hand) any mesh is taken as given
    proj.metadata = {}
    assert np.isfinite(ntc.area_factor(proj, mesh=other)).any()
