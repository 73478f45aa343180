"""Review: a layer removed while its step runs; Cancel then run again."""

from __future__ import annotations

import numpy as np

from napari_tissue_cartography.viewer._mesh_widget import MeshWidget
from napari_tissue_cartography.viewer._uv_widget import UVWidget


def _ball(shape=(30, 30, 30), r=9.0):
    z, y, x = np.indices(shape, dtype=float)
    c = (np.asarray(shape) - 1) / 2
    return (np.sqrt((z - c[0]) ** 2 + (y - c[1]) ** 2 + (x - c[2]) ** 2) < r).astype(np.float32)


def test_mesh_input_removed_mid_run_and_cancel_rerun(make_napari_viewer, wait_widget, errors, qtbot):
    viewer = make_napari_viewer(show=True)
    img = viewer.add_image(_ball(), name="ball")
    w = MeshWidget(viewer)
    viewer.window.add_dock_widget(w)
    w.layer.value = img
    w.make_mesh()
    viewer.layers.remove(img)
    wait_widget(w)
    print("after removal:", errors(), [lay.name for lay in viewer.layers])
    assert errors() == []
    assert "ball surface" in viewer.layers
    img = viewer.add_image(_ball(), name="ball2")
    w.layer.value = img
    w.make_mesh()
    w.cancel()
    wait_widget(w)
    w.make_mesh()
    wait_widget(w)
    assert errors() == []
    assert "ball2 surface" in viewer.layers


def test_uv_surface_removed_mid_run(make_napari_viewer, wait_widget, errors, qtbot):
    viewer = make_napari_viewer(show=True)
    img = viewer.add_image(_ball(), name="ball")
    m = MeshWidget(viewer)
    m.layer.value = img
    m.make_mesh()
    wait_widget(m)
    surf = viewer.layers["ball surface"]
    w = UVWidget(viewer)
    viewer.window.add_dock_widget(w)
    w.surface.value = surf
    w.method.value = "sphere"
    w.compute()
    viewer.layers.remove(surf)
    wait_widget(w)
    print("uv after removal:", errors(), [lay.name for lay in viewer.layers])
    assert errors() == []
    # run it again on a new surface: fine
    m.make_mesh()
    wait_widget(m)
    w.surface.value = viewer.layers["ball surface"]
    w.compute()
    w.compute()  # a second press while it runs: ignored or refused in words
    wait_widget(w)
    print("uv twice:", errors())
    assert all("Traceback" not in e for e in errors())
