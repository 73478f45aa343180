"""GUI tests of the tissue additions: the mesh widget's height map (preview of the height
field), open-at-border and snap-to-signal; the project widget's "combine layers"; curvature and
thickness in the Distortion widget, saved with the projection; the organoid's apical sheet.

Screenshots go to docs/images only on request (NTC_DOCS_SCREENSHOTS=1), else to tmp_path.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.gui
pytest.importorskip("napari")

from napari_tissue_cartography.viewer._dock import step_widgets  # noqa: E402

DOCS_IMAGES = Path(__file__).resolve().parents[2] / "docs" / "images"
SP = (1.0, 0.5, 0.5)
SHAPE = (30, 64, 72)


def _out(tmp_path) -> Path:
    out = DOCS_IMAGES if os.environ.get("NTC_DOCS_SCREENSHOTS") == "1" else tmp_path
    out.mkdir(parents=True, exist_ok=True)
    return out


def _save(img, path):
    from skimage.io import imsave

    imsave(path, np.asarray(img), check_contrast=False)
    assert np.asarray(img)[..., :3].std() > 5  # not a blank picture


def wavy_truth(y, x):
    return 14.0 + 4.0 * np.sin(2 * np.pi * x / 24.0) * np.cos(2 * np.pi * y / 40.0)


def wavy_image(texture=False, flat=False):
    z, y, x = np.meshgrid(*(np.arange(n) * s for n, s in zip(SHAPE, SP)), indexing="ij")
    h = 14.0 if flat else wavy_truth(y, x)
    img = np.exp(-((z - h) ** 2) / (2 * 1.2 ** 2))
    if texture:
        img *= 1.0 + 0.8 * np.random.default_rng(1).random(SHAPE[1:])[None]
    return (img + 0.05 * np.random.default_rng(0).standard_normal(img.shape)).astype(np.float32)


def _mesh_widget(viewer, layer, dock=True):
    w = step_widgets().MeshWidget(viewer)
    if dock:
        viewer.window.add_dock_widget(w, name="mesh")
    w.reset_choices()
    w.layer.value = layer
    w.source.value = "height map"
    w.h_method.value = "local mean maximum"
    w.h_bin.value = 2
    return w


def test_height_map_preview_mesh_and_snap(make_napari_viewer, wait_widget, errors, qtbot, tmp_path):
    viewer = make_napari_viewer(show=True)
    img = viewer.add_image(wavy_image(), name="sheet", scale=SP)
    w = _mesh_widget(viewer, img)
    # the height controls replace the segmentation ones
    assert not w.h_bin.native.isHidden() and w.otsu.native.isHidden()
    w.preview_height()
    wait_widget(w)
    prev = viewer.layers["sheet height field"]
    assert prev.data.shape == (32, 36) and prev.visible
    rows = prev.translate[0] + prev.scale[0] * np.arange(32)
    cols = prev.translate[1] + prev.scale[1] * np.arange(36)
    rms = float(np.sqrt(np.nanmean((prev.data - wavy_truth(rows[:, None], cols[None, :])) ** 2)))
    assert rms < SP[0]  # within one voxel (measured ~0.1 voxel)
    assert "100% with signal" in w.quality.value

    w.make_mesh()
    wait_widget(w)
    surf = viewer.layers["sheet height map"]
    mesh = surf.metadata["ntc_mesh"]
    assert mesh.has_uv and mesh.n_vertices == 32 * 36
    assert "open (1 boundary loop(s))" in w.quality.value
    # snap an existing surface: a flat sheet at z = 14 µm moves onto the wave
    flat = mesh.copy(vertices=np.column_stack([np.full(mesh.n_vertices, 14.0), mesh.vertices[:, 1:]]))
    from napari_tissue_cartography.viewer._layers import add_layer_tuples, mesh_to_surface_tuple

    add_layer_tuples(viewer, [mesh_to_surface_tuple(flat, "flat")])
    w.reset_choices()
    w.snap_surface.value = viewer.layers["flat"]
    w.snap_search.value = 6.0
    w.snap_smoothness.value = 0.5
    w.snap_iterations.value = 3
    w.snap_to_signal()
    wait_widget(w)
    snapped = viewer.layers["flat snapped"].metadata["ntc_mesh"]
    assert np.array_equal(snapped.faces, flat.faces) and snapped.has_uv
    v = snapped.vertices
    inner = (v[:, 1] > 3) & (v[:, 1] < 28) & (v[:, 2] > 3) & (v[:, 2] < 32)
    assert np.sqrt(np.mean((v[inner, 0] - wavy_truth(v[inner, 1], v[inner, 2])) ** 2)) < 0.6
    assert "moved" in w.quality.value
    assert not errors()
    viewer.layers["flat"].visible = False
    viewer.window._qt_window.resize(1400, 900)
    viewer.dims.ndisplay = 3
    viewer.reset_view()
    viewer.camera.angles = (0, 35, 60)
    qtbot.wait(200)
    _save(viewer.screenshot(canvas_only=False, flash=False), _out(tmp_path) / "mesh_widget_height_map.png")


def test_open_at_border_leaves_no_lid(make_napari_viewer, wait_widget, errors):
    viewer = make_napari_viewer(show=True)
    z, y, x = np.mgrid[0:24, 0:40, 0:40].astype(float)
    ball = ((z - 20) ** 2 + (y - 20) ** 2 + (x - 20) ** 2) < 12 ** 2  # cut by the last Z plane
    lab = viewer.add_labels(ball.astype(np.uint8), name="ball")
    w = step_widgets().MeshWidget(viewer)
    viewer.window.add_dock_widget(w)
    w.reset_choices()
    w.layer.value = lab
    w.smooth_iterations.value = 0
    w.make_mesh()
    wait_widget(w)
    closed = viewer.layers["ball surface"].metadata["ntc_mesh"]
    w.open_at_border.value = True
    w.make_mesh()
    wait_widget(w)
    opened = viewer.layers["ball surface 2"].metadata["ntc_mesh"]
    on_plane = lambda m: int(np.sum(m.vertices[:, 0] >= 23 - 1e-6))  # noqa: E731
    assert viewer.layers["ball surface"].metadata["ntc_quality"]["closed"]
    assert on_plane(closed) > 100  # the lid
    q = viewer.layers["ball surface 2"].metadata["ntc_quality"]
    assert not q["closed"] and q["n_boundary_loops"] == 1 and q["genus"] == 0
    assert on_plane(opened) == 0 and opened.vertices[:, 0].max() < 23
    assert viewer.layers["ball surface 2"].metadata["ntc_recipe"]["open_at_border"] is True
    # the same through the viewer API
    from napari_tissue_cartography import viewer as api

    (lay,) = api.mesh_volume(viewer, lab, smooth_iterations=0, open_at_border=True, name="ball api")
    assert lay.metadata["ntc_mesh"].n_vertices == opened.n_vertices
    assert not errors()


def _frame(viewer, keep):
    """Frame the view on the layers named ``keep`` (the others are taken out for the reset and
    put back hidden, so that the widgets' choices stay)."""
    others = [lay for lay in list(viewer.layers) if lay.name not in keep]
    for lay in others:
        viewer.layers.remove(lay)
    viewer.reset_view()
    for lay in others:
        lay.visible = False
        viewer.layers.insert(0, lay)


def _close_toasts(viewer):
    from napari._qt.dialogs.qt_notification import NapariQtNotification

    for toast in viewer.window._qt_window.findChildren(NapariQtNotification):
        toast.close()


def _sheet_with_uv(viewer, wait_widget, img_layer):
    w = _mesh_widget(viewer, img_layer, dock=False)
    w.make_mesh()
    wait_widget(w)
    return viewer.layers[f"{img_layer.name} height map"]


def test_project_widget_combines_layers(make_napari_viewer, wait_widget, errors, qtbot, tmp_path):
    viewer = make_napari_viewer(show=True)
    img = viewer.add_image(wavy_image(texture=True, flat=True), name="cells", scale=SP)  # cells on a sheet
    surf = _sheet_with_uv(viewer, wait_widget, img)
    pw = step_widgets().ProjectWidget(viewer)
    viewer.window.add_dock_widget(pw, name="project")
    pw.reset_choices()
    pw.channels.value = [img]
    pw.surface.value = surf
    pw.size.value = 64
    pw.offsets.value = "-2:2:1"
    pw.texture.value = False
    pw.name.value = "all"
    pw.project()
    wait_widget(pw)
    every = np.asarray(viewer.layers["all cells"].data)  # (L, 1, H, W)
    assert every.shape == (5, 1, 64, 64)
    pw.name.value = "mx"
    pw.reduce.value = "max"
    pw.project()
    wait_widget(pw)
    mx = np.asarray(viewer.layers["mx cells"].data)
    assert mx.shape == (1, 1, 64, 64)
    np.testing.assert_array_equal(mx[0, 0], np.nanmax(every[:, 0], axis=0))
    from napari_tissue_cartography import viewer as api

    out = api.project_to_layers(viewer, [img], surf, size=64, offsets="-2:2:1", texture=False, name="api",
                                reduce="mean")
    np.testing.assert_allclose(np.asarray(out[0].data)[0, 0], np.nanmean(every[:, 0], axis=0), rtol=1e-5)
    pw.name.value = "bf"
    pw.reduce.value = "best focus"
    pw.project()
    wait_widget(pw)
    focus = viewer.layers["bf best focus"]
    assert focus.data.shape == (64, 64) and focus.visible
    np.testing.assert_allclose(focus.scale, viewer.layers["bf cells"].scale[-2:])
    fin = focus.data[np.isfinite(focus.data)]
    assert fin.size == 64 * 64 and set(np.unique(fin)) <= {-2.0, -1.0, 0.0, 1.0, 2.0}
    assert np.mean(fin == 0.0) > 0.5  # the sheet's own layer is the sharpest (measured 0.9)
    # saved: the map is its own tif, read back with the projection
    save = step_widgets().SaveWidget(viewer)
    save.reset_choices()
    save.projection.value = viewer.layers["bf cells"]
    save.folder.value = tmp_path
    save.basename.value = "bf"
    save.save()
    wait_widget(save)
    assert (tmp_path / "bf_projection_best_focus_layer.tif").is_file()
    from napari_tissue_cartography.io import read_projection

    back = read_projection(tmp_path / "bf_projection.tif")
    assert back.metadata["best_focus_layer"].shape == (1, 64, 64)
    # the plugin's reader shows it again
    viewer.open(str(tmp_path / "bf_projection.tif"), plugin="napari-tissue-cartography")
    np.testing.assert_array_equal(viewer.layers["bf_projection best focus"].data, focus.data)
    viewer.layers.remove("bf_projection best focus")
    viewer.layers.remove("bf_projection cells")
    viewer.layers.remove("bf_projection positions")
    viewer.layers.remove("bf_projection normals")
    assert not errors()
    # the picture: the best-focus map beside the projection, without the volumes
    viewer.dims.ndisplay = 2
    focus.translate = (focus.translate[0], focus.translate[1] + 1.1 * focus.data.shape[1] * focus.scale[1])
    viewer.window._qt_window.resize(1400, 900)
    _close_toasts(viewer)
    _frame(viewer, ("bf cells", "bf best focus"))
    pw.reset_choices()
    pw.channels.value = [img]
    pw.surface.value = surf
    qtbot.wait(300)
    _save(viewer.screenshot(canvas_only=False, flash=False), _out(tmp_path) / "project_widget_best_focus.png")


def test_distortion_widget_curvature_and_thickness(make_napari_viewer, wait_widget, errors, qtbot, tmp_path):
    viewer = make_napari_viewer(show=True)
    img = viewer.add_image(wavy_image(), name="sheet", scale=SP)
    surf = _sheet_with_uv(viewer, wait_widget, img)
    mesh = surf.metadata["ntc_mesh"]
    pw = step_widgets().ProjectWidget(viewer)
    pw.reset_choices()
    pw.channels.value = [img]
    pw.surface.value = surf
    pw.size.value = 48
    pw.texture.value = False
    pw.project()
    wait_widget(pw)
    from napari_tissue_cartography.viewer._layers import add_layer_tuples, mesh_to_surface_tuple

    basal = mesh.copy(vertices=mesh.vertices + 1.5 * np.asarray(mesh.normals))
    add_layer_tuples(viewer, [mesh_to_surface_tuple(basal, "basal")])
    dw = step_widgets().DistortionWidget(viewer)
    viewer.window.add_dock_widget(dw, name="distortion")
    dw.reset_choices()
    dw.projection_box.value = viewer.layers["projection sheet"]
    dw.surface_box.value = surf
    dw.radius.value = 2
    dw.show_curvature()
    wait_widget(dw)
    col = viewer.layers["sheet height map mean curvature"]
    import napari_tissue_cartography as ntc

    k = ntc.curvature(mesh, radius=2)
    np.testing.assert_allclose(col.metadata["ntc_curvature"]["mean"], k["mean"])
    for f in ("mean", "gaussian", "k1", "k2"):
        lay = viewer.layers[f"sheet height map curvature {f} map"]
        assert lay.data.shape == (48, 48)
    np.testing.assert_allclose(viewer.layers["sheet height map curvature mean map"].data,
                               ntc.vertex_field_to_uv(mesh, k["mean"], 48), rtol=1e-5, atol=1e-7)
    dw.outer_box.value = viewer.layers["basal"]
    dw.show_thickness()
    wait_widget(dw)
    d = viewer.layers["sheet height map thickness"].metadata["ntc_thickness"]
    assert np.median(d) == pytest.approx(1.5, abs=0.05)
    tmap = viewer.layers["sheet height map thickness map"].data
    assert tmap.shape == (48, 48) and np.nanmedian(tmap) == pytest.approx(1.5, abs=0.05)
    assert "saved with the projection" in dw.result.value and "median 1.5" in dw.result.value
    save = step_widgets().SaveWidget(viewer)
    save.reset_choices()
    save.projection.value = viewer.layers["projection sheet"]
    save.folder.value = tmp_path
    save.basename.value = "t"
    save.save()
    wait_widget(save)
    for f in ("curvature_mean", "curvature_gaussian", "curvature_k1", "curvature_k2", "thickness"):
        assert (tmp_path / f"t_projection_{f}.tif").is_file()
    from napari_tissue_cartography.viewer._reader import read_tif_layers

    read = {t[1]["name"]: t[0] for t in read_tif_layers(str(tmp_path / "t_projection.tif"))}
    np.testing.assert_allclose(read["t_projection thickness map"], tmap, equal_nan=True)
    assert not errors()
    viewer.window._qt_window.resize(1400, 900)
    _close_toasts(viewer)
    viewer.dims.ndisplay = 3
    _frame(viewer, ("sheet height map mean curvature", "sheet height map curvature mean map"))
    dw.reset_choices()
    dw.projection_box.value = viewer.layers["projection sheet"]
    dw.surface_box.value = surf
    dw.outer_box.value = viewer.layers["basal"]
    viewer.camera.angles = (0, 35, 60)
    qtbot.wait(200)
    _save(viewer.screenshot(canvas_only=False, flash=False), _out(tmp_path) / "distortion_widget_curvature.png")


def test_organoid_apical_sheet_through_the_widget(make_napari_viewer, wait_widget, errors, qtbot, tmp_path,
                                                  shared_data):
    """btc's neural-tube organoid: a height map of beta-catenin snapped onto the signal is an
    open disk on the apical (lumen-facing) surface."""
    import napari_tissue_cartography as ntc
    from skimage.filters import threshold_otsu

    from napari_tissue_cartography._geometry import topology

    vol = ntc.read_volume(shared_data / "organoid" / "Neural_tube_organoid_DAPI_betaCat-small.tif")
    viewer = make_napari_viewer(show=True)
    sp = tuple(vol.spacing)
    viewer.add_image(np.asarray(vol.data[0]), name="DAPI", scale=sp, colormap="blue", blending="additive",
                     visible=False)
    bc = viewer.add_image(np.asarray(vol.data[1]), name="beta-catenin", scale=sp, colormap="magenta",
                          blending="additive")
    w = step_widgets().MeshWidget(viewer)
    viewer.window.add_dock_widget(w, name="mesh")
    w.reset_choices()
    w.layer.value = bc
    w.source.value = "height map"
    w.h_method.value = "local std maximum"
    w.h_sigma.value = 3.4
    w.h_bin.value = 2
    w.h_smoothness.value = 1.0
    w.h_min_contrast.value = 0.3
    w.preview_height()
    wait_widget(w)
    assert viewer.layers["beta-catenin height field"].data.shape == (57, 57)
    w.make_mesh()
    wait_widget(w)
    sheet = viewer.layers["beta-catenin height map"].metadata["ntc_mesh"]
    w.reset_choices()
    w.snap_surface.value = viewer.layers["beta-catenin height map"]
    w.snap_search.value = 4.0
    w.snap_target.value = "intensity maximum"
    w.snap_smoothness.value = 2.0
    w.snap_to_signal()
    wait_widget(w)
    apical = viewer.layers["beta-catenin height map snapped"].metadata["ntc_mesh"]
    b = np.asarray(vol.data[1], float)
    otsu = threshold_otsu(b)  # 72.7
    on_signal = lambda m: float(np.mean(ntc.project_vertices(vol, m, channels=[1], offsets=[0.0])[0, 0] > otsu))  # noqa: E731
    # measured: 95.4 % of the height map's vertices on beta-catenin above Otsu, 97.5 % snapped
    assert on_signal(sheet) > 0.93 and on_signal(apical) > 0.96 and on_signal(apical) >= on_signal(sheet)
    vals = ntc.project_vertices(vol, apical, channels=[1], offsets=[0.0])[0, 0]
    assert np.median(vals) > np.percentile(b, 95)  # the bright apical ring, not the tissue (262 vs 170)
    t = topology(apical.faces, apical.n_vertices)
    assert t["n_components"] == 1 and t["genus"] == 0 and len(t["boundary_loops"]) == 1
    assert apical.n_vertices == sheet.n_vertices == 680 and apical.has_uv
    top = (np.array(vol.shape[1:]) - 1) * vol.spacing
    assert not np.any((apical.vertices <= 1e-6) | (apical.vertices >= top - 1e-6))  # no border lid
    assert not errors()
    # the picture: the sheet on the lumen's roof, the beta-catenin volume around it
    viewer.layers["beta-catenin height field"].visible = False
    viewer.layers["beta-catenin height map"].visible = False
    snapped = viewer.layers["beta-catenin height map snapped"]
    snapped.colormap = "yellow"
    snapped.opacity = 0.8
    bc.contrast_limits = (20, 300)
    viewer.dims.ndisplay = 3
    viewer.window._qt_window.resize(1400, 900)
    viewer.reset_view()
    viewer.camera.angles = (15, 55, 100)  # from the side: the sheet on the lumen's roof
    viewer.camera.zoom *= 1.6
    qtbot.wait(300)
    _save(viewer.screenshot(canvas_only=False, flash=False), _out(tmp_path) / "organoid_apical_sheet_napari.png")


def test_height_map_and_snap_cancel_leave_nothing(make_napari_viewer, wait_widget, errors):
    viewer = make_napari_viewer(show=True)
    img = viewer.add_image(wavy_image(), name="sheet", scale=SP)
    w = _mesh_widget(viewer, img)
    for start in (w.make_mesh, w.preview_height):
        start()
        # the step may be past its last stage when Cancel arrives (superqt then emits no
        # "aborted"): either way the result is dropped and the status says so
        w.cancel()
        wait_widget(w)
        assert [lay.name for lay in viewer.layers] == ["sheet"]
        assert "cancelled" in w._status.value and w.mesh_button.enabled
    # a surface to snap that is not there: a notification, nothing added
    w.snap_surface.value = None
    assert w.snap_to_signal() is None
    assert any("surface to snap" in e for e in errors())
    assert [lay.name for lay in viewer.layers] == ["sheet"]
