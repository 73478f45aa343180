"""Tissue flow (surface_velocity, velocity_divergence, velocity_curl, area_rate, flow_maps,
flow_movie, flow.velocity_to_pixels)."""

from __future__ import annotations

import numpy as np

from _harness import case

from ._common import InputError, InputFileNotFoundError, ntc


def _sheet(n: int = 40, shift: float = 0.0, px: float = 0.5, data=None, positions=None, grid="center"):
    """A flat sheet (Z = 5 µm) with a smooth speckle texture shifted by ``shift`` pixels along X."""
    from scipy import ndimage as ndi

    rng = np.random.default_rng(0)
    base = ndi.gaussian_filter(rng.standard_normal((n, n + 8)), 1.2)
    img = ndi.shift(base, (0, shift), order=3, mode="nearest")[:, 4 : 4 + n]
    r, c = np.mgrid[0:n, 0:n].astype(float)
    pos = np.stack([np.full_like(r, 5.0), r * px, c * px]) if positions is None else positions
    nrm = np.stack([np.ones_like(r), 0 * r, 0 * r])
    d = img[None, None] if data is None else data
    return ntc.Projection(data=d.astype(np.float32), positions=pos.astype(np.float32), normals=nrm.astype(np.float32),
                          offsets=[0.0], grid=grid)


def _pair():
    return _sheet(), _sheet(shift=1.0)


# -- inputs of surface_velocity --------------------------------------------------------------------
@case("flow", raises=(InputError, r"p1: expected the size and grid of p0"))
def velocity_frame_shapes_differ():
    ntc.surface_velocity(_sheet(40), _sheet(32))


@case("flow", raises=(InputError, r"p1: expected the size and grid of p0"))
def velocity_frame_grids_differ():
    ntc.surface_velocity(_sheet(), _sheet(grid="btc"))


@case("flow", raises=(InputError, r"p1: expected a Projection"))
def velocity_frame_not_a_projection():
    ntc.surface_velocity(_sheet(), np.zeros((1, 1, 40, 40)))


@case("flow", raises=(InputError, r"p0: positions are all NaN"))
def velocity_missing_geometry():
    n = 40
    ntc.surface_velocity(_sheet(positions=np.full((3, n, n), np.nan)), _sheet())


@case("flow", raises=(InputError, r"p0: .*positions .*(one point|degenerate)"))
def velocity_degenerate_geometry():
    """Every pixel at one point (e.g. a projection made with a zero spacing)."""
    n = 40
    ntc.surface_velocity(_sheet(positions=np.full((3, n, n), 7.0)), _sheet())


@case("flow", raises=(InputError, r"p1: no finite intensity"))
def velocity_nan_frame():
    ntc.surface_velocity(_sheet(), _sheet(data=np.full((1, 1, 40, 40), np.nan)))


@case("flow", raises=(InputError, r"p0: no finite intensity"))
def velocity_nan_first_frame():
    ntc.surface_velocity(_sheet(data=np.full((1, 1, 40, 40), np.nan)), _sheet())


@case("flow", raises=(InputError, r"uniform \(no texture to follow\)"))
def velocity_uniform_frames():
    flat = np.ones((1, 1, 40, 40))
    ntc.surface_velocity(_sheet(data=flat), _sheet(data=flat))


@case("flow", raises=(InputError, r"dt: expected a positive number"))
def velocity_zero_dt():
    ntc.surface_velocity(*_pair(), dt=0)


@case("flow", raises=(InputError, r"dt: expected a positive number"))
def velocity_nan_dt():
    ntc.surface_velocity(*_pair(), dt=float("nan"))


@case("flow", raises=(InputError, r"dt: expected a positive number"))
def velocity_text_dt():
    ntc.surface_velocity(*_pair(), dt="1 min")


@case("flow", raises=(InputError, r"dt: expected a positive number"))
def velocity_bool_dt():
    ntc.surface_velocity(*_pair(), dt=True)


@case("flow", raises=(InputError, r"method: expected one of"))
def velocity_unknown_method():
    ntc.surface_velocity(*_pair(), method="farneback")


@case("flow", raises=(InputError, r"channel: 3 out of range"))
def velocity_channel_out_of_range():
    ntc.surface_velocity(*_pair(), channel=3)


@case("flow", raises=(InputError, r"channel: 'membrane' is not one of"))
def velocity_unknown_channel_name():
    ntc.surface_velocity(*_pair(), channel="membrane")


@case("flow", raises=(InputError, r"layer: 2 out of range"))
def velocity_layer_out_of_range():
    ntc.surface_velocity(*_pair(), layer=2)


@case("flow", raises=(InputError, r"margin: expected a non-negative integer"))
def velocity_negative_margin():
    ntc.surface_velocity(*_pair(), margin=-1)


@case("flow", raises=(InputError, r"margin: expected a non-negative integer"))
def velocity_fractional_margin():
    ntc.surface_velocity(*_pair(), margin=2.5)


@case("flow", raises=(InputError, r"method='piv': the image \(40×40\) is too small"))
def velocity_piv_image_too_small():
    ntc.surface_velocity(*_pair(), method="piv")


@case("flow", raises=(InputError, r"window_size: expected"))
def velocity_piv_zero_window():
    ntc.surface_velocity(*_pair(), method="piv", window_size=0)


@case("flow", raises=(InputError, r"overlap: expected"))
def velocity_piv_overlap_not_below_window():
    ntc.surface_velocity(*_pair(), method="piv", window_size=8, overlap=8)


@case("flow", raises=(InputError, r"search_area_size: expected"))
def velocity_piv_search_below_window():
    ntc.surface_velocity(*_pair(), method="piv", window_size=8, overlap=4, search_area_size=6)


