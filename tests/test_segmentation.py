"""Segmentation building blocks and the pipeline, on analytic volumes with known answers."""

import importlib

import numpy as np
import pytest
from scipy import ndimage as ndi

import napari_tissue_cartography as ntc

G = importlib.import_module("napari_tissue_cartography.segmentation")


def test_segment_is_a_plain_function():
    # ntc.segment is the function of the segmentation module, not a module made callable
    import types

    a = np.zeros((6, 6, 6), np.float32)
    a[2:4, 2:4, 2:4] = 1.0
    assert ntc.segment is G.segment and isinstance(ntc.segment, types.FunctionType)
    assert ntc.segment(a).sum() == 8

SPACING = np.array([2.0, 0.7, 0.7])


def grid_um(shape, spacing):
    return np.meshgrid(*[np.arange(n) * s for n, s in zip(shape, spacing)], indexing="ij", sparse=True)


def ball(shape=(24, 64, 64), spacing=SPACING, center=(23.1, 22.3, 21.9), r=12.0):
    z, y, x = grid_um(shape, spacing)
    return np.sqrt((z - center[0]) ** 2 + (y - center[1]) ** 2 + (x - center[2]) ** 2) < r


def dice(a, b):
    return 2 * np.logical_and(a, b).sum() / (a.sum() + b.sum())


def centroid_um(mask, spacing):
    return np.argwhere(mask).mean(axis=0) * spacing


