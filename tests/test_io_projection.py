"""Tests of the projection writers (ImageJ hyperstack + sidecar, btc layout) and the reader."""

from __future__ import annotations

import importlib
import json

import numpy as np
import pytest
import tifffile

import napari_tissue_cartography as ntc
from napari_tissue_cartography.datasets import ellipsoid_mesh
from napari_tissue_cartography.types import InputError

IOP = importlib.import_module("napari_tissue_cartography.io.projection")


@pytest.fixture(scope="module")
def proj():
    mesh = ellipsoid_mesh(center=(20.0, 21.0, 22.0), semi_axes=(12.0, 12.0, 12.0), n_lat=24, n_lon=48)
    zz, yy, xx = np.meshgrid(np.arange(40.0), np.arange(42.0), np.arange(44.0), indexing="ij")
    vol = ntc.Volume(np.stack([zz + yy, xx]), spacing=(1.0, 1.0, 1.0), channel_names=["membrane", "nuclei"])
    return ntc.project(vol, mesh, (40, 64), offsets=(-1.0, 0.0, 1.0))


def test_write_read_round_trip(proj, tmp_path):
    paths = ntc.write_projection(proj, tmp_path / "embryo.tif")
    assert {p.name for p in paths.values()} == {
        "embryo.tif", "embryo_positions.tif", "embryo_normals.tif", "embryo.json"}
    assert sorted(f.name for f in tmp_path.iterdir()) == sorted(p.name for p in paths.values())  # no temp left
    back = IOP.read_projection(tmp_path / "embryo.tif")
    np.testing.assert_array_equal(back.data, proj.data)
    np.testing.assert_array_equal(back.positions, proj.positions)
    np.testing.assert_array_equal(back.normals, proj.normals)
    np.testing.assert_array_equal(back.offsets, proj.offsets)
    assert back.grid == proj.grid and back.channel_names == ["membrane", "nuclei"]
    np.testing.assert_array_equal(back.spacing, proj.spacing)
    assert back.metadata["mesh_hash"] == proj.metadata["mesh_hash"]


def test_imagej_hyperstack_and_calibration(proj, tmp_path):
    paths = ntc.write_projection(proj, tmp_path / "p")  # suffix optional
    with tifffile.TiffFile(paths["data"]) as tf:
        assert tf.is_imagej
        s = tf.series[0]
        assert s.axes == "ZCYX" and s.shape == (3, 2, 40, 64) and s.dtype == np.float32
        ij = tf.imagej_metadata
        assert ij["slices"] == 3 and ij["channels"] == 2 and ij["hyperstack"]
        assert ij["unit"] == "micron" and ij["spacing"] == pytest.approx(1.0)
        xres = tf.pages[0].tags["XResolution"].value
        px = xres[1] / xres[0]
        np.testing.assert_array_equal(s.asarray()[2, 1], proj.data[1, 2])  # layer 2 of channel 1
    side = json.loads(paths["sidecar"].read_text())
    assert side["software_version"] == ntc.__version__
    assert side["size"] == [40, 64] and side["grid"] == "center"
    assert side["offsets_um"] == [-1.0, 0.0, 1.0] and side["spacing_um_zyx"] == [1.0, 1.0, 1.0]
    assert side["mesh_hash"] == proj.metadata["mesh_hash"]
    # nominal pixel: sqrt(sphere area / layout pixels), the lat-long map covers ~the whole square
    nominal = side["calibration"]["nominal_pixel_size_um"]
    assert px == pytest.approx(nominal, rel=1e-5)
    expected = np.sqrt(4 * np.pi * 12.0**2 / proj.mask.sum())
    assert nominal == pytest.approx(expected, rel=0.1)
    with tifffile.TiffFile(paths["positions"]) as tf:
        assert tf.series[0].axes == "CYX" and tf.series[0].shape == (3, 40, 64)