@case("flow", ok=True)
def velocity_of_a_known_shift():
    """1 px along X per frame at 0.5 µm per pixel: 0.5 µm/frame along X, nothing else."""
    v = ntc.surface_velocity(*_pair(), method="ilk")
    ok = np.isfinite(v[0])
    assert ok.mean() > 0.3, ok.mean()
    med = np.median(v[:, ok], axis=1)
    assert abs(med[2] - 0.5) < 0.05 and abs(med[1]) < 0.05 and abs(med[0]) < 1e-9, med


# -- derivatives -----------------------------------------------------------------------------------
@case("flow", raises=(InputError, r"velocity: expected shape \(3, 40, 40\)"))
def divergence_velocity_wrong_shape():
    ntc.velocity_divergence(_sheet(), np.zeros((2, 40, 40)))


@case("flow", raises=(InputError, r"velocity: expected a \(3, H, W\) array of numbers"))
def curl_velocity_strings():
    ntc.velocity_curl(_sheet(), np.full((3, 40, 40), "a"))


@case("flow", raises=(InputError, r"projection: expected a Projection"))
def divergence_of_a_positions_array():
    ntc.velocity_divergence(np.zeros((3, 40, 40)), np.zeros((3, 40, 40)))


@case("flow", raises=(InputError, r"mean_curvature: expected shape \(40, 40\)"))
def area_rate_curvature_wrong_shape():
    ntc.area_rate(_sheet(), np.zeros((3, 40, 40)), mean_curvature=np.zeros((4, 4)))


@case("flow", raises=(InputError, r"velocity: expected shape"))
def velocity_to_pixels_wrong_shape():
    from napari_tissue_cartography.flow import velocity_to_pixels

    velocity_to_pixels(_sheet(), np.zeros((3, 4, 4)))


@case("flow", ok=True)
def divergence_nan_velocity_stays_local():
    """A NaN pixel of the velocity makes NaN around it, nowhere else (no error)."""
    v = np.zeros((3, 40, 40))
    v[2] = np.arange(40)[None, :] * 0.01  # v_x = 0.01 x_px: div = 0.01 / 0.5 µm = 0.02
    v[:, 20, 20] = np.nan
    d = ntc.velocity_divergence(_sheet(), v)
    assert np.isnan(d[20, 20]) and np.isfinite(d).sum() >= 40 * 40 - 5, np.isfinite(d).sum()
    assert np.allclose(d[np.isfinite(d)], 0.02), np.nanmin(d)


# -- movies ----------------------------------------------------------------------------------------
@case("flow", raises=(InputError, r"source: a flow needs at least 2 frames, got 1"))
def movie_one_frame():
    ntc.flow_movie([_sheet()])


@case("flow", raises=(InputError, r"source: a flow needs at least 2 frames, got 0"))
def movie_no_frame():
    ntc.flow_movie([])


@case("flow", raises=(InputError, r"source: expected a movie store \(path\) or a sequence of Projection"))
def movie_not_a_sequence():
    ntc.flow_movie(3)


@case("flow", raises=(InputError, r"source\[1\]: expected a Projection"))
def movie_frame_not_a_projection():
    ntc.flow_movie([_sheet(), np.zeros((1, 1, 40, 40))])


@case("flow", raises=(InputError, r"source\[1\]: expected the size and grid of source\[0\]"))
def movie_frame_shapes_differ():
    """Refused before any pair (not a failed pair at the end of a long run)."""
    ntc.flow_movie([_sheet(40), _sheet(32), _sheet(40)])


@case("flow", raises=(InputError, r"dt: expected a positive number"))
def movie_zero_dt():
    ntc.flow_movie(list(_pair()), dt=0)


@case("flow", raises=(InputError, r"meshes: expected 2 meshes"))
def movie_meshes_wrong_count():
    ntc.flow_movie(list(_pair()), meshes=[None])


@case("flow", raises=(InputError, r"method: expected one of"))
def movie_unknown_method():
    ntc.flow_movie(list(_pair()), method="farneback")


@case("flow", raises=(InputFileNotFoundError, r"no such movie store"))
def movie_store_missing(tmp):
    ntc.flow_movie(tmp / "nothing.ome.zarr")


@case("flow", ok=True)
def movie_nan_frame_is_a_failed_pair():
    """A frame without intensity: its pairs are reported (naming the frame), the others computed."""
    a, b = _pair()
    c = _sheet(data=np.full((1, 1, 40, 40), np.nan))
    table, maps = ntc.flow_movie([a, b, c], method="ilk")
    err = list(table["error"])
    assert not isinstance(err[0], str) and "no finite intensity" in err[1], err
    assert np.isfinite(maps["velocity"][0]).any() and np.isnan(maps["velocity"][1]).all()


# -- found in review (wip-rev-api) -------------------------------------------------------------

def _strip(p, w=1):
    return ntc.Projection(data=p.data[..., :w], positions=p.positions[..., :w], normals=p.normals[..., :w],
                          offsets=[0.0], grid=p.grid)


@case("flow", raises=(InputError, r"p0: a grid of 40 x 1 pixels; the flow needs at least 2 x 2"))
def velocity_one_pixel_wide_grid():
    # was ValueError from skimage's optical flow (np.gradient of a 1-pixel axis)
    ntc.surface_velocity(_strip(_sheet()), _strip(_sheet(shift=1.0)))


@case("flow", raises=(InputError, r"mean_curvature: expected a \(40, 40\) array of numbers"))
def area_rate_mean_curvature_text():
    # was ValueError: could not convert string to float
    p = _sheet()
    ntc.area_rate(p, np.zeros((3, 40, 40)), mean_curvature="a")
