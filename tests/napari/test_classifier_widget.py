"""The Segment (pixel classifier) widget: scribbles → Train → live preview → Predict → mesh."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from napari_tissue_cartography.viewer._classifier_widget import ClassifierWidget

DOCS_IMAGES = Path(__file__).resolve().parents[2] / "docs" / "images"
SHAPE = (36, 60, 60)
SPACING = (1.5, 1.0, 1.0)  # anisotropic
CENTER = np.array([26.0, 30.0, 30.0])  # µm
R_OUT, R_IN = 20.0, 15.0


def _shell_volume(seed=0):
    """A bright spherical shell (µm radii 15 to 20) in noise: 1.0 on the shell, 0.2 elsewhere,
    noise σ 0.15."""
    rng = np.random.default_rng(seed)
    z, y, x = np.meshgrid(*(np.arange(n) * s for n, s in zip(SHAPE, SPACING)), indexing="ij")
    r = np.sqrt((z - CENTER[0]) ** 2 + (y - CENTER[1]) ** 2 + (x - CENTER[2]) ** 2)
    shell = (r >= R_IN) & (r <= R_OUT)
    vol = np.where(shell, 1.0, 0.2) + 0.15 * rng.standard_normal(SHAPE)
    return vol.astype(np.float32), shell, r


def _paint(lab_data, shell, r):
    """Strokes along x on one row of three slices: label 1 on the shell (≥ 1 µm inside it),
    label 2 off it (≥ 2 µm away): well under 1 % of the voxels."""
    rows = np.zeros(SHAPE, bool)
    for z in (10, 17, 24):
        rows[z, 30, :] = True
        rows[z, 20, :] = True
    lab_data[rows & (r >= R_IN + 1) & (r <= R_OUT - 1)] = 1
    lab_data[rows & ((r < R_IN - 2) | (r > R_OUT + 2))] = 2
    return lab_data


@pytest.fixture
def shell_viewer(make_napari_viewer):
    vol, shell, r = _shell_volume()
    viewer = make_napari_viewer(show=True)
    img = viewer.add_image(vol, name="vol", scale=SPACING)
    w = ClassifierWidget(viewer)
    viewer.window.add_dock_widget(w, name="Segment (pixel classifier)")
    w.layer.value = img
    return viewer, w, vol, shell, r


def _auc(p, truth):
    from sklearn.metrics import roc_auc_score

    return roc_auc_score(truth.ravel(), p.ravel())


def test_scribble_train_preview_predict_save_load(shell_viewer, wait_widget, errors, tmp_path, qtbot):
    viewer, w, vol, shell, r = shell_viewer
    lab = w.add_scribbles()
    assert lab.name == "vol scribbles" and lab.data.shape == SHAPE and lab.mode == "paint"
    np.testing.assert_allclose(lab.scale, SPACING)
    _paint(lab.data, shell, r)
    lab.refresh()
    assert 0 < np.mean(lab.data > 0) < 0.01
    w.train()
    wait_widget(w, 120_000)
    assert errors() == []
    clf = w.classifier
    assert clf is not None and clf.n_classes == 2
    assert w.features is not None and w.features.shape == SHAPE
    # quality in words: counts per label and the out-of-bag accuracy (a separable shell: > 95 %)
    assert "label 1:" in w.quality.value and "label 2:" in w.quality.value
    assert clf.info["oob_accuracy"] > 0.95 and "out-of-bag accuracy" in w.quality.value

    # live preview of the shown slice (the forest on the cached features)
    viewer.dims.ndisplay = 2
    z = 13
    viewer.dims.set_point(0, z * SPACING[0])
    qtbot.waitUntil(lambda: w.preview_layer is not None and w.preview_layer.data[z].any(), timeout=10_000)
    prev = w.preview_layer.data[z]
    assert _auc(prev, shell[z]) > 0.99
    assert not w.preview_layer.data[z + 5].any()  # only the shown slice is predicted

    # predict the volume: a probability layer that separates the shell from the rest
    w.predict()
    wait_widget(w, 120_000)
    assert errors() == []
    prob = viewer.layers["vol probability"]
    p = prob.data
    assert p.shape == SHAPE and p.dtype == np.float32 and prob.visible
    np.testing.assert_allclose(prob.scale, SPACING)
    np.testing.assert_array_equal(prev, p[z])  # the preview is the prediction on its slice
    assert _auc(p, shell) > 0.99
    core = (r >= R_IN + 1) & (r <= R_OUT - 1)
    far = (r < R_IN - 2) | (r > R_OUT + 2)
    assert p[core].mean() > 0.9 and p[far].mean() < 0.1, (p[core].mean(), p[far].mean())

    # save / load round trip: the same predictions
    w.path.value = tmp_path / "shell.npz"
    assert w.save() == tmp_path / "shell.npz"
    w.save()  # exists, overwrite not ticked: an error notification, nothing replaced
    assert any("exists" in e for e in errors())
    w.load()
    assert w.classifier is not clf
    w.predict()
    wait_widget(w, 120_000)
    np.testing.assert_array_equal(viewer.layers["vol probability 2"].data, p)

    # the mesh widget meshes the probability at 0.5: the largest piece is the shell's outer wall
    from napari_tissue_cartography.viewer._mesh_widget import MeshWidget

    m = MeshWidget(viewer)
    m.layer.value = prob
    m.otsu.value = False
    m.threshold.value = 0.5
    m.sigma.value = 1.0
    m.make_mesh()
    wait_widget(m, 120_000)
    surf = viewer.layers["vol probability surface"]
    verts = np.asarray(surf.data[0])
    rad = np.linalg.norm(verts - CENTER, axis=1)
    assert abs(np.median(rad) - R_OUT) < 1.0 and rad.min() > R_OUT - 2.5 and rad.max() < R_OUT + 2.5
    assert "closed, genus 0" in m.quality.value and "1 component(s)" in m.quality.value


def test_retrain_is_cheap_and_cancel_adds_nothing(shell_viewer, wait_widget, errors, qtbot):
    viewer, w, vol, shell, r = shell_viewer
    lab = w.add_scribbles()
    _paint(lab.data, shell, r)
    w.train()
    wait_widget(w, 120_000)
    feats = w.features
    # more strokes: retraining reuses the features (the same object)
    lab.data[5, 30, :][(r[5, 30, :] > R_OUT + 2)] = 2
    w.train()
    wait_widget(w, 120_000)
    assert w.features is feats and w.classifier.info["n_scribbled"]["2"] > 0
    # painting with the brush (live preview on): retrained by itself, on the same features
    before = w.classifier
    n2 = w.classifier.info["n_scribbled"]["2"]
    lab.brush_size = 3
    lab.paint((30, 5, 5), 2)  # a corner far from the shell (data coordinates)
    qtbot.waitUntil(lambda: w.classifier is not before and w.worker is None, timeout=120_000)
    assert w.features is feats and w.classifier.info["n_scribbled"]["2"] > n2
    # cancel a prediction that must compute the features: nothing is added
    n_layers = len(viewer.layers)
    w.features, w._features_key = None, None
    w.predict()
    w.cancel()
    wait_widget(w, 120_000)
    assert len(viewer.layers) == n_layers and "vol probability" not in viewer.layers
    assert "cancel" in w._status.value
    assert errors() == []


def test_bad_input_is_a_notification(shell_viewer, wait_widget, errors):
    viewer, w, vol, shell, r = shell_viewer
    w.predict()  # no classifier yet
    assert any("Train (or Load a classifier) first" in e for e in errors())
    w.train()  # no scribbles layer
    assert any("Add scribbles layer" in e for e in errors())
    lab = w.add_scribbles()
    lab.data[10, 30, :] = 1  # one class only
    w.train()
    wait_widget(w, 120_000)
    assert any("only class 1" in e for e in errors()) and w.classifier is None
    viewer.add_labels(np.zeros((3, 4, 5), np.uint8), name="small")
    w.scribbles.value = viewer.layers["small"]
    w.train()
    assert any("has shape (3, 4, 5)" in e for e in errors())
    w.path.value = Path("not-there.npz")
    w.load()
    assert any("no such file" in e for e in errors())
    assert "vol probability" not in viewer.layers


@pytest.mark.slow
def test_organoid_screenshot(make_napari_viewer, wait_widget, errors, shared_data, tmp_path, qtbot):
    """The widget on btc's organoid (two channels): strokes of tests/test_classifier_real.py,
    labels swapped to the widget's convention (1 = tissue)."""
    import sys

    import napari_tissue_cartography as ntc

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from test_classifier_real import ORGANOID, organoid_scribbles

    v = ntc.read_volume(shared_data / ORGANOID)
    s = organoid_scribbles(v)
    s = np.where(s == 1, 2, np.where(s == 2, 1, 0)).astype(np.uint8)
    viewer = make_napari_viewer(show=True)
    sp = tuple(float(x) for x in v.spacing)
    # one Image layer of both channels (C, Z, Y, X): the classifier reads every channel
    img = viewer.add_image(np.asarray(v.data, np.float32)[1], name="organoid betaCat", scale=sp, colormap="gray")
    w = ClassifierWidget(viewer)
    viewer.window.add_dock_widget(w, name="Segment (pixel classifier)")
    w.layer.value = img
    lab = w.add_scribbles()
    lab.data[:] = s
    lab.refresh()
    w.train()
    wait_widget(w, 300_000)
    assert errors() == []
    assert w.classifier.info["oob_accuracy"] > 0.9
    viewer.dims.ndisplay = 2
    viewer.dims.set_point(0, 15 * sp[0])
    qtbot.waitUntil(lambda: w.preview_layer is not None and w.preview_layer.data[15].any(), timeout=20_000)
    viewer.layers.selection.active = lab
    viewer.reset_view()
    viewer.window._qt_window.resize(1400, 900)
    qtbot.wait(300)
    out = DOCS_IMAGES if os.environ.get("NTC_DOCS_SCREENSHOTS") == "1" else tmp_path
    out.mkdir(parents=True, exist_ok=True)
    shot = viewer.screenshot(canvas_only=False, flash=False)
    from skimage.io import imsave

    imsave(out / "classifier_widget.png", shot, check_contrast=False)
    assert shot[..., :3].std() > 5
    tissue = w.preview_layer.data[15] > 0.5
    assert 0.1 < tissue.mean() < 0.6


