"""Review probe: every button of the new widgets, pressed in odd viewer states, never raises."""

from __future__ import annotations

import importlib
import re

import numpy as np
import pytest
from magicgui.widgets import Container, PushButton

WIDGETS = [
    ("_classifier_widget", "ClassifierWidget"),
    ("_mesh_widget", "MeshWidget"),
    ("_uv_widget", "UVWidget"),
    ("_project_widget", "ProjectWidget"),
    ("_transfer_widget", "TransferWidget"),
    ("_measure_widget", "DistortionWidget"),
    ("_flow_widget", "FlowWidget"),
]


def _state(viewer, kind):
    if kind == "empty":
        return
    if kind == "labels":
        viewer.add_labels(np.zeros((8, 8, 8), np.uint8), name="lab")
    elif kind == "image2d":
        viewer.add_image(np.random.default_rng(0).random((16, 16)).astype(np.float32), name="im2d")
    elif kind == "tiny":
        v = np.zeros((5, 5, 5), np.float32)
        v[2, 2, 2] = 1
        viewer.add_image(v, name="tiny", scale=(2.0, 0.5, 0.5))
    elif kind == "surface_no_uv":
        verts = np.array([[0, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 0]], float)
        faces = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])
        viewer.add_surface((verts, faces), name="tet")
    elif kind == "4d":
        viewer.add_image(np.random.default_rng(0).random((3, 6, 6, 6)).astype(np.float32), name="t4d")


@pytest.mark.parametrize("kind", ["empty", "labels", "image2d", "tiny", "surface_no_uv", "4d"])
@pytest.mark.parametrize("mod,cls", WIDGETS)
def test_every_button_in_odd_states(make_napari_viewer, qtbot, errors, mod, cls, kind, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    viewer = make_napari_viewer(show=True)
    _state(viewer, kind)
    W = getattr(importlib.import_module(f"napari_tissue_cartography.viewer.{mod}"), cls)
    w = W(viewer)
    viewer.window.add_dock_widget(w)
    buttons = [b for b in w if isinstance(b, PushButton) and b.text != "Cancel"]
    # nested containers
    for c in w:
        if type(c) is Container:  # not FileEdit: its button opens a modal dialog
            buttons += [b for b in c if isinstance(b, PushButton)]
    for b in buttons:
        if not b.enabled:
            continue
        b.native.click()
        qtbot.waitUntil(lambda: w.worker is None, timeout=60_000)
        qtbot.wait(20)
    msgs = errors()
    print(kind, cls, msgs)
    # a bug shows as "<Type>Error: ..." (error_message's fallback); the library's errors are words
    assert not [m for m in msgs if re.search(r"\b[A-Z]\w*(Error|Exception): ", m)], msgs
    if kind in ("empty", "image2d"):  # nothing usable: every press was refused in words
        assert msgs