def test_smooth_sigma_is_in_micrometres_per_axis():
    a = np.zeros((41, 81, 81), np.float32)
    a[20, 40, 40] = 1.0
    sp = np.array([1.5, 0.5, 0.5])
    out = G.smooth(a, 2.0, sp)
    assert out.sum() == pytest.approx(1.0, rel=1e-4)
    for ax in range(3):
        prof = out.sum(axis=tuple(i for i in range(3) if i != ax))
        x = (np.arange(a.shape[ax]) - a.shape[ax] // 2) * sp[ax]
        std = np.sqrt((prof * x**2).sum() / prof.sum())
        assert std == pytest.approx(2.0, rel=0.05)  # 2 µm along every axis
    with pytest.raises(ntc.InputError, match="sigma"):
        G.smooth(a, -1.0, sp)


def test_threshold_otsu_and_value(rng):
    truth = ball()
    img = np.where(truth, 1000.0, 200.0) + rng.normal(0, 60, truth.shape)
    t = G.threshold_value(img, "otsu")
    assert 400 < t < 800
    assert dice(G.apply_threshold(img, "otsu"), truth) > 0.98
    assert dice(G.apply_threshold(-img, "otsu", inside="dark"), truth) > 0.98
    assert dice(G.apply_threshold(img, 600.0), truth) > 0.98
    with pytest.raises(ntc.InputError, match="outside the data range"):
        G.threshold_value(img, 5000.0)
    with pytest.raises(ntc.InputError, match="otsu"):
        G.threshold_value(img, "mean")


def test_morphology_radii_in_micrometres():
    fp = G.ellipsoid_footprint(2.1, SPACING)  # 2.1 µm: 1 voxel along z, 3 along y and x
    assert fp.shape == (3, 7, 7)
    assert fp[1, 3, 3] and fp[0, 3, 3] and fp[1, 0, 3] and not fp[0, 0, 3]
    truth = ball()
    # a slit of 1.4 µm (2 voxels along y) through the ball is bridged by a 1.5 µm closing
    cut = truth.copy()
    cut[:, 31:33, :] = False
    closed = G.binary_close(cut, 1.5, SPACING)
    assert dice(closed, truth) > 0.99
    assert closed[:, 31:33].sum() > 0.9 * truth[:, 31:33].sum()
    # a thin spike is removed by an opening of 1.5 µm, the ball stays
    spike = truth.copy()
    spike[11, 32, :] = True
    opened = G.binary_open(spike, 1.5, SPACING)
    assert not opened[11, 32, :5].any() and dice(opened, truth) > 0.98
    # objects touching the border are not eroded by the border
    half = ball(center=(0.0, 22.3, 21.9))
    assert dice(G.binary_close(half, 1.5, SPACING), half) > 0.995


def test_fill_holes_and_largest_component():
    truth = ball()
    hollow = truth & ~ball(r=6.0)
    assert dice(G.fill_holes(hollow), truth) == 1.0
    speck = truth.copy()
    speck[2, 2, 2] = True
    speck[2:4, 60:63, 60:63] = True
    assert np.array_equal(G.keep_largest_component(speck), truth)


def test_downsample_exact_coordinates_on_a_linear_ramp():
    sp = np.array([1.0, 0.5, 0.25])
    shape = (12, 18, 20)
    z, y, x = grid_um(shape, sp)
    ramp = (3.0 * z - 2.0 * y + 5.0 * x + 1.0) * np.ones(shape)
    f = (2, 3, 4)
    data, sp2, origin = G.downsample(ramp, f, sp)
    assert data.shape == (6, 6, 5)
    assert np.allclose(sp2, [2.0, 1.5, 1.0]) and np.allclose(origin, [0.5, 0.5, 0.375])
    zc, yc, xc = [origin[k] + np.arange(data.shape[k]) * sp2[k] for k in range(3)]
    expect = 3.0 * zc[:, None, None] - 2.0 * yc[None, :, None] + 5.0 * xc[None, None, :] + 1.0
    # a linear field's block mean is its value at the block centre: exact placement
    assert np.allclose(data, expect, atol=1e-4)
    # back to the full grid: linear interpolation of a linear field is exact inside
    back = G.resample_to_grid(data, shape, f)
    inner = (slice(1, -1), slice(1, -2), slice(2, -2))
    assert np.allclose(back[inner], ramp[inner], atol=1e-3)
    # Volume input and multichannel
    vol = ntc.Volume(np.stack([ramp, 2 * ramp]), spacing=sp)
    d2, s2, o2 = G.downsample(vol, f)
    assert d2.shape == (2, 6, 6, 5) and np.allclose(d2[1], 2 * data, atol=1e-3) and np.allclose(o2, origin)


def test_downsample_partial_blocks_and_bad_factor():
    a = np.arange(5 * 4 * 3, dtype=float).reshape(5, 4, 3)
    d, _, _ = G.downsample(a, 2)
    assert d.shape == (3, 2, 2)
    assert d[2, 0, 1] == pytest.approx(a[4, 0:2, 2:3].mean())  # trailing partial block: mean of what is there
    with pytest.raises(ntc.InputError, match="integer"):
        G.downsample(a, 1.5)
    with pytest.raises(ntc.InputError, match="integer"):
        G.downsample(a, 0)


def test_segment_pipeline_noisy_ball(rng):
    truth = ball()
    img = (np.where(truth, 900.0, 300.0) + rng.normal(0, 150, truth.shape)).astype(np.float32)
    img[3:6, 5:10, 5:10] = 2000.0  # a bright speck: removed by largest_component
    raw = G.apply_threshold(img, "otsu")
    m = G.segment(img, spacing=SPACING, sigma=1.0)
    assert m.dtype == bool and m.shape == truth.shape
    assert dice(m, truth) > 0.97 and dice(m, truth) > dice(raw, truth)
    assert not m[3:6, 5:10, 5:10].any()
    assert np.allclose(centroid_um(m, SPACING), centroid_um(truth, SPACING), atol=0.1)
    vol = ntc.Volume(np.stack([np.zeros_like(img), img]), spacing=SPACING)
    assert np.array_equal(G.segment(vol, channel=1, sigma=1.0), m)
    dark = G.segment(-img, spacing=SPACING, sigma=1.0, inside="dark")
    assert dice(dark, m) > 0.995  # Otsu's histogram bins differ slightly for -img


def test_segment_downsampled_maps_back_without_shift(rng):
    sp = np.array([1.0, 0.5, 0.5])
    truth = ball((40, 80, 80), sp, (20.2, 19.7, 20.4), 13.0)
    img = np.where(truth, 1.0, 0.0).astype(np.float32) + rng.normal(0, 0.05, truth.shape).astype(np.float32)
    m2 = G.segment(img, spacing=sp, downsample=2)
    assert m2.shape == truth.shape
    assert dice(m2, truth) > 0.97
    # no half-voxel shift: the centroid stays put to a tenth of a fine voxel
    assert np.allclose(centroid_um(m2, sp), centroid_um(truth, sp), atol=0.1 * sp.min())
    # what btc's placement would do: the coarse mask put at k * f * spacing
    coarse = (G.downsample(img, 2, sp)[0] > 0.5).astype(np.float32)
    idx = np.indices(truth.shape, dtype=np.float32) / 2.0  # fine voxel i <- coarse coordinate i / f
    btc_like = ndi.map_coordinates(coarse, idx, order=1, mode="nearest") > 0.5
    shift = centroid_um(btc_like, sp) - centroid_um(truth, sp)
    assert np.allclose(shift, -0.5 * sp, atol=0.1 * sp.min())  # -(f - 1) / 2 voxels


def test_segment_level_set_methods(rng):
    truth = ball()
    img = (np.where(truth, 1.0, 0.0) + rng.normal(0, 0.2, truth.shape)).astype(np.float32)
    img = ndi.gaussian_filter(img, 1.0)
    for method in ("chan_vese", "geodesic"):
        m = G.segment(img, spacing=SPACING, method=method, iterations=10, balloon=0.0)
        assert dice(m, truth) > 0.93, method
    with pytest.raises(ntc.InputError, match="method"):
        G.segment(img, spacing=SPACING, method="watershed")


def test_segment_bad_inputs():
    with pytest.raises(ntc.InputError, match="2D"):
        G.segment(np.zeros((10, 10)))
    a = np.zeros((8, 8, 8), np.float32)
    a[2:5, 2:5, 2:5] = 1
    a[0, 0, 0] = np.nan
    with pytest.raises(ntc.InputError, match="NaN"):
        G.segment(a)
    with pytest.raises(ntc.InputError, match="constant"):
        G.segment(np.ones((8, 8, 8)))
    with pytest.raises(ntc.InputError, match="inside"):
        G.segment(np.arange(512.0).reshape(8, 8, 8), inside="middle")
    for bad in (None, [0.5], "median"):
        with pytest.raises(ntc.InputError, match="threshold: expected 'otsu' or a number"):
            G.segment(np.arange(512.0).reshape(8, 8, 8), threshold=bad)


def test_segment_real_drosophila_and_organoid(shared_data):
    import tifffile

    a = tifffile.imread(shared_data / "drosophila" / "Drosophila_CAAX-mCherry-tiny.tif")
    sp = np.array([190 / 48, 509 / 128, 188 / 47]) * 1.05  # see tests/test_surface.py
    m = G.segment(a, spacing=sp)
    lab, n = ndi.label(m)
    assert n == 1 and not ndi.binary_fill_holes(m)[~m].any()
    vol_um3 = m.sum() * np.prod(sp)
    # btc's remeshed embryo encloses about 9.4e6 µm³ (its signed volume); the mask agrees to 10 %
    assert vol_um3 == pytest.approx(9.45e6, rel=0.10)
    o = tifffile.imread(shared_data / "organoid" / "Neural_tube_organoid_DAPI_betaCat-small.tif")
    vol = ntc.Volume(np.moveaxis(o, 1, 0), spacing=(3.34, 3.41, 3.41))
    mo = G.segment(vol, channel=1, sigma=6.8, downsample=(1, 2, 2))
    assert mo.shape == (31, 114, 114) and ndi.label(mo)[1] == 1
    assert 0.2 < mo.mean() < 0.8
