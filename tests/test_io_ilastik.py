"""export_for_ilastik: axistags, exact spacing and grid after downsampling, normalisation, no overwrite."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography import OutputExistsError, export_for_ilastik


def _ramp(shape=(20, 40, 60), spacing=(2.0, 0.5, 0.5)):
    """A volume whose value is a linear function of the position in µm: f = z + 2 y + 3 x."""
    z, y, x = (np.arange(n) * s for n, s in zip(shape, spacing))
    data = z[:, None, None] + 2 * y[None, :, None] + 3 * x[None, None, :]
    return ntc.Volume(data.astype(np.float32), spacing), lambda zz, yy, xx: zz + 2 * yy + 3 * xx


def _read(path, name="data"):
    with h5py.File(path, "r") as f:
        d = f[name]
        return d[()], json.loads(d.attrs["axistags"]), dict(d.attrs), dict(f.attrs), d.chunks, d.compression


def _expected(fn, shape, spacing):
    z, y, x = (np.arange(n) * s for n, s in zip(shape, spacing))
    return fn(z[:, None, None], y[None, :, None], x[None, None, :])


@pytest.mark.parametrize("down, shape, spacing", [
    (1, (20, 40, 60), (2.0, 0.5, 0.5)),
    (2, (10, 20, 30), (4.0, 1.0, 1.0)),
    (3, (7, 14, 20), (6.0, 1.5, 1.5)),
    ((1, 4, 4), (20, 10, 15), (2.0, 2.0, 2.0)),
    ("isotropic", (20, 10, 15), (2.0, 2.0, 2.0)),
])
@pytest.mark.parametrize("method", ["linear", "mean"])
def test_downsampling_shape_spacing_and_grid_exact(tmp_path, down, shape, spacing, method):
    vol, fn = _ramp()
    p = export_for_ilastik(vol, tmp_path / "v.h5", downsample=down, method=method)
    data, tags, dattrs, fattrs, chunks, comp = _read(p)
    assert data.shape == shape and data.dtype == np.float32
    assert [a["key"] for a in tags["axes"]] == ["z", "y", "x"]
    assert [a["typeFlags"] for a in tags["axes"]] == [2, 2, 2]
    assert [a["resolution"] for a in tags["axes"]] == list(spacing)
    assert dattrs["element_size_um"].tolist() == list(spacing)
    assert comp == "gzip" and chunks == tuple(min(64, s) for s in shape)
    want = _expected(fn, shape, spacing)  # voxel i at i * new spacing: the grid is not shifted
    if method == "linear":
        assert np.abs(data - want).max() < 1e-3
    else:  # the centred box is exact on a linear ramp away from the borders (clamped there)
        inner = tuple(slice(2, -2) if n > 4 else slice(None) for n in shape)
        assert np.abs(data[inner] - want[inner]).max() < 1e-3
    back = ntc.read_volume(p)
    assert back.shape == (1, *shape) and np.allclose(back.spacing, spacing)


def test_isotropic_given_voxel_size_upsamples_z(tmp_path):
    vol, fn = _ramp()
    p = export_for_ilastik(vol, tmp_path / "v.h5", downsample="isotropic", voxel_size=1.5, method="linear")
    data, tags, *_ = _read(p)
    # z: 20 voxels of 2 µm -> floor(38 / 1.5) + 1 = 26 voxels of 1.5 µm; y: floor(19.5 / 1.5) + 1 = 14
    assert data.shape == (26, 14, 20)
    assert [a["resolution"] for a in tags["axes"]] == [1.5, 1.5, 1.5]
    assert np.abs(data - _expected(fn, data.shape, (1.5, 1.5, 1.5))).max() < 1e-3


def test_mean_removes_aliasing_linear_does_not(tmp_path):
    x = np.arange(64)
    data = np.broadcast_to((x % 2).astype(np.float32), (8, 8, 64))  # a 1-voxel stripe pattern along X
    for method, want in (("mean", 0.5), ("linear", 0.0)):
        p = export_for_ilastik(data, tmp_path / f"{method}.h5", downsample=(1, 1, 2), method=method)
        out = _read(p)[0]
        assert out.shape == (8, 8, 32) and np.allclose(out[:, :, 1:-1], want), method


def test_channels_and_movies_axis_orders(tmp_path):
    vol, _ = _ramp((6, 8, 10), (1.0, 1.0, 1.0))
    two = ntc.Volume(np.stack([vol.data[0], -vol.data[0]]), vol.spacing, ["a", "b"])
    p = export_for_ilastik(two, tmp_path / "c.h5")
    data, tags, _, fattrs, chunks, _ = _read(p)
    assert "".join(a["key"] for a in tags["axes"]) == "czyx" and tags["axes"][0]["typeFlags"] == 1
    assert np.array_equal(data, two.data) and chunks == (1, 6, 8, 10)
    assert json.loads(fattrs["channel_names"]) == ["a", "b"]
    back = ntc.read_volume(p)
    assert np.array_equal(back.data, two.data) and np.allclose(back.spacing, 1.0)
    p = export_for_ilastik(vol.data[0] > 20, tmp_path / "mask.h5")  # a boolean mask: 0 / 1 uint8
    m = _read(p)[0]
    assert m.dtype == np.uint8 and np.array_equal(m, (vol.data[0] > 20).astype(np.uint8))
    frames = [ntc.Volume(vol.data + 100 * t, vol.spacing) for t in range(3)]
    p = export_for_ilastik(frames, tmp_path / "t.h5")
    data, tags, *_ = _read(p)
    assert "".join(a["key"] for a in tags["axes"]) == "tzyx" and tags["axes"][0]["typeFlags"] == 8
    assert data.shape == (3, 6, 8, 10) and np.array_equal(data[2], vol.data[0] + 200)
    assert ntc.n_frames(p) == 3 and np.array_equal(ntc.read_volume(p, t=1).data[0], vol.data[0] + 100)
    p = export_for_ilastik([two, two], tmp_path / "tc.h5", downsample=2)
    data, tags, *_ = _read(p)
    assert "".join(a["key"] for a in tags["axes"]) == "tzyxc" and data.shape == (2, 3, 4, 5, 2)
    assert ntc.read_volume(p, t=0).shape == (2, 3, 4, 5)
    # a plain 5D array (T, C, Z, Y, X) with spacing=
    p = export_for_ilastik(np.stack([two.data] * 2), tmp_path / "a5.h5", spacing=(2, 1, 1))
    assert _read(p)[0].shape == (2, 6, 8, 10, 2)


@pytest.mark.parametrize("dtype, top", [("float32", 1.0), ("uint8", 255), ("uint16", 65535)])
def test_quantile_normalisation(tmp_path, dtype, top):
    rng = np.random.default_rng(0)
    raw = rng.gamma(2.0, 100.0, size=(2, 20, 30, 40)).astype(np.float32)
    raw[1] *= 7  # the channels are normalised separately
    p = export_for_ilastik(raw, tmp_path / "n.h5", normalize=(1, 99), dtype=dtype)
    data, _, _, fattrs, _, _ = _read(p)
    assert data.dtype == np.dtype(dtype) and data.min() == 0 and data.max() == top
    limits = json.loads(fattrs["normalize_values"])
    for c in range(2):
        lo, hi = np.percentile(raw[c], (1, 99))
        assert np.allclose(limits[c], [lo, hi], rtol=1e-6)
        want = np.clip((raw[c] - lo) / (hi - lo), 0, 1) * top
        tol = 1e-5 if dtype == "float32" else 0.5 + 4e-7 * top  # rounding + float32 arithmetic
        assert np.abs(data[c].astype(np.float64) - want).max() <= tol
        # 1 % of the voxels at or below the low percentile, 1 % at or above the high one
        assert abs(np.mean(data[c] == 0) - 0.01) < 0.002 and abs(np.mean(data[c] == top) - 0.01) < 0.002
    assert list(fattrs["normalize_percentiles"]) == [1, 99]
    p = export_for_ilastik(raw, tmp_path / "d.h5", normalize=True)  # default (0.5, 99.5) float32
    assert abs(np.mean(_read(p)[0][0] == 1.0) - 0.005) < 0.001


def test_no_overwrite_unless_asked_and_atomic(tmp_path):
    vol, _ = _ramp((4, 5, 6), (1, 1, 1))
    p = export_for_ilastik(vol, tmp_path / "v.h5")
    before = p.read_bytes()
    with pytest.raises(OutputExistsError, match=r"v\.h5: file exists; pass overwrite=True"):
        export_for_ilastik(vol.data * 2, tmp_path / "v.h5")
    assert p.read_bytes() == before
    export_for_ilastik(ntc.Volume(vol.data * 2, (1, 1, 1)), p, overwrite=True)
    assert np.array_equal(_read(p)[0], vol.data[0] * 2)
    assert sorted(q.name for q in tmp_path.iterdir()) == ["v.h5"]  # no temporary file left
    # the integer dtype is kept when nothing is resampled
    p = export_for_ilastik(np.arange(120, dtype=np.uint16).reshape(4, 5, 6), tmp_path / "u.h5")
    assert _read(p)[0].dtype == np.uint16