def test_too_large_for_the_feature_table_uses_blocks(shell_viewer, wait_widget, errors, monkeypatch):
    """Where the feature table would not fit in memory: a warning, training and prediction
    block by block, the same probabilities; no preview."""
    import napari_tissue_cartography.viewer._classifier_steps as cs_mod
    import napari_tissue_cartography.viewer._classifier_widget as cw_mod

    viewer, w, vol, shell, r = shell_viewer
    lab = w.add_scribbles()
    _paint(lab.data, shell, r)
    w.train()
    wait_widget(w, 120_000)
    w.predict()
    wait_widget(w, 120_000)
    want = viewer.layers["vol probability"].data
    w.classifier = w.features = w._features_key = None
    monkeypatch.setattr(cs_mod, "table_fits", lambda *a, **k: False)
    monkeypatch.setattr(cw_mod, "table_fits", lambda *a, **k: False)
    w.train()
    wait_widget(w, 120_000)
    assert w.features is None and w.classifier is not None
    assert any("do not fit in memory" in m for m in w.warnings)
    assert w.update_preview() is None
    w.predict()
    wait_widget(w, 120_000)
    np.testing.assert_array_equal(viewer.layers["vol probability 2"].data, want)
    assert errors() == []


def test_time_lapse_predicted_frame_by_frame(make_napari_viewer, wait_widget, errors):
    """A (T, Z, Y, X) layer: trained on the shown frame, Predict gives every frame; the second
    frame (new noise) is segmented as well as the first."""
    vol, shell, r = _shell_volume(0)
    vol2, _, _ = _shell_volume(1)
    viewer = make_napari_viewer(show=True)
    img = viewer.add_image(np.stack([vol, vol2]), name="movie", scale=(1.0,) + SPACING,
                           metadata={"ntc_axes": "T, Z, Y, X"})
    w = ClassifierWidget(viewer)
    w.layer.value = img
    lab = w.add_scribbles()
    assert lab.data.shape == SHAPE
    _paint(lab.data, shell, r)
    w.train()
    wait_widget(w, 120_000)
    w.predict()
    wait_widget(w, 120_000)
    assert errors() == []
    prob = viewer.layers["movie probability"]
    assert prob.data.shape == (2,) + SHAPE and prob.metadata["ntc_axes"] == "T, Z, Y, X"
    np.testing.assert_allclose(prob.scale, (1.0,) + SPACING)
    for t in range(2):
        assert _auc(prob.data[t], shell) > 0.99, t
