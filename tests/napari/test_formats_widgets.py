"""The load widget's "Export for ilastik" section: writes the h5 in a worker, refuses to overwrite."""

from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np

from napari_tissue_cartography.viewer._load_widget import LoadWidget

DOCS_IMAGES = Path(__file__).resolve().parents[2] / "docs" / "images"


def _pictures(tmp_path):
    """docs/images only on request (NTC_DOCS_SCREENSHOTS=1): a test run leaves the tree clean."""
    return DOCS_IMAGES if os.environ.get("NTC_DOCS_SCREENSHOTS") == "1" else tmp_path


def test_export_for_ilastik_section(make_napari_viewer, wait_widget, errors, tmp_path):
    viewer = make_napari_viewer(show=True)
    rng = np.random.default_rng(1)
    vol = rng.gamma(2.0, 50.0, size=(20, 40, 60)).astype(np.float32)
    viewer.add_image(vol, name="membrane", scale=(2.0, 0.5, 0.5))
    load = LoadWidget(viewer)
    viewer.window.add_dock_widget(load, name="1 Load volume", area="right")
    assert [c for c in load.ilastik_layer.choices if c is not None] == [viewer.layers["membrane"]]
    load.ilastik_layer.value = viewer.layers["membrane"]
    load.ilastik_path.value = tmp_path / "membrane.h5"
    load.ilastik_downsample.value = "isotropic"
    load.ilastik_normalize.value = True
    load.ilastik_dtype.value = "uint8"
    load.export_ilastik()
    wait_widget(load)
    assert errors() == [] and load._status.value == "Export for ilastik: done"
    assert load.exported == [str(tmp_path / "membrane.h5")]
    with h5py.File(tmp_path / "membrane.h5", "r") as f:
        d = f["data"]
        tags = json.loads(d.attrs["axistags"])
        # isotropic at the coarsest spacing, 2 µm: 20 x (39 // 4 + 1) x (59 // 4 + 1) voxels
        assert d.shape == (20, 10, 15) and d.dtype == np.uint8
        assert [(a["key"], a["resolution"]) for a in tags["axes"]] == [("z", 2.0), ("y", 2.0), ("x", 2.0)]
        assert d[()].max() == 255 and d[()].min() == 0
    load.native.resize(420, load.native.sizeHint().height())
    load.native.grab().save(str(_pictures(tmp_path) / "load_widget_ilastik.png"))
    # the file exists: an error notification, the file untouched, the viewer alive
    before = (tmp_path / "membrane.h5").read_bytes()
    load.ilastik_downsample.value = "2"
    load.export_ilastik()
    wait_widget(load)
    assert any("exists" in e for e in errors())
    assert (tmp_path / "membrane.h5").read_bytes() == before and load.ilastik_button.enabled
    load.ilastik_overwrite.value = True
    load.export_ilastik()
    wait_widget(load)
    with h5py.File(tmp_path / "membrane.h5", "r") as f:
        assert f["data"].shape == (10, 20, 30)


def test_export_for_ilastik_needs_a_file_and_a_layer(make_napari_viewer, errors):
    viewer = make_napari_viewer()
    load = LoadWidget(viewer)
    load.export_ilastik()
    assert any("choose a volume layer" in e for e in errors())
    viewer.add_image(np.zeros((4, 5, 6), np.float32), name="v")
    load.ilastik_layer.value = viewer.layers["v"]
    load.export_ilastik()
    assert any("h5 file: choose a file name" in e for e in errors())


def test_export_time_lapse_layer_writes_every_frame(make_napari_viewer, wait_widget, errors, tmp_path):
    from napari_tissue_cartography.viewer._layers import AXES_KEY, TIME_AXES

    viewer = make_napari_viewer()
    movie = np.arange(3 * 4 * 5 * 6, dtype=np.uint16).reshape(3, 4, 5, 6)
    viewer.add_image(movie, name="movie", scale=(1.0, 2.0, 1.0, 1.0), metadata={AXES_KEY: TIME_AXES})
    load = LoadWidget(viewer)
    load.ilastik_layer.value = viewer.layers["movie"]
    load.ilastik_path.value = tmp_path / "movie.h5"
    load.export_ilastik()
    wait_widget(load)
    assert errors() == []
    with h5py.File(tmp_path / "movie.h5", "r") as f:
        d = f["data"]
        assert "".join(a["key"] for a in json.loads(d.attrs["axistags"])["axes"]) == "tzyx"
        assert np.array_equal(d[()], movie) and d.attrs["element_size_um"].tolist() == [2.0, 1.0, 1.0]


def test_save_widget_writes_png_textures(make_napari_viewer, wait_widget, errors, tmp_path):
    from PIL import Image

    from napari_tissue_cartography import Projection
    from napari_tissue_cartography.viewer._layers import projection_to_layer_tuples, add_layer_tuples
    from napari_tissue_cartography.viewer._save_widget import SaveWidget

    viewer = make_napari_viewer(show=True)
    i = np.arange(16)[:, None] * np.ones(24)
    data = (1 - i / 15).astype(np.float32)[None, None]  # v: 1 on the top row, 0 on the bottom one
    pos = np.stack([np.zeros((16, 24)), *np.mgrid[0:16, 0:24]]).astype(np.float32)  # a flat sheet, 1 µm pixels
    nrm = np.stack([np.ones((16, 24)), np.zeros((16, 24)), np.zeros((16, 24))]).astype(np.float32)
    proj = Projection(data=data, positions=pos, normals=nrm, offsets=[0.0], grid="btc", channel_names=["m"])
    add_layer_tuples(viewer, projection_to_layer_tuples(proj, name="proj"))
    save = SaveWidget(viewer)
    viewer.window.add_dock_widget(save, name="7 Save", area="right")
    save.projection.value = [lay for lay in save.projection.choices if lay is not None][0]
    save.folder.value = tmp_path
    save.basename.value = "tex"
    save.png.value = True
    save.save()
    wait_widget(save)
    assert errors() == []
    png = tmp_path / "tex_projection_m.png"
    assert str(png) in save.written
    a = np.asarray(Image.open(png))
    assert a.dtype == np.uint8 and a[0].min() == 255 and a[-1].max() == 0  # v = 1 on top, as Blender reads it
    save.native.resize(420, save.native.sizeHint().height())
    save.native.grab().save(str(_pictures(tmp_path) / "save_widget_png.png"))
