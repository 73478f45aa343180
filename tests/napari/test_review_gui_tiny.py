"""Review: the pixel classifier on a 5x5x5 volume (smaller than its feature scales)."""

from __future__ import annotations

import numpy as np

from napari_tissue_cartography.viewer._classifier_widget import ClassifierWidget


def test_tiny_volume_train_predict(make_napari_viewer, wait_widget, errors, qtbot):
    vol = np.zeros((5, 5, 5), np.float32)
    vol[:, :, 3:] = 1.0
    viewer = make_napari_viewer(show=True)
    img = viewer.add_image(vol, name="tiny", scale=(2.0, 0.5, 0.5))
    w = ClassifierWidget(viewer)
    viewer.window.add_dock_widget(w)
    w.layer.value = img
    lab = w.add_scribbles()
    lab.data[:, :, 4] = 1
    lab.data[:, :, 0] = 2
    w.train()
    wait_widget(w)
    print("train:", errors(), w._status.value, w.quality.value)
    w.predict()
    wait_widget(w)
    print("predict:", errors(), w._status.value)
    assert errors() == []
    p = viewer.layers["tiny probability"]
    assert np.allclose(p.scale[-3:], (2.0, 0.5, 0.5))
    assert np.asarray(p.data)[..., 4].mean() > 0.5 > np.asarray(p.data)[..., 0].mean()
