"""Review: Segment and mesh on a 4D time-lapse layer meshes the frame the slider shows."""

from __future__ import annotations

import numpy as np

from napari_tissue_cartography.viewer._layers import AXES_KEY, TIME_AXES
from napari_tissue_cartography.viewer._mesh_widget import MeshWidget


def test_mesh_of_the_shown_frame(make_napari_viewer, wait_widget, errors, qtbot):
    z, y, x = np.indices((24, 24, 24), dtype=float)
    movie = np.zeros((3, 24, 24, 24), np.float32)
    for t, r in enumerate((4.0, 6.0, 8.0)):
        movie[t] = np.sqrt((z - 11.5) ** 2 + (y - 11.5) ** 2 + (x - 11.5) ** 2) < r
    viewer = make_napari_viewer(show=True)
    img = viewer.add_image(movie, name="movie", scale=(1, 1.5, 1.0, 1.0), metadata={AXES_KEY: TIME_AXES})
    viewer.dims.set_current_step(0, 2)
    w = MeshWidget(viewer)
    viewer.window.add_dock_widget(w)
    w.layer.value = img
    w.make_mesh()
    wait_widget(w)
    print(errors(), w._status.value)
    assert errors() == []
    surf = viewer.layers["movie surface"]
    v = np.asarray(surf.data[0], float)[:, -3:] * np.asarray(surf.scale)[-3:] + np.asarray(surf.translate)[-3:]
    c = np.array([11.5 * 1.5, 11.5, 11.5])
    r = np.linalg.norm(v - c, axis=1)
    print("radius", np.median(r), surf.data[0].shape, surf.scale)
    # frame 2: radius 8 voxels = 8 µm in y, x (the z axis is 1.5 µm / voxel: an ellipsoid 12 µm tall)
    assert np.median(np.linalg.norm((v - c) / [1.5, 1, 1], axis=1)) > 6.5
