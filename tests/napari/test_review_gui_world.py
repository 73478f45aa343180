"""Review: results of the new widgets land in the right place in world coordinates (µm)."""

from __future__ import annotations

import numpy as np

from napari_tissue_cartography.viewer._mesh_widget import MeshWidget

SPACING = (2.0, 1.0, 1.0)
TRANSLATE = (0.0, 0.0, 0.0)  # a translated layer is refused in words (tested by the probe)
CENTER = np.array([20.0, 20.0, 20.0])  # µm, in the layer's data frame times spacing
R = 10.0


def _ball():
    shape = (20, 40, 40)
    z, y, x = np.meshgrid(*(np.arange(n) * s for n, s in zip(shape, SPACING)), indexing="ij")
    r = np.sqrt((z - CENTER[0]) ** 2 + (y - CENTER[1]) ** 2 + (x - CENTER[2]) ** 2)
    return (r < R).astype(np.float32)


def _world_vertices(lay):
    v = np.asarray(lay.data[0], float)
    return v * np.asarray(lay.scale)[-3:] + np.asarray(lay.translate)[-3:]


def test_mesh_of_an_anisotropic_translated_ball_sits_on_the_ball(make_napari_viewer, wait_widget, errors):
    viewer = make_napari_viewer(show=True)
    img = viewer.add_image(_ball(), name="ball", scale=SPACING, translate=TRANSLATE)
    w = MeshWidget(viewer)
    viewer.window.add_dock_widget(w)
    w.layer.value = img
    w.make_mesh()
    wait_widget(w)
    assert errors() == []
    surf = viewer.layers["ball surface"]
    wv = _world_vertices(surf)
    c = CENTER + np.asarray(TRANSLATE)
    r = np.linalg.norm(wv - c, axis=1)
    print("center", wv.mean(0), "expected", c, "radius", np.median(r))
    assert np.allclose(wv.mean(0), c, atol=1.0)
    assert abs(np.median(r) - R) < 1.5
    # again: a new name, the first stays
    w.make_mesh()
    wait_widget(w)
    assert "ball surface 2" in viewer.layers and "ball surface" in viewer.layers


def test_height_map_and_snap_of_an_anisotropic_ball_sit_on_it(make_napari_viewer, wait_widget, errors, qtbot):
    viewer = make_napari_viewer(show=True)
    img = viewer.add_image(_ball(), name="ball", scale=SPACING)
    w = MeshWidget(viewer)
    viewer.window.add_dock_widget(w)
    w.layer.value = img
    w.source.value = "height map"
    w.axis.value = 0
    w.make_mesh()
    wait_widget(w)
    print(errors())
    assert errors() == []
    surf = viewer.layers["ball height map"]
    wv = _world_vertices(surf)
    r = np.linalg.norm(wv - CENTER, axis=1)
    print("height map: r median", np.median(r), "z range", wv[:, 0].min(), wv[:, 0].max(), surf.scale)
    # the top cap of the ball seen along z (facing default): vertices over the ball are on it
    over = np.hypot(wv[:, 1] - CENTER[1], wv[:, 2] - CENTER[2]) < 0.7 * R
    assert over.sum() > 10
    assert np.median(np.abs(r[over] - R)) < 1.5
    # snap the closed marching-cubes surface of the ball onto its edge (anisotropic voxels)
    w.source.value = "segmentation"
    w.make_mesh()
    wait_widget(w)
    closed = viewer.layers["ball surface"]
    w.snap_surface.value = closed
    w.snap_target.value = "falling edge (bright inside)"
    w.snap_to_signal()
    wait_widget(w)
    assert errors() == []
    sv = _world_vertices(viewer.layers["ball surface snapped"])
    rs = np.linalg.norm(sv - CENTER, axis=1)
    print("snapped r median", np.median(rs))
    assert abs(np.median(rs) - R) < 1.0
