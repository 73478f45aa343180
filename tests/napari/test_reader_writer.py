"""The npe2 reader, writers and the scripted save/open round trip (no display needed for most)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from napari_tissue_cartography import datasets, read_obj, write_obj
from napari_tissue_cartography.viewer import _reader, _writer
from napari_tissue_cartography import viewer as scripting
from napari_tissue_cartography.viewer import _steps
from napari_tissue_cartography.viewer._layers import (
    layers_to_volume,
    mesh_to_surface_tuple,
    projection_to_layer_tuples,
    surface_to_mesh,
)
from napari_tissue_cartography.viewer._worker import drain
from napari_tissue_cartography.types import InputError


@pytest.fixture(scope="module")
def embryo():
    return datasets.synthetic_embryo(), datasets.embryo_mesh()


@pytest.fixture(scope="module")
def projection(embryo):
    vol, mesh = embryo
    tuples = drain(_steps.project_step(vol, mesh, size=64, offsets="-2, 0, 2", texture=False))
    return tuples[0][1]["metadata"]["ntc_projection"]


def test_get_reader_patterns(tmp_path):
    assert _reader.get_reader(str(tmp_path / "a.obj")) is _reader.read_obj_layers
    assert _reader.get_reader(str(tmp_path / "a.OBJ")) is _reader.read_obj_layers
    assert _reader.get_reader(str(tmp_path / "a.h5")) is _reader.read_h5_layers
    assert _reader.get_reader(str(tmp_path / "a.tif")) is _reader.read_tif_layers  # volumes and projections
    assert _reader.get_reader([str(tmp_path / "a.obj"), str(tmp_path / "b.obj")]) is None


def test_obj_reader_keeps_uv_and_adds_texture(tmp_path, embryo, projection):
    _, mesh = embryo
    write_obj(mesh, tmp_path / "embryo.obj")
    (v, f, vals), kw, lt = _reader.read_obj_layers(str(tmp_path / "embryo.obj"))[0]
    assert lt == "surface" and kw["name"] == "embryo"
    m = kw["metadata"]["ntc_mesh"]
    assert m.has_uv and np.array_equal(m.uv_faces, mesh.uv_faces) and np.allclose(m.uv, mesh.uv)
    assert np.allclose(v, mesh.vertices, atol=1e-4) and "texture" not in kw
    # with a projection of this mesh beside it (as the save widget writes it), it is the texture
    drain(_steps.save_step(tmp_path, basename="embryo", projection=projection, overwrite=True))
    (v2, f2, _), kw2, _ = _reader.read_obj_layers(str(tmp_path / "embryo.obj"))[0]
    assert kw2["texture"].shape == (64, 64, 3)
    assert len(kw2["texcoords"]) == len(v2) > len(v)  # split at the seam
    assert np.allclose(v2, mesh.vertices[kw2["metadata"]["ntc_new_to_old"]], atol=1e-4)
    # a projection of another mesh is not taken
    other = datasets.ellipsoid_mesh((50, 90, 50), (30, 70, 30), 16, 32)
    write_obj(other, tmp_path / "other.obj")
    drain(_steps.save_step(tmp_path, basename="other", projection=projection, overwrite=True))
    assert "texture" not in _reader.read_obj_layers(str(tmp_path / "other.obj"))[0][1]


def test_surface_writer_keeps_uv_of_a_textured_layer(tmp_path, embryo):
    _, mesh = embryo
    tex = np.zeros((8, 8, 3), np.float32)
    data, kw, _ = mesh_to_surface_tuple(mesh, "m", texture=tex)
    assert len(data[0]) > mesh.n_vertices  # seams split
    out = _writer.write_surface_obj(str(tmp_path / "m.obj"), data, kw)
    back = read_obj(out[0])
    # the original (unsplit) mesh with its seamed UV map is written, not the split copy
    assert back.n_vertices == mesh.n_vertices
    assert np.array_equal(back.uv_faces, mesh.uv_faces) and np.allclose(back.uv, mesh.uv, atol=1e-6)
    # edited geometry: a plain mesh of the layer's data (with its texcoords as UVs)
    moved = (data[0] + 1.0, data[1], data[2])
    back2 = read_obj(_writer.write_surface_obj(str(tmp_path / "moved.obj"), moved, kw)[0])
    assert back2.n_vertices == len(data[0]) and np.allclose(back2.vertices, data[0] + 1.0, atol=1e-4)
    assert back2.has_uv and np.allclose(back2.uv, kw["texcoords"], atol=1e-6)
    # a layer without metadata: a plain mesh
    back3 = read_obj(_writer.write_surface_obj(str(tmp_path / "plain"), (mesh.vertices, mesh.faces), {})[0])
    assert back3.uv is None and back3.n_faces == mesh.n_faces


def test_projection_writer(tmp_path, projection):
    from napari_tissue_cartography.io.projection import read_projection

    data, kw, _ = projection_to_layer_tuples(projection)[0]
    paths = _writer.write_projection_tif(str(tmp_path / "p.tif"), data, kw)
    assert any(p.endswith("p.tif") for p in paths) and any(p.endswith(".json") for p in paths)
    back = read_projection(tmp_path / "p.tif")
    assert np.array_equal(np.isnan(back.data), np.isnan(projection.data))
    assert np.allclose(np.nan_to_num(back.data), np.nan_to_num(projection.data))
    with pytest.raises(InputError, match="carries no projection"):
        _writer.write_projection_tif(str(tmp_path / "q.tif"), data, {"name": "plain", "metadata": {}})


def test_save_refuses_to_overwrite_and_writes_nothing(tmp_path, embryo, projection):
    _, mesh = embryo
    paths = drain(_steps.save_step(tmp_path, basename="run", mesh=mesh, projection=projection))
    side = json.loads((tmp_path / "run_session.json").read_text())
    assert side["mesh"]["has_uv"] and side["projection"]["shape_CLHW"] == [2, 3, 64, 64]
    assert len(paths) == 6  # obj, 4 projection files, session
    (tmp_path / "run.obj").unlink()
    with pytest.raises(InputError, match="exists"):
        drain(_steps.save_step(tmp_path, basename="run", mesh=mesh, projection=projection))
    assert not (tmp_path / "run.obj").exists()  # nothing written by the refused save


def test_layers_to_volume_and_back(embryo):
    napari = pytest.importorskip("napari")
    vol, mesh = embryo
    img = [napari.layers.Image(d, **{k: v for k, v in kw.items()}) for d, kw, _ in scripting.load_sample(None)]
    back = layers_to_volume(img)
    assert back.shape == vol.shape and np.allclose(back.spacing, vol.spacing)
    assert back.channel_names == ["membrane", "nuclei"]
    data, kw, _ = mesh_to_surface_tuple(mesh, "m")
    surf = napari.layers.Surface(data, **kw)
    assert surface_to_mesh(surf) is mesh
    # a translated layer: world µm, the UV map (layer-independent) is dropped with the match
    surf.translate = (1.0, 0.0, 0.0)
    m2 = surface_to_mesh(surf)
    assert np.allclose(m2.vertices, mesh.vertices + [1, 0, 0], atol=1e-4)
    with pytest.raises(InputError, match="no UV map"):
        surface_to_mesh(surf, require_uv=True)


def test_texture_is_padded_beyond_the_layout(projection):
    """Pixels outside the UV layout copy their nearest pixel inside it: the GPU filters the
    texture, and black there drew every UV seam as a black zigzag on the 3D surface."""
    from napari_tissue_cartography.viewer._layers import projection_texture

    tex = projection_texture(projection, channels=[0], layer=1)
    inside = np.isfinite(projection.data[0, 1])
    assert 0.5 < inside.mean() < 1.0  # the lat-long map leaves the first and last rows empty
    assert np.isfinite(tex).all()
    # each pixel next to the layout (outside it) has the value of a neighbour inside it
    from scipy import ndimage

    ring = ndimage.binary_dilation(inside) & ~inside
    g = tex[..., 0]
    best = np.full(g.shape, np.inf)
    for dy, dx in [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)]:
        nb_in = np.roll(inside, (dy, dx), axis=(0, 1))
        diff = np.abs(g - np.roll(g, (dy, dx), axis=(0, 1)))
        best = np.where(nb_in, np.minimum(best, diff), best)
    assert np.all(best[ring] < 1e-6)
    assert g[ring].mean() > 0.1  # not black


def test_parse_offsets():
    assert _steps.parse_offsets("-2:2:1").tolist() == [-2, -1, 0, 1, 2]
    assert _steps.parse_offsets("-2, 0 2").tolist() == [-2, 0, 2]
    assert _steps.parse_offsets(1.5).tolist() == [1.5]
    for bad in ("", "a, b", "2:-2:1", "0:1:0"):
        with pytest.raises(InputError, match="offsets"):
            _steps.parse_offsets(bad)


def _write_ilastik(path, probs_zyxc, res=(2.0, 0.5, 0.25)):
    import h5py

    tags = json.dumps({"axes": [{"key": k, "typeFlags": 2, "resolution": r, "description": ""}
                                for k, r in zip("zyxc", (*res, 0))]})
    with h5py.File(path, "w") as f:
        f.create_dataset("exported_data", data=probs_zyxc).attrs["axistags"] = tags


def test_h5_reader_one_layer_per_class(tmp_path):
    rng = np.random.default_rng(0)
    probs = rng.random((6, 7, 8, 3)).astype(np.float32)  # (Z, Y, X, class)
    _write_ilastik(tmp_path / "probs.h5", probs)
    reader = _reader.get_reader(str(tmp_path / "probs.h5"))
    tuples = reader(str(tmp_path / "probs.h5"))
    assert len(tuples) == 3
    for c, (data, kw, lt) in enumerate(tuples):
        assert lt == "image" and kw["scale"] == (2.0, 0.5, 0.25)
        np.testing.assert_array_equal(np.asarray(data), probs[..., c])


def test_ilastik_time_lapse_opens_with_a_time_axis(make_napari_viewer, tmp_path, monkeypatch):
    """A (T, Z, Y, X, class) ilastik export: one (T, Z, Y, X) layer per class, time as a slider;
    the single-volume widgets then use the frame the slider shows."""
    import h5py

    rng = np.random.default_rng(2)
    probs = rng.random((3, 4, 5, 6, 2)).astype(np.float32)  # (T, Z, Y, X, class)
    tags = json.dumps({"axes": [{"key": k, "typeFlags": 2, "resolution": r, "description": ""}
                                for k, r in zip("tzyxc", (0, 2.0, 0.5, 0.25, 0))]})
    with h5py.File(tmp_path / "movie.h5", "w") as f:
        f.create_dataset("exported_data", data=probs).attrs["axistags"] = tags
    with h5py.File(tmp_path / "movie_noaxistags.h5", "w") as f:
        f.create_dataset("exported_data", data=probs)  # 5D, small last axis: TZYXC
    viewer = make_napari_viewer()
    layers = viewer.open(str(tmp_path / "movie.h5"), plugin="napari-tissue-cartography")
    assert [lay.name for lay in layers] == ["class 0", "class 1"]
    for c, lay in enumerate(layers):
        assert lay.data.shape == (3, 4, 5, 6) and tuple(lay.scale) == (1.0, 2.0, 0.5, 0.25)
        np.testing.assert_array_equal(np.asarray(lay.data), probs[..., c])
        assert lay.metadata["ntc_axes"] == "T, Z, Y, X"
    viewer.dims.set_point(0, 2)  # the time slider at frame 2
    vol = layers_to_volume(list(layers))
    assert vol.shape == (2, 4, 5, 6) and np.allclose(vol.spacing, (2.0, 0.5, 0.25))
    np.testing.assert_array_equal(vol.data[1], probs[2, ..., 1])
    # the load widget's step reads it the same way; without axistags the layout is inferred
    with pytest.warns(UserWarning, match="no voxel size") as rec:
        scripting.load_volume(None, tmp_path / "movie_noaxistags.h5")
    assert len([r for r in rec if "no voxel size" in str(r.message)]) == 1  # once, not per frame
    tuples = scripting.load_volume(None, tmp_path / "movie_noaxistags.h5", spacing=(1.0, 1.0, 1.0))
    assert [t[0].shape for t in tuples] == [(3, 4, 5, 6)] * 2 and tuples[0][1]["scale"] == (1.0, 1.0, 1.0, 1.0)
    np.testing.assert_array_equal(np.asarray(tuples[1][0]), probs[..., 1])
    # a big movie stays lazy (dask): napari reads only the frames it shows
    from napari_tissue_cartography.io import volume as vio

    monkeypatch.setattr(vio, "MEMMAP_BYTES", 100)
    tuples = scripting.load_volume(None, tmp_path / "movie.h5")
    assert [hasattr(t[0], "dask") for t in tuples] == [True, True]
    np.testing.assert_array_equal(np.asarray(tuples[1][0][2]), probs[2, ..., 1])
    monkeypatch.undo()
    # a single-volume export opens as before: 3D layers named by class
    _write_ilastik(tmp_path / "one.h5", probs[0])
    assert [lay.data.shape for lay in viewer.open(str(tmp_path / "one.h5"), plugin="napari-tissue-cartography")] \
        == [(4, 5, 6)] * 2


def test_load_volume_tif_spacing_and_channel_axis(tmp_path):
    import tifffile

    rng = np.random.default_rng(1)
    zcyx = rng.integers(0, 1000, (5, 2, 6, 7)).astype(np.uint16)
    # an ImageJ hyperstack: channels and µm calibration from the file
    tifffile.imwrite(tmp_path / "hyper.tif", zcyx, imagej=True, resolution=(1 / 0.5, 1 / 0.5),
                     metadata={"axes": "ZCYX", "spacing": 2.0, "unit": "um"})
    tuples = scripting.load_volume(None, tmp_path / "hyper.tif")
    assert len(tuples) == 2
    for c, (data, kw, _) in enumerate(tuples):
        assert np.allclose(kw["scale"], (2.0, 0.5, 0.5))
        np.testing.assert_array_equal(np.asarray(data), zcyx[:, c])
    # a plain tif: the channel axis and spacing given by the user
    tifffile.imwrite(tmp_path / "plain.tif", zcyx)
    tuples = scripting.load_volume(None, tmp_path / "plain.tif", spacing=(3.0, 1.0, 1.0), channel_axis=1)
    assert len(tuples) == 2 and tuples[0][1]["scale"] == (3.0, 1.0, 1.0)
    np.testing.assert_array_equal(np.asarray(tuples[1][0]), zcyx[:, 1])
    with pytest.raises(InputError, match="does not exist"):
        scripting.load_volume(None, tmp_path / "missing.tif")
    with pytest.raises(InputError, match="channel_axis"):
        scripting.load_volume(None, tmp_path / "plain.tif", channel_axis=5)


def test_time_lapse_tif_and_h5_open_with_a_time_axis(make_napari_viewer, tmp_path, monkeypatch):
    """A (T, Z, C, Y, X) ImageJ hyperstack, a (T, Z, Y, X) one and an h5 volume with a time axis:
    one (T, Z, Y, X) layer per channel, scale (1, *spacing), no "pass t=" error."""
    import h5py
    import tifffile

    from napari_tissue_cartography.io import volume as vio

    rng = np.random.default_rng(4)
    tzcyx = rng.integers(0, 1000, (3, 4, 2, 5, 6)).astype(np.uint16)
    tifffile.imwrite(tmp_path / "movie.tif", tzcyx, imagej=True, resolution=(1 / 0.5, 1 / 0.5),
                     metadata={"axes": "TZCYX", "spacing": 2.0, "unit": "um"})
    tuples = scripting.load_volume(None, tmp_path / "movie.tif")
    assert len(tuples) == 2
    for c, (data, kw, _) in enumerate(tuples):
        assert data.shape == (3, 4, 5, 6) and np.allclose(kw["scale"], (1.0, 2.0, 0.5, 0.5))
        assert kw["metadata"]["ntc_axes"] == "T, Z, Y, X"
        np.testing.assert_array_equal(np.asarray(data), tzcyx[:, :, c])
    tifffile.imwrite(tmp_path / "movie1.tif", tzcyx[:, :, 1], imagej=True, metadata={"axes": "TZYX"})
    with pytest.warns(UserWarning, match="no voxel size"):  # once, not once per frame
        (one,) = scripting.load_volume(None, tmp_path / "movie1.tif")
    assert one[1]["name"] == "movie1" and one[0].shape == (3, 4, 5, 6)
    np.testing.assert_array_equal(np.asarray(one[0]), tzcyx[:, :, 1])
    # an h5 volume (not an ilastik export) with tzyx axistags, through napari's reader
    tags = json.dumps({"axes": [{"key": k, "resolution": r} for k, r in zip("tzyx", (0, 2.0, 0.5, 0.25))]})
    with h5py.File(tmp_path / "movie.h5", "w") as f:
        f.create_dataset("raw", data=tzcyx[:, :, 0]).attrs["axistags"] = tags
    viewer = make_napari_viewer()
    (lay,) = viewer.open(str(tmp_path / "movie.h5"), plugin="napari-tissue-cartography")
    assert lay.data.shape == (3, 4, 5, 6) and tuple(lay.scale) == (1.0, 2.0, 0.5, 0.25)
    viewer.dims.set_point(0, 1)  # the single-volume widgets use the frame shown
    np.testing.assert_array_equal(np.asarray(layers_to_volume(lay).data[0]), tzcyx[1, :, 0])
    # a big movie stays lazy (dask over the memory map): napari reads the frames it shows
    monkeypatch.setattr(vio, "MEMMAP_BYTES", 100)
    tuples = scripting.load_volume(None, tmp_path / "movie.tif")
    assert all(not isinstance(t[0], np.ndarray) and hasattr(t[0], "dask") for t in tuples)
    np.testing.assert_array_equal(np.asarray(tuples[1][0][2]), tzcyx[2, :, 1])


def test_open_and_save_through_napari(make_napari_viewer, tmp_path, embryo, projection):
    """The documented calls: viewer.open(..., plugin=...), layers.save / napari.save_layers."""
    import napari

    _, mesh = embryo
    viewer = make_napari_viewer()
    write_obj(mesh, tmp_path / "embryo.obj")
    drain(_steps.save_step(tmp_path, basename="embryo", projection=projection))
    layers = viewer.open(str(tmp_path / "embryo.obj"), plugin="napari-tissue-cartography")
    surf = layers[0]
    assert type(surf).__name__ == "Surface" and surf.texture is not None
    assert surf.metadata["ntc_mesh"].has_uv
    viewer.layers.selection = {surf}
    viewer.layers.save(str(tmp_path / "again.obj"), selected=True, plugin="napari-tissue-cartography")
    back = read_obj(tmp_path / "again.obj")
    assert back.n_vertices == mesh.n_vertices and np.array_equal(back.uv_faces, mesh.uv_faces)
    data, kw, _ = projection_to_layer_tuples(projection)[0]
    lay = viewer.add_image(data, **kw)
    napari.save_layers(str(tmp_path / "proj.tif"), [lay], plugin="napari-tissue-cartography")
    assert (tmp_path / "proj.json").exists() and (tmp_path / "proj_positions.tif").exists()


def test_show_pipeline(make_napari_viewer, embryo, projection):
    _, mesh = embryo
    vol = datasets.synthetic_embryo()
    viewer = make_napari_viewer()
    scripting.show_pipeline(viewer, vol, mesh, projection)
    names = [lay.name for lay in viewer.layers]
    assert names == ["membrane", "nuclei", "synthetic embryo", "map membrane", "map nuclei"]
    surf = viewer.layers["synthetic embryo"]
    assert surf.texture.shape == (64, 64, 3) and len(surf.texcoords) == len(surf.data[0])
    m = viewer.layers["map membrane"]
    assert m.data.shape == (3, 1, 64, 64) and m.translate[3] > mesh.vertices[:, 2].max()
    assert viewer.dims.ndisplay == 3
    with pytest.raises(InputError, match="show_pipeline"):
        scripting.show_pipeline(viewer, vol, projection, mesh)
