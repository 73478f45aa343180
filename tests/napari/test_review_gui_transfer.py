"""Review: Align and transfer with a reference without UV, or the reference among its targets."""

from __future__ import annotations

import numpy as np

from napari_tissue_cartography.viewer._mesh_widget import MeshWidget
from napari_tissue_cartography.viewer._transfer_widget import TransferWidget


def _ball(shape=(30, 30, 30), r=9.0):
    z, y, x = np.indices(shape, dtype=float)
    c = (np.asarray(shape) - 1) / 2
    return (np.sqrt((z - c[0]) ** 2 + (y - c[1]) ** 2 + (x - c[2]) ** 2) < r).astype(np.float32)


def test_reference_without_uv_and_reference_as_target(make_napari_viewer, wait_widget, errors):
    viewer = make_napari_viewer(show=True)
    img = viewer.add_image(_ball(), name="ball")
    m = MeshWidget(viewer)
    m.layer.value = img
    m.make_mesh()
    wait_widget(m)
    m.make_mesh()
    wait_widget(m)
    w = TransferWidget(viewer)
    viewer.window.add_dock_widget(w)
    w.reference.value = viewer.layers["ball surface"]
    w.targets.value = [viewer.layers["ball surface 2"]]
    w.run()
    wait_widget(w)
    e1 = errors()
    print("no uv:", e1)
    assert len(e1) == 1 and "reference (UV): layer 'ball surface' has no UV map" in e1[0]
    assert "projecting" not in e1[0]
    w.targets.value = [viewer.layers["ball surface"], viewer.layers["ball surface 2"]]
    w.run()
    wait_widget(w)
    print("ref as target:", errors()[1:])
    assert len(errors()) == 2
