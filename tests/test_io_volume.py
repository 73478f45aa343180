"""Volume readers: tif axes and µm spacing (ImageJ / OME / plain), memmap / lazy, h5, ilastik."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from napari_tissue_cartography import InputError, Volume
from napari_tissue_cartography.io.obj import InputWarning
from napari_tissue_cartography.io.volume import n_frames, read_ilastik, read_volume, unit_to_um

tifffile = pytest.importorskip("tifffile")
h5py = pytest.importorskip("h5py")


@pytest.fixture
def zcyx():
    """(Z=4, C=3, Y=10, X=12) uint16 with distinct values everywhere."""
    return np.arange(4 * 3 * 10 * 12, dtype=np.uint16).reshape(4, 3, 10, 12)


# -- reference data --------------------------------------------------------------------------


def test_organoid_is_channel_first_with_imagej_spacing(shared_data):
    path = shared_data / "organoid/Neural_tube_organoid_DAPI_betaCat-small.tif"
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        vol = read_volume(path)
    assert isinstance(vol, Volume)
    assert vol.shape == (2, 31, 114, 114)
    # ImageJ: spacing=3.340934043219543 (z), unit=micron, XResolution 293040/1000000 px per µm
    np.testing.assert_allclose(vol.spacing, [3.340934043219543, 1e6 / 293040, 1e6 / 293040], rtol=1e-12)
    raw = tifffile.imread(path)  # (Z, C, Y, X)
    assert raw.shape == (31, 2, 114, 114)
    np.testing.assert_array_equal(vol.data, raw.transpose(1, 0, 2, 3))
    assert vol.data.dtype == np.uint16 and vol.data.dtype.isnative  # ImageJ files are big-endian
    assert vol.path == str(path)


def test_drosophila_tiny_without_spacing_warns(shared_data):
    path = shared_data / "drosophila/Drosophila_CAAX-mCherry-tiny.tif"
    with pytest.warns(InputWarning, match=r"Drosophila_CAAX-mCherry-tiny\.tif: no voxel size.*assuming 1 µm"):
        vol = read_volume(path)
    assert vol.shape == (1, 48, 128, 47)
    np.testing.assert_array_equal(vol.spacing, [1, 1, 1])
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)  # explicit spacing: no warning
        vol = read_volume(path, spacing=1.05)
    np.testing.assert_array_equal(vol.spacing, [1.05, 1.05, 1.05])
    assert vol.data.dtype == np.uint16 and vol.data.dtype.isnative  # big-endian in the file
    np.testing.assert_array_equal(vol.data[0], tifffile.imread(path))


# -- ImageJ / OME / plain tif spacing ---------------------------------------------------------


@pytest.mark.parametrize(
    "unit, factor",
    [("um", 1.0), ("micron", 1.0), ("\\u00B5m", 1.0), ("nm", 1e-3), ("mm", 1e3)],
)
def test_imagej_spacing_and_units(tmp_path, zcyx, unit, factor):
    p = tmp_path / "ij.tif"
    tifffile.imwrite(
        p, zcyx, imagej=True, resolution=(1 / 0.25, 1 / 0.5), metadata={"axes": "ZCYX", "spacing": 2.5, "unit": unit}
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        vol = read_volume(p)
    assert vol.shape == (3, 4, 10, 12)
    np.testing.assert_allclose(vol.spacing, np.array([2.5, 0.5, 0.25]) * factor, rtol=1e-6)
    np.testing.assert_array_equal(vol.data, zcyx.transpose(1, 0, 2, 3))
    # explicit spacing overrides the file
    np.testing.assert_array_equal(read_volume(p, spacing=(3, 2, 1)).spacing, [3, 2, 1])


def test_ome_spacing_units_and_channel_names(tmp_path, zcyx):
    p = tmp_path / "a.ome.tif"
    md = {
        "axes": "ZCYX",
        "PhysicalSizeX": 0.2,
        "PhysicalSizeY": 300.0,
        "PhysicalSizeYUnit": "nm",
        "PhysicalSizeZ": 0.002,
        "PhysicalSizeZUnit": "mm",
        "Channel": {"Name": ["dapi", "actin", "membrane"]},
    }
    tifffile.imwrite(p, zcyx, ome=True, metadata=md)
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        vol = read_volume(p)
    np.testing.assert_allclose(vol.spacing, [2.0, 0.3, 0.2], rtol=1e-12)
    assert vol.channel_names == ["dapi", "actin", "membrane"]
    np.testing.assert_array_equal(vol.data, zcyx.transpose(1, 0, 2, 3))


def test_plain_tif_resolution_in_centimeters(tmp_path):
    a = np.zeros((5, 8, 9), np.uint8)
    p = tmp_path / "cm.tif"
    # 20000 px per cm = 0.5 µm per px; no z information -> warning for Z only
    tifffile.imwrite(p, a, resolution=(20000, 40000), resolutionunit="CENTIMETER")
    with pytest.warns(InputWarning, match="axis Z"):
        vol = read_volume(p)
    np.testing.assert_allclose(vol.spacing, [1.0, 0.25, 0.5])
    assert vol.shape == (1, 5, 8, 9)


def test_single_plane_needs_no_z_spacing(tmp_path):
    p = tmp_path / "plane.tif"
    tifffile.imwrite(p, np.ones((6, 7), np.float32), imagej=True, resolution=(2, 2), metadata={"unit": "um"})
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        vol = read_volume(p)
    assert vol.shape == (1, 1, 6, 7)
    np.testing.assert_allclose(vol.spacing, [1.0, 0.5, 0.5])


@pytest.mark.parametrize(
    "u, f",
    [("µm", 1), ("μm", 1), ("\\u00B5m", 1), ("MICRON", 1), (b"nm", 1e-3), ("mm", 1e3), ("inch", 25400), ("pixel", None), (None, None)],
)
def test_unit_to_um(u, f):
    assert unit_to_um(u) == f


# -- axes ------------------------------------------------------------------------------------


def test_time_axis_needs_t(tmp_path):
    a = np.arange(3 * 4 * 2 * 5 * 6, dtype=np.uint16).reshape(3, 4, 2, 5, 6)  # T Z C Y X
    p = tmp_path / "t.tif"
    tifffile.imwrite(p, a, imagej=True, metadata={"axes": "TZCYX", "spacing": 1, "unit": "um"}, resolution=(1, 1))
    with pytest.raises(InputError, match=r"t\.tif: the image has a time axis with 3 frames; pass t="):
        read_volume(p)
    vol = read_volume(p, t=2)
    np.testing.assert_array_equal(vol.data, a[2].transpose(1, 0, 2, 3))
    with pytest.raises(InputError, match="t=5 out of range"):
        read_volume(p, t=5)


def test_n_frames_from_metadata(tmp_path):
    import h5py

    a = np.zeros((3, 4, 2, 5, 6), np.uint16)  # T Z C Y X
    tifffile.imwrite(tmp_path / "t.tif", a, imagej=True, metadata={"axes": "TZCYX"})
    tifffile.imwrite(tmp_path / "tz.tif", a[:, :, 0], imagej=True, metadata={"axes": "TZYX"})
    tifffile.imwrite(tmp_path / "z.tif", a[0], imagej=True, metadata={"axes": "ZCYX"})
    assert n_frames(tmp_path / "t.tif") == 3 and n_frames(tmp_path / "tz.tif") == 3
    assert n_frames(tmp_path / "z.tif") == 1
    tifffile.imwrite(tmp_path / "plain.tif", a[:, :, 0], photometric="minisblack")  # 4D without axes: not a time axis
    assert n_frames(tmp_path / "plain.tif") == 1
    assert n_frames(tmp_path / "plain.tif", axes="TZYX") == 3
    tags = json.dumps({"axes": [{"key": k} for k in "tzyxc"]})
    with h5py.File(tmp_path / "il.h5", "w") as f:
        f.create_dataset("exported_data", data=np.zeros((7, 3, 4, 5, 2), np.float32)).attrs["axistags"] = tags
    with h5py.File(tmp_path / "il_noaxistags.h5", "w") as f:
        f.create_dataset("exported_data", data=np.zeros((7, 3, 4, 5, 2), np.float32))
    with h5py.File(tmp_path / "vol.h5", "w") as f:
        f.create_dataset("raw", data=np.zeros((5, 2, 3, 4), np.float32))
    assert n_frames(tmp_path / "il.h5") == 7 and n_frames(tmp_path / "il_noaxistags.h5") == 7
    assert n_frames(tmp_path / "vol.h5") == 1 and n_frames(tmp_path / "vol.h5", axes="TZYX") == 5
    with pytest.raises(InputError, match="nope"):
        n_frames(tmp_path / "nope.tif")


def test_axes_override_and_inference(tmp_path):
    rng = np.random.default_rng(0)
    czyx = rng.integers(0, 1000, size=(2, 9, 10, 11)).astype(np.uint16)
    p = tmp_path / "plain.tif"
    tifffile.imwrite(p, czyx, photometric="minisblack")
    with pytest.warns(InputWarning):
        vol = read_volume(p)  # no axes: (2, 9) -> the small axis is C
    np.testing.assert_array_equal(vol.data, czyx)
    vol = read_volume(p, axes="CZYX", spacing=1)
    np.testing.assert_array_equal(vol.data, czyx)
    vol = read_volume(p, axes="ZCYX", spacing=1)  # the user's word wins
    np.testing.assert_array_equal(vol.data, czyx.transpose(1, 0, 2, 3))
    with pytest.raises(InputError, match="has 3 letters"):
        read_volume(p, axes="ZYX")


def test_3d_plain_tif_is_zyx(tmp_path):
    a = np.arange(3 * 4 * 5, dtype=np.float32).reshape(3, 4, 5)
    p = tmp_path / "z.tif"
    tifffile.imwrite(p, a, photometric="minisblack")
    vol = read_volume(p, spacing=(2, 1, 1))
    assert vol.shape == (1, 3, 4, 5)
    np.testing.assert_array_equal(vol.data[0], a)


def test_rgb_samples_become_channels(tmp_path):
    a = np.random.default_rng(1).integers(0, 255, size=(4, 6, 7, 3), dtype=np.uint8)  # Z Y X S
    p = tmp_path / "rgb.tif"
    tifffile.imwrite(p, a, photometric="rgb")
    vol = read_volume(p, spacing=1)
    assert vol.shape == (3, 4, 6, 7)
    np.testing.assert_array_equal(vol.data, np.moveaxis(a, -1, 0))


# -- memory mapping / lazy loading -----------------------------------------------------------


def test_uncompressed_tif_is_memory_mapped(tmp_path, zcyx):
    p = tmp_path / "m.tif"
    tifffile.imwrite(p, zcyx, imagej=True, metadata={"axes": "ZCYX"})
    vol = read_volume(p, spacing=1, lazy=True)
    base = vol.data
    while not isinstance(base, np.memmap) and getattr(base, "base", None) is not None:
        base = base.base
    assert isinstance(base, np.memmap)
    assert not vol.data.flags.writeable  # read-only: a pipeline bug cannot change the file
    eager = read_volume(p, spacing=1)  # small: read into memory by default
    assert not isinstance(eager.data, np.memmap) and eager.data.flags.writeable
    np.testing.assert_array_equal(eager.data, vol.data)


def test_large_uncompressed_tif_is_mapped_by_default(tmp_path, zcyx, monkeypatch):
    import napari_tissue_cartography.io.volume as vm

    p = tmp_path / "m.tif"
    tifffile.imwrite(p, zcyx, imagej=True, metadata={"axes": "ZCYX"})
    monkeypatch.setattr(vm, "MEMMAP_BYTES", 100)
    vol = read_volume(p, spacing=1)
    assert not vol.data.flags.writeable  # a read-only map of the file
    np.testing.assert_array_equal(vol.data, zcyx.transpose(1, 0, 2, 3))
    assert not isinstance(read_volume(p, spacing=1, lazy=False).data, np.memmap)


def test_compressed_tif_lazy_with_dask(tmp_path, zcyx):
    da = pytest.importorskip("dask.array")
    p = tmp_path / "c.tif"
    tifffile.imwrite(p, zcyx, compression="zlib", photometric="minisblack", metadata={"axes": "ZCYX"})
    vol = read_volume(p, spacing=1, lazy=True)
    assert isinstance(vol.data, da.Array)
    np.testing.assert_array_equal(vol.data.compute(), zcyx.transpose(1, 0, 2, 3))
    eager = read_volume(p, spacing=1)
    assert isinstance(eager.data, np.ndarray)
    np.testing.assert_array_equal(eager.data, zcyx.transpose(1, 0, 2, 3))


def test_lazy_threshold(tmp_path, zcyx, monkeypatch):
    da = pytest.importorskip("dask.array")
    import napari_tissue_cartography.io.volume as vm

    p = tmp_path / "c.tif"
    tifffile.imwrite(p, zcyx, compression="zlib", photometric="minisblack", metadata={"axes": "ZCYX"})
    monkeypatch.setattr(vm, "LAZY_BYTES", 100)
    assert isinstance(read_volume(p, spacing=1).data, da.Array)


# -- HDF5 and ilastik ------------------------------------------------------------------------


def _axistags(keys, res=None):
    res = res or {}
    return json.dumps(
        {"axes": [{"key": k, "typeFlags": 2, "resolution": res.get(k, 0), "description": ""} for k in keys]}
    )


@pytest.mark.parametrize(
    "order, kind",
    [(o, k) for o in ["zyxc", "czyx", "tzyxc", "yxc", "xyzc", "zcyx"] for k in ["str", "bytes", "missing"]
     if not (k == "missing" and o in ("xyzc", "zcyx"))],  # unusual orders need their axistags
)  # fmt: skip
def test_ilastik_layouts(tmp_path, order, kind):
    rng = np.random.default_rng(5)
    size = {"t": 2, "c": 3, "z": 6, "y": 7, "x": 8}
    canon = "".join(k for k in "tczyx" if k in order)
    ref = rng.random(tuple(size[k] for k in canon)).astype(np.float32)
    arr = np.transpose(ref, [canon.index(k) for k in order])
    p = tmp_path / "probs.h5"
    with h5py.File(p, "w") as f:
        ds = f.create_dataset("exported_data", data=arr)
        tags = _axistags(order, {"z": 2.0, "y": 0.5, "x": 0.25})
        if kind == "str":
            ds.attrs["axistags"] = tags
        elif kind == "bytes":
            ds.attrs["axistags"] = np.bytes_(tags.encode())
    kw = {"t": 1} if "t" in order else {}
    want = ref[1] if "t" in order else ref  # (c, z, y, x) or (c, y, x)
    if "z" not in order:
        want = want[:, None]
    if kind == "missing":
        with pytest.warns(InputWarning, match="assuming 1 µm"):
            vol = read_ilastik(p, **kw)
        if "z" not in order:
            np.testing.assert_array_equal(vol.spacing, [1, 1, 1])
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("error", InputWarning)
            vol = read_ilastik(p, **kw)
        np.testing.assert_array_equal(vol.spacing, [2.0 if "z" in order else 1.0, 0.5, 0.25])
        vol2 = read_volume(p, **kw)  # read_volume recognises the export
        np.testing.assert_array_equal(vol2.data, vol.data)
        assert vol2.channel_names == vol.channel_names
    assert vol.shape == want.shape
    np.testing.assert_array_equal(vol.data, want)
    assert vol.channel_names == ["class 0", "class 1", "class 2"]


def test_ilastik_time_axis_requires_t(tmp_path):
    p = tmp_path / "t.h5"
    with h5py.File(p, "w") as f:
        f.create_dataset("exported_data", data=np.zeros((4, 3, 5, 6, 2), np.float32)).attrs["axistags"] = _axistags(
            "tzyxc"
        )
    with pytest.raises(InputError, match=r"t\.h5: the dataset 'exported_data' has a time axis with 4 frames; pass t="):
        read_ilastik(p)
    assert read_ilastik(p, t=3, spacing=1).shape == (2, 3, 5, 6)


def test_ilastik_simple_segmentation_splits_into_classes(tmp_path):
    lab = np.zeros((4, 5, 6, 1), np.uint8)
    lab[..., 0] = 1
    lab[1:3, 2:4, 1:5, 0] = 2
    lab[0, 0, 0, 0] = 3
    p = tmp_path / "seg.h5"
    with h5py.File(p, "w") as f:
        f.create_dataset("exported_data", data=lab).attrs["axistags"] = _axistags("zyxc")
    vol = read_ilastik(p, spacing=1)
    assert vol.shape == (3, 4, 5, 6) and vol.channel_names == ["class 0", "class 1", "class 2"]
    np.testing.assert_array_equal(vol.data.sum(axis=0), 1)  # exactly one class per voxel
    np.testing.assert_array_equal(vol.data[1], (lab[..., 0] == 2).astype(np.uint8))
    assert vol.data[1].sum() == 2 * 2 * 4 and vol.data[2].sum() == 1
    raw = read_ilastik(p, spacing=1, split_labels=False)
    np.testing.assert_array_equal(raw.data[0], lab[..., 0])


def test_generic_h5_dataset_choice_and_element_size(tmp_path):
    rng = np.random.default_rng(2)
    a = rng.random((4, 5, 6))
    p = tmp_path / "g.h5"
    with h5py.File(p, "w") as f:
        d = f.create_dataset("group/raw", data=a)
        d.attrs["element_size_um"] = [2.0, 0.5, 0.5]
        f.create_dataset("meta", data=np.arange(3))
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        vol = read_volume(p)  # the only 3D dataset
    np.testing.assert_array_equal(vol.data[0], a)
    np.testing.assert_array_equal(vol.spacing, [2.0, 0.5, 0.5])
    with h5py.File(p, "a") as f:
        f.create_dataset("other", data=a)
    with pytest.raises(InputError, match=r"g\.h5: 2 3D\+ datasets; pass dataset="):
        read_volume(p)
    np.testing.assert_array_equal(read_volume(p, dataset="other", spacing=1).data[0], a)


def test_h5_lazy(tmp_path):
    da = pytest.importorskip("dask.array")
    p = tmp_path / "l.h5"
    a = np.arange(2 * 3 * 4 * 5, dtype=np.float32).reshape(3, 4, 5, 2)
    with h5py.File(p, "w") as f:
        f.create_dataset("exported_data", data=a, chunks=(1, 4, 5, 2)).attrs["axistags"] = _axistags("zyxc")
    vol = read_ilastik(p, lazy=True, spacing=1)
    assert isinstance(vol.data, da.Array)
    np.testing.assert_array_equal(vol.data.compute(), np.moveaxis(a, -1, 0))


def test_npy(tmp_path):
    a = np.arange(2 * 3 * 4 * 5, dtype=np.int16).reshape(2, 3, 4, 5)
    p = tmp_path / "a.npy"
    np.save(p, a)
    vol = read_volume(p, spacing=(1, 2, 3))
    np.testing.assert_array_equal(vol.data, a)
    np.testing.assert_array_equal(vol.spacing, [1, 2, 3])


def test_reader_warnings_point_at_the_caller(tmp_path):
    """InputWarnings are attributed to the caller's line whichever reader route warns
    (tif, HDF5 through read_volume or read_ilastik, axis inference)."""
    tifffile.imwrite(tmp_path / "plain.tif", np.zeros((6, 5, 7), np.uint8), photometric="minisblack")
    with h5py.File(tmp_path / "p.h5", "w") as f:
        f.create_dataset("exported_data", data=np.zeros((4, 5, 6, 2), np.float32))
    tifffile.imwrite(tmp_path / "cz.tif", np.zeros((2, 9, 5, 6), np.uint8))  # axes QQYX: inferred
    calls = [
        lambda: read_volume(tmp_path / "plain.tif"),
        lambda: read_volume(tmp_path / "p.h5"),
        lambda: read_ilastik(tmp_path / "p.h5"),
        lambda: read_volume(tmp_path / "cz.tif", spacing=1.0),
    ]
    for call in calls:
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            call()
        assert rec and all(r.filename == __file__ for r in rec), [(r.filename, r.lineno) for r in rec]