def test_refuses_overwrite(proj, tmp_path):
    ntc.write_projection(proj, tmp_path / "a.tif")
    before = (tmp_path / "a.tif").stat().st_mtime_ns
    with pytest.raises(FileExistsError, match="overwrite=True"):
        ntc.write_projection(proj, tmp_path / "a.tif")
    (tmp_path / "b.json").write_text("{}")  # one existing file of the set is enough to refuse
    with pytest.raises(FileExistsError, match="b.json"):
        ntc.write_projection(proj, tmp_path / "b.tif")
    assert not (tmp_path / "b.tif").exists()
    assert (tmp_path / "a.tif").stat().st_mtime_ns == before
    ntc.write_projection(proj, tmp_path / "a.tif", overwrite=True)


def test_file_appearing_after_the_check_is_not_replaced(proj, tmp_path, monkeypatch):
    """A target created by someone else between the existence check and the move (simulated:
    the check does not see it) must not be overwritten without overwrite=True."""
    from pathlib import Path

    target = tmp_path / "r.json"
    target.write_text("someone else's file")
    real_exists = Path.exists
    monkeypatch.setattr(Path, "exists", lambda self: False if self == target else real_exists(self))
    with pytest.raises(FileExistsError, match="r.json"):
        ntc.write_projection(proj, tmp_path / "r.tif")
    monkeypatch.undo()
    assert target.read_text() == "someone else's file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]  # no half-written set


