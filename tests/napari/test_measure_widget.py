"""GUI test of the Measure and Distortion widgets (Xvfb): analytic sphere projection."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import napari_tissue_cartography as ntc

pytest.importorskip("napari")

R = 10.0
CENTER = np.array([50.0, 60.0, 70.0])
# The documentation screenshot is refreshed only on request (NTC_DOCS_SCREENSHOTS=1): a test
# run must not rewrite tracked files.
DOCS_IMAGES = Path(__file__).resolve().parents[2] / "docs" / "images"


def _sphere_projection(n=256):
    i, j = np.mgrid[0:n, 0:n].astype(np.float64)
    u, v = (j + 0.5) / n, 1 - (i + 0.5) / n
    phi, th = 2 * np.pi * u, np.pi * (1 - v)
    unit = np.stack([np.cos(th), np.sin(th) * np.cos(phi), np.sin(th) * np.sin(phi)])
    pos = CENTER[:, None, None] + R * unit
    # a pattern of "cells": bright rings of latitude/longitude
    img = 1 + np.cos(12 * phi) * np.cos(12 * th)
    data = np.stack([img[None], np.stack([pos[0]])])  # (2 channels, 1 layer, H, W)
    return ntc.Projection(data=data, positions=pos, normals=unit, offsets=[0.0], channel_names=["membrane", "z"])


def _tiles(n, k=4):
    return ((np.arange(n)[:, None] * k // n) * k + (np.arange(n)[None, :] * k // n) + 1).astype(np.int32)


def test_measure_and_distortion_widgets(make_napari_viewer, qtbot, wait_widget, errors, tmp_path):
    from napari_tissue_cartography.viewer._layers import add_layer_tuples, projection_to_layer_tuples
    from napari_tissue_cartography.viewer._measure_widget import DistortionWidget, MeasureWidget

    viewer = make_napari_viewer(show=True)
    proj = _sphere_projection(256)
    layers = add_layer_tuples(viewer, projection_to_layer_tuples(proj, name="sphere"))
    # the projection layers may be placed in world µm beside the surface: annotations drawn on
    # them share their scale and translate (pixel coordinates are data coordinates)
    sc, tr = np.asarray(layers[0].scale), np.asarray(layers[0].translate)
    # the map is (offset, one Z plane, H, W); annotations drawn on it are (offset, row, col)
    sc, tr = sc[[0, 2, 3]], tr[[0, 2, 3]]
    lab = viewer.add_labels(_tiles(256), name="cells", opacity=0.35, scale=sc[-2:], translate=tr[-2:])

    w = MeasureWidget(viewer)
    viewer.window.add_dock_widget(w, name="Measure", area="right")
    w.labels_box.value = lab
    w.projection_box.value = layers[0]
    w.run()
    wait_widget(w)
    assert errors() == []
    df = w.results
    assert len(df) == 16
    assert abs(df["area_um2"].sum() / (4 * np.pi * R**2) - 1) < 5e-3
    feats = lab.features
    assert list(feats["index"]) == list(range(1, 17))
    np.testing.assert_allclose(feats["area_um2"], df["area_um2"])
    assert w.table.shape[0] == 16
    assert "perimeter_um" in w.table.column_headers
    assert "mean_c0_l0" in df.columns

    # CSV: written atomically, never overwritten unless ticked
    out = tmp_path / "cells.csv"
    w.csv_path.value = out
    assert w.export_csv() == out
    back = pd.read_csv(out)
    np.testing.assert_allclose(back["area_um2"], df["area_um2"])
    out.write_text("keep me")
    assert w.export_csv() is None
    assert any("exists" in e for e in errors())
    assert out.read_text() == "keep me"
    w.overwrite.value = True
    assert w.export_csv() == out
    assert len(pd.read_csv(out)) == 16
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]

    # the positions layer alone (geometry only)
    pos_layer = viewer.add_image(np.asarray(proj.positions), name="bare positions", visible=False,
                                 scale=sc, translate=tr)
    w.reset_choices()
    w.projection_box.value = pos_layer
    w.run()
    wait_widget(w)
    assert not any(c.startswith("mean_") for c in w.results.columns)

    # points and a path drawn on the projection (data coordinates (layer, row, col)) -> 3D
    pts = viewer.add_points(np.array([[0, 127.5, 63.5], [0, 10.0, 10.0]]), name="marks", scale=sc, translate=tr)
    w.reset_choices()
    w.projection_box.value = layers[0]
    w.annotation_box.value = pts
    p3 = w.map_to_3d()
    assert p3 is not None and p3.name == "marks 3D"
    # row 127.5 is the equator, column 63.5 is φ = π/2: +X
    np.testing.assert_allclose(p3.data[0], CENTER + [0, 0, R], atol=1e-3)
    path = viewer.add_shapes([np.array([[0, 0.0, 100.0], [0, 255.0, 100.0]])], shape_type="path", name="meridian",
                             scale=sc, translate=tr)
    w.reset_choices()
    w.annotation_box.value = path
    lengths = w.map_to_3d()
    assert lengths[0] == pytest.approx(np.pi * R * 255 / 256, rel=2e-3)
    assert path.features["length_um"][0] == pytest.approx(lengths[0])
    tracks = viewer.add_tracks(np.array([[1, 0, 127.5, 63.5], [1, 1, 127.5, 127.5]]), name="cell track",
                               scale=(1.0, sc[-2], sc[-1]), translate=(0.0, tr[-2], tr[-1]))
    w.reset_choices()
    w.annotation_box.value = tracks
    t3 = w.map_to_3d()
    np.testing.assert_allclose(t3.data[:, 2:], [CENTER + [0, 0, R], CENTER + [0, -R, 0]], atol=1e-3)

    # labels painted on a surface with the same lat-long UV map
    from napari_tissue_cartography.viewer._layers import mesh_to_surface_tuple
    from napari_tissue_cartography.datasets import ellipsoid_mesh

    mesh = ellipsoid_mesh(CENTER, (R, R, R), 32, 64, polar_axis=0)
    surf = add_layer_tuples(viewer, [mesh_to_surface_tuple(mesh, name="sphere mesh")])[0]
    w.reset_choices()
    w.surface_box.value = surf
    painted = w.labels_to_surface()
    assert painted is not None
    vals = painted.metadata["ntc_vertex_labels"]
    vz = mesh.vertices[:, 0] - CENTER[0]
    # the northernmost ring (z > R cos 45°) lies in the first row of tiles: labels 1..4
    assert set(np.unique(vals[vz > R * 0.75])) <= {1, 2, 3, 4}
    assert set(np.unique(vals[vz < -R * 0.75])) <= {13, 14, 15, 16}
    painted.visible = False

    d = DistortionWidget(viewer)
    viewer.window.add_dock_widget(d, name="Distortion", area="right")
    d.projection_box.value = layers[0]
    d.run()
    wait_widget(d)
    area = viewer.layers["sphere area factor (µm²/px)"].data
    assert area.shape == (256, 256)
    assert abs(np.nansum(area) / (4 * np.pi * R**2) - 1) < 5e-3
    ang = viewer.layers["sphere angle distortion"].data
    assert np.nanmin(ang) >= 1.0
    np.testing.assert_allclose(viewer.layers["sphere angle distortion"].scale, layers[0].scale[-2:])

    # screenshot of the viewer with both docks and the table
    viewer.layers["sphere angle distortion"].visible = False
    viewer.layers["sphere area factor (µm²/px)"].visible = False
    # the 3D layers would set the canvas to 4D world coordinates: drop them for the picture
    for name in ("marks 3D", "cell track 3D", "cells on surface", "sphere mesh", "marks", "meridian", "cell track",
                 "bare positions"):
        viewer.layers.remove(name)
    viewer.dims.ndisplay = 2
    viewer.reset_view()
    viewer.layers.selection.active = lab
    w.reset_choices()
    w.projection_box.value = layers[0]
    w.csv_path.value = Path("cells.csv")
    viewer.window._qt_window.resize(1500, 950)
    from napari._qt.dialogs.qt_notification import NapariQtNotification

    for toast in viewer.window._qt_window.findChildren(NapariQtNotification):
        toast.close()  # the "measurements written" message of the export above
    qtbot.wait(300)
    out = DOCS_IMAGES if os.environ.get("NTC_DOCS_SCREENSHOTS") == "1" else tmp_path
    out.mkdir(parents=True, exist_ok=True)
    shot = viewer.screenshot(canvas_only=False, flash=False)
    from skimage.io import imsave

    imsave(out / "measure_widget.png", shot, check_contrast=False)
    assert shot[..., :3].std() > 5  # not a black (hidden) canvas
    assert shot.shape[0] > 200


def test_measure_widget_bad_input(make_napari_viewer, wait_widget, errors):
    from napari_tissue_cartography.viewer._layers import add_layer_tuples, projection_to_layer_tuples
    from napari_tissue_cartography.viewer._measure_widget import MeasureWidget

    viewer = make_napari_viewer()
    proj = _sphere_projection(64)
    layers = add_layer_tuples(viewer, projection_to_layer_tuples(proj, name="sphere"))
    lab = viewer.add_labels(np.ones((32, 64), np.int32), name="wrong")
    w = MeasureWidget(viewer)
    w.labels_box.value = lab
    w.projection_box.value = layers[0]
    w.run()
    wait_widget(w)
    msgs = errors()
    assert any("64 × 64 pixels" in m and "viewer.add_labels" not in m for m in msgs), msgs
    assert w.results is None
    # nothing measured: export refuses with a message
    assert w.export_csv() is None
    assert any("nothing measured" in m for m in errors())
    # a plain image that is not a projection is not offered
    viewer.add_image(np.zeros((64, 64)), name="plain")
    w.reset_choices()
    names = [getattr(c, "name", None) for c in w.projection_box.choices]
    assert "plain" not in names
