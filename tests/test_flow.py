"""Tissue flow: velocities from projected movies, divergence, curl, area rate (ntc.flow).

Synthetic movies: a sphere (R = 20 µm, 49³ µm volume, 1 µm voxels) carrying an analytic
texture (a sum of plane waves of the direction, wavelength ≈ 8–12 µm on the surface),
projected on a 128 × 256 latitude-longitude grid (≈ 2 px/µm).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

import napari_tissue_cartography as ntc
from napari_tissue_cartography import flow
from napari_tissue_cartography.errors import Cancelled, InputError

C = np.array([24.0, 24.0, 24.0])
R0 = 20.0
SIZE = (128, 256)
_rng = np.random.default_rng(3)
_K = _rng.normal(size=(12, 3))
_K /= np.linalg.norm(_K, axis=1, keepdims=True)
_FREQ = _rng.uniform(10, 16, 12)
_PHASE = _rng.uniform(0, 2 * np.pi, 12)


def texture(d):
    """The material texture as a function of the unit direction d (..., 3)."""
    return sum(np.cos(_FREQ[i] * (d @ _K[i]) + _PHASE[i]) for i in range(len(_K)))


def skew(w):
    """[w]× with [w]× x = np.cross(w, x) on (Z, Y, X) arrays."""
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def volume(rot=np.eye(3), n=49):
    """The texture rotated by ``rot``: value f0(rotᵀ x̂) at x (radially constant)."""
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).astype(float) - C
    d = g / np.maximum(np.linalg.norm(g, axis=-1, keepdims=True), 1e-9)
    return texture(d @ rot).astype(np.float32)


def sphere(radius=R0, rot=np.eye(3)):
    m = ntc.datasets.ellipsoid_mesh(center=(0, 0, 0), semi_axes=(radius,) * 3, n_lat=48, n_lon=96)
    return m.copy(vertices=m.vertices @ rot.T + C)


def interior(shape=SIZE):
    """Away from the seam (left/right edges) and the poles (top/bottom rows)."""
    h, w = shape
    sel = np.zeros(shape, bool)
    sel[int(0.2 * h) : int(0.8 * h), int(0.1 * w) : int(0.9 * w)] = True
    return sel


OMEGA = 0.04 * np.array([0.2, 1.0, 0.3]) / np.linalg.norm([0.2, 1.0, 0.3])  # rad per frame


@pytest.fixture(scope="module")
def rotating_texture():
    """Fixed sphere, texture rotating rigidly by ω per frame: the image moves."""
    m = sphere()
    return m, [ntc.project(volume(expm(t * skew(OMEGA))), m, SIZE) for t in range(3)]


def _check_rotation(p0, maps, where=None):
    v = maps["velocity"]
    x = p0.positions.astype(float) - C[:, None, None]
    exact = np.cross(OMEGA, x, axis=0)
    n = x / np.linalg.norm(x, axis=0)
    sel = interior() if where is None else where
    ok = sel & np.isfinite(v[0])
    assert ok.sum() > 0.9 * sel.sum()
    err = np.linalg.norm(v - exact, axis=0)[ok] / np.linalg.norm(exact, axis=0)[ok]
    w2 = 2 * np.linalg.norm(OMEGA)
    curl_err = np.abs(maps["curl"] - 2 * np.einsum("k,khw->hw", OMEGA, n))[sel]
    return (np.median(err), np.nanmedian(np.abs(maps["divergence"][sel])) / w2, np.nanmedian(curl_err) / w2)


@pytest.mark.parametrize("method", ["optical_flow", "ilk"])
def test_rotating_texture_gives_omega_cross_x(rotating_texture, method):
    m, frames = rotating_texture
    maps = flow.flow_maps(frames[0], frames[1], 1.0, method=method)
    e_v, e_div, e_curl = _check_rotation(frames[0], maps)
    # measured (TV-L1 / ILK): velocity 2.8 % / 3.8 %, |div| 8.7 % / 9.9 %, curl 9.6 % / 11.7 % of 2|ω|
    assert e_v < 0.15
    assert e_div < 0.15
    assert e_curl < 0.15
    # the median curl is 2 ω·n̂ within 5 %
    n = (frames[0].positions.astype(float) - C[:, None, None]) / R0
    ratio = maps["curl"] / (2 * np.einsum("k,khw->hw", OMEGA, n))
    big = interior() & (np.abs(np.einsum("k,khw->hw", OMEGA, n)) > 0.5 * np.linalg.norm(OMEGA))
    assert abs(np.nanmedian(ratio[big]) - 1) < 0.05


def test_dt_scales_velocity(rotating_texture):
    _, frames = rotating_texture
    v1 = ntc.surface_velocity(frames[0], frames[1], 1.0, method="ilk")
    v2 = ntc.surface_velocity(frames[0], frames[1], 2.0, method="ilk")
    np.testing.assert_allclose(v2, v1 / 2, equal_nan=True)


def test_rigidly_moving_surface_gives_omega_cross_x():
    """Mesh and texture rotate together (same UV): the image is still, the positions move."""
    rots = [expm(t * skew(OMEGA)) for t in range(2)]
    frames = [ntc.project(volume(r), sphere(rot=r), SIZE) for r in rots]
    maps = flow.flow_maps(frames[0], frames[1], 1.0, method="ilk")
    assert np.nanmedian(np.hypot(*maps["motion"])[interior()]) < 0.05  # pixels
    e_v, e_div, e_curl = _check_rotation(frames[0], maps)
    assert e_v < 0.05 and e_div < 0.05 and e_curl < 0.05
    # the normal part is only the chord's tilt, θ/2 of the speed
    speed = np.linalg.norm(maps["velocity"], axis=0)
    assert np.nanmedian(np.abs(maps["normal_velocity"][interior()]) / speed[interior()]) < 0.03


def test_growing_sphere_normal_velocity_and_area_rate():
    """A sphere growing at dR/dt (texture attached to the material: the image is still)."""
    dr = 0.2  # µm per frame
    frames = [ntc.project(volume(), m, SIZE) for m in (sphere(R0 - 2), sphere(R0 - 2 + dr))]
    r = R0 - 2
    sel = interior()
    maps = flow.flow_maps(frames[0], frames[1], 1.0, method="ilk")
    vn = maps["normal_velocity"][sel]
    assert np.isfinite(vn).mean() > 0.9
    assert abs(np.nanmedian(vn) / dr - 1) < 0.05
    ar = maps["area_rate"][sel]
    assert abs(np.nanmedian(ar) / (2 * dr / r) - 1) < 0.05
    # measured 4.5 %: the flat faces of the mesh tilt the interpolated normals off the radius
    assert np.nanmedian(np.abs(maps["divergence"][sel])) < 0.08 * (2 * dr / r)
    # with the mesh: its curvature (libigl) instead of the normals' estimate
    ar_mesh = ntc.area_rate(frames[0], maps["velocity"], mesh=sphere(r))[sel]
    assert abs(np.nanmedian(ar_mesh) / (2 * dr / r) - 1) < 0.05


def test_seam_gets_no_velocity(rotating_texture):
    """The rotation (mostly about the polar axis) moves texture across the lat-long seam (image edges)."""
    _, frames = rotating_texture
    v = ntc.surface_velocity(frames[0], frames[1], method="ilk")
    assert np.all(np.isnan(v[:, :, :3])) and np.all(np.isnan(v[:, :, -3:]))
    # where it is finite, no outlier: the largest speed is that of the rotation
    speed = np.linalg.norm(v, axis=0)
    assert np.nanmax(speed) < 1.5 * np.linalg.norm(OMEGA) * R0


def test_flow_movie_sequence_and_cancel(rotating_texture):
    _, frames = rotating_texture
    seen = []
    table, maps = ntc.flow_movie(frames, method="ilk", progress=lambda d, t, msg: seen.append((d, t)))
    assert seen == [(1, 2), (2, 2)]
    assert list(table["pair"]) == [0, 1]
    assert maps["velocity"].shape == (2, 3) + SIZE
    assert maps["divergence"].shape == (2,) + SIZE
    assert np.all(table["mean_abs_normal_velocity"] < 0.05 * np.linalg.norm(OMEGA) * R0)
    assert np.all(np.abs(table["mean_divergence"]) < 0.02)
    with pytest.raises(Cancelled):
        ntc.flow_movie(frames, method="ilk", cancel=lambda: True)


@pytest.mark.parametrize("ngff", ["0.5", "0.4"])
def test_flow_movie_writes_store(tmp_path, rotating_texture, ngff):
    from napari_tissue_cartography.io.zarr import MovieStore

    m, frames = rotating_texture
    p = tmp_path / "movie.ome.zarr"
    st = MovieStore.create(p, (3, 1, 1) + SIZE, parameters={}, offsets=[0.0], grid="center", channel_names=["c"],
                           ngff=ngff)
    for t, f in enumerate(frames):
        st.write_frame(t, f, m, {"frame": t})
    table, maps = ntc.flow_movie(p, method="ilk")
    assert set(maps) == set(flow.FLOW_ARRAYS)
    st = ntc.open_movie(p)
    assert list(st.flow_status()) == [1, 1]
    assert st.flow_arrays()["velocity"].shape == (2, 3) + SIZE
    np.testing.assert_allclose(st.flow_table()["mean_speed"], table["mean_speed"])
    e_v = _check_rotation(frames[0], {nm: np.asarray(st.flow_arrays()[nm][0]) for nm in ("velocity", "divergence", "curl")})[0]
    assert e_v < 0.15
    # a failed frame: its pairs are reported, not computed; the others are
    q = tmp_path / "failed.ome.zarr"
    st = MovieStore.create(q, (3, 1, 1) + SIZE, parameters={}, offsets=[0.0], grid="center", channel_names=["c"],
                           ngff=ngff)
    st.write_frame(0, frames[0], m, {"frame": 0})
    st.write_frame(1, frames[1], m, {"frame": 1})
    st.write_frame(2, None, None, {"frame": 2})
    table, _ = ntc.flow_movie(q, method="ilk")
    assert table["error"].isna().tolist() == [True, False] and "frame 2 failed" in table["error"][1]
    assert list(ntc.open_movie(q).flow_status()) == [1, 0]


def test_bad_inputs(rotating_texture):
    _, frames = rotating_texture
    with pytest.raises(InputError, match="method"):
        ntc.surface_velocity(frames[0], frames[1], method="magic")
    with pytest.raises(InputError, match="dt"):
        ntc.surface_velocity(frames[0], frames[1], dt=0)
    with pytest.raises(InputError, match="p1"):
        ntc.surface_velocity(frames[0], np.zeros((3, 4, 4)))
    with pytest.raises(InputError, match="velocity"):
        ntc.velocity_divergence(frames[0], np.zeros((2,) + SIZE))
    with pytest.raises(InputError, match="2 frames"):
        ntc.flow_movie(frames[:1])


def test_flow_movie_refuses_bad_arguments_before_any_pair(rotating_texture):
    _, frames = rotating_texture
    with pytest.raises(InputError, match="method"):
        ntc.flow_movie(frames, method="magic")
    with pytest.raises(InputError, match="dt"):
        ntc.flow_movie(frames, dt=-1)


# -- a flat sheet with a speckle texture: translation and dilation (tests/_flow_movies.py) --------
@pytest.mark.parametrize("method", ["ilk", "piv"])
def test_plane_translation_and_dilation(method):
    """Speckle on a flat sheet: translation (0.4, -0.6) µm/frame, then dilation g = 1 %/frame."""
    if method == "piv":
        pytest.importorskip("openpiv")  # the `flow` extra; installed in the project's venv and CI
    from _flow_movies import plane_movie, plane_velocity

    frames, cen = plane_movie(2, n=128)
    v = ntc.surface_velocity(frames[0], frames[1], method=method)
    exact = plane_velocity(frames, cen)
    ok = np.isfinite(v[0])
    assert ok.mean() > 0.8
    err = np.linalg.norm(v - exact, axis=0)[ok] / np.linalg.norm(exact, axis=0)[ok]
    # measured: ILK 1.5 %, PIV (32 px windows, 48 px search) 2.0 %
    assert np.median(err) < 0.05
    # the sign of each component (a flipped PIV axis would give -0.4 or +0.6)
    np.testing.assert_allclose(np.nanmedian(v[1:], axis=(1, 2)), [0.4, -0.6], rtol=0.05)
    assert np.all(np.abs(v[0][ok]) < 1e-9)

    g = 0.01
    frames, cen = plane_movie(2, n=128, growth=g)
    maps = flow.flow_maps(frames[0], frames[1], 1.0, method=method)
    mid = (slice(32, 96), slice(32, 96))  # PIV's vectors are constant beyond the window grid
    # measured: ILK 0.0195, PIV 0.0208 (exact 2 g = 0.02)
    assert abs(np.nanmedian(maps["divergence"][mid]) / (2 * g) - 1) < 0.08
    assert abs(np.nanmedian(maps["area_rate"][mid]) / (2 * g) - 1) < 0.08
    assert np.nanmedian(np.abs(maps["curl"][mid])) < 0.25 * 2 * g


def test_piv_without_openpiv_is_a_clear_error(monkeypatch):
    from _flow_movies import plane_movie

    frames, _ = plane_movie(2, n=64)
    monkeypatch.setitem(__import__("sys").modules, "openpiv", None)  # import openpiv -> ImportError
    with pytest.raises(InputError, match=r"method='piv' needs OpenPIV \(pip install openpiv\)"):
        ntc.surface_velocity(frames[0], frames[1], method="piv")


def test_velocity_to_pixels_gives_back_the_image_motion(rotating_texture):
    """On a still surface v = (P(r + f) − P(r)) / dt ≈ J f / dt: g⁻¹ Jᵀ v is the image motion / dt."""
    _, frames = rotating_texture
    maps = flow.flow_maps(frames[0], frames[1], 2.0, method="ilk")
    a = flow.velocity_to_pixels(frames[0], maps["velocity"])
    sel = interior() & np.isfinite(a[0])
    assert sel.sum() > 0.9 * interior().sum()
    err = np.linalg.norm(a - maps["motion"] / 2.0, axis=0)[sel] / np.linalg.norm(maps["motion"] / 2.0, axis=0)[sel]
    # the chord of a finite step on a curved surface vs its tangent: measured median 0.9 %
    assert np.median(err) < 0.03