def test_bad_arguments(proj, tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        ntc.write_projection(proj, tmp_path / "nope" / "a.tif")
    with pytest.raises(InputError, match="Projection"):
        ntc.write_projection(proj.data, tmp_path / "a.tif")
    with pytest.raises(InputError, match="missing"):
        IOP.read_projection(tmp_path / "absent.tif")


def test_btc_layout(proj, tmp_path):
    paths = ntc.write_projection_btc(proj, tmp_path / "Drosophila")
    assert {k: p.name for k, p in paths.items()} == {
        "data": "Drosophila_projected.tif",
        "positions": "Drosophila_3d_coordinates.tif",
        "normals": "Drosophila_normals.tif",
    }
    d = tifffile.imread(paths["data"])
    assert d.shape == (3, 2, 40, 64) and d.dtype == np.float32  # (layers, channels, N, N)
    np.testing.assert_array_equal(d, np.moveaxis(proj.data, 1, 0))
    np.testing.assert_array_equal(tifffile.imread(paths["positions"]), proj.positions)
    np.testing.assert_array_equal(tifffile.imread(paths["normals"]), proj.normals)
    with pytest.raises(FileExistsError):
        ntc.write_projection_btc(proj, tmp_path / "Drosophila_projected.tif")


def test_btc_layout_matches_btc_files(shared_data, tmp_path):
    """Our btc-layout files have the axes, shape and dtype of btc's own (basics example)."""
    mesh = ntc.read_obj(shared_data / "basics" / "basics_example_mesh_uv.obj")
    vol = np.ones((2, 30, 30, 30), np.float32)
    proj = ntc.project(vol, mesh, 256, offsets=np.linspace(-2, 2, 5), grid="btc")
    paths = ntc.write_projection_btc(proj, tmp_path / "basics_example")
    for key, ref in (("data", "_projected.tif"), ("positions", "_3d_coordinates.tif"), ("normals", "_normals.tif")):
        theirs = shared_data / "basics" / f"basics_example{ref}"
        with tifffile.TiffFile(paths[key]) as ours, tifffile.TiffFile(theirs) as b:
            assert ours.series[0].axes == b.series[0].axes
            assert ours.series[0].shape == b.series[0].shape
            assert ours.series[0].dtype == b.series[0].dtype
    ref_pos = tifffile.imread(shared_data / "basics" / "basics_example_3d_coordinates.tif")
    np.testing.assert_allclose(tifffile.imread(paths["positions"]), ref_pos, atol=1e-3, equal_nan=True)


def test_single_layer_and_empty_layout(tmp_path):
    """One layer (no slice spacing) and an all-NaN projection (no nominal pixel size) still write."""
    nan = np.full((3, 4, 5), np.nan, np.float32)
    p = ntc.Projection(np.full((1, 1, 4, 5), np.nan, np.float32), nan, nan, [0.0], grid="btc")
    paths = ntc.write_projection(p, tmp_path / "empty.tif")
    side = json.loads(paths["sidecar"].read_text())
    assert side["calibration"]["nominal_pixel_size_um"] is None
    assert side["calibration"]["slice_spacing_um"] is None and side["spacing_um_zyx"] is None
    back = IOP.read_projection(paths["sidecar"])
    assert back.data.shape == (1, 1, 4, 5) and np.isnan(back.data).all() and back.grid == "btc"


def test_uneven_offsets_keep_true_offsets(proj, tmp_path):
    p = ntc.Projection(proj.data, proj.positions, proj.normals, [-2.0, 0.0, 3.0], spacing=proj.spacing)
    paths = ntc.write_projection(p, tmp_path / "uneven.tif")
    with tifffile.TiffFile(paths["data"]) as tf:
        assert "spacing" not in tf.imagej_metadata or tf.imagej_metadata["spacing"] == 1.0
    assert IOP.read_projection(paths["data"]).offsets.tolist() == [-2.0, 0.0, 3.0]


# -- found in review (wip-rev-api) -------------------------------------------------------------

def _plane_projection(size):
    g = np.linspace(0.0, 9.0, 4)
    yy, xx = np.meshgrid(g, g, indexing="ij")
    verts = np.c_[np.full(yy.size, 2.0), yy.ravel(), xx.ravel()]
    faces = [[a, a + 1, a + 4] for a in (0, 1, 2, 4, 5, 6, 8, 9, 10)]
    faces += [[a + 1, a + 5, a + 4] for a in (0, 1, 2, 4, 5, 6, 8, 9, 10)]
    mesh = ntc.Mesh(verts, np.array(faces), uv=verts[:, [2, 1]] / 9.0)
    vol = np.arange(5 * 10 * 10, dtype=np.float32).reshape(5, 10, 10)
    return ntc.project(vol, mesh, size, (-1.0, 0.0, 1.0), spacing=(1, 1, 1), reduce="best_focus")


@pytest.mark.parametrize("size", [(16, 1), (1, 1), (1, 16)])
def test_round_trip_of_a_one_pixel_wide_grid(size, tmp_path):
    # tifffile drops a length-1 X axis: the reader refused its own (3, H, 1) positions
    proj = _plane_projection(size)
    proj.metadata["maps"] = {"m": np.arange(size[0] * size[1], dtype=np.float32).reshape(1, *size)}
    ntc.write_projection(proj, tmp_path / "p")
    back = ntc.read_projection(tmp_path / "p")
    assert back.positions.shape == (3, *size)
    np.testing.assert_array_equal(back.positions, proj.positions)
    np.testing.assert_array_equal(back.metadata["best_focus_layer"], proj.metadata["best_focus_layer"])
    np.testing.assert_array_equal(back.metadata["maps"]["m"], proj.metadata["maps"]["m"])


def test_integer_maps_keep_their_values(tmp_path):
    # an int64 / uint16 label map was cast to int16 (wrapped: 40000 -> -25536)
    proj = _plane_projection((8, 8))
    labels = np.arange(64, dtype=np.int64).reshape(8, 8) * 10**9
    u16 = np.full((8, 8), 40000, np.uint16)
    proj.metadata["maps"] = {"labels": labels, "u16": u16}
    ntc.write_projection(proj, tmp_path / "p")
    back = ntc.read_projection(tmp_path / "p").metadata["maps"]
    np.testing.assert_array_equal(back["labels"], labels)
    np.testing.assert_array_equal(back["u16"], u16)


@pytest.mark.parametrize("value, match", [
    (np.ones((8, 8)) + 1j, r"metadata\['maps'\]\['m'\] has dtype complex128; expected real numbers"),
    (np.empty((8, 8), object), r"metadata\['maps'\]\['m'\] has dtype object; expected real numbers"),
])
def test_non_real_maps_are_refused(value, match, tmp_path):
    proj = _plane_projection((8, 8))
    proj.metadata["maps"] = {"m": value}
    with pytest.raises(InputError, match=match):
        ntc.write_projection(proj, tmp_path / "p")
    assert list(tmp_path.iterdir()) == []
