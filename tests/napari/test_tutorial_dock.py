"""The tutorial walked through the one "Tissue cartography" dock, asserting what a user must be
able to trust: warnings reach the screen, results are visible whatever the volume's sliders
show, a reopened projection is measured, Cancel works during layer making, quality warnings."""

from __future__ import annotations

import time

import numpy as np
import pytest

pytestmark = pytest.mark.gui


@pytest.fixture
def notes():
    """Messages of the notifications (any severity) shown while the test runs."""
    from napari.utils.notifications import notification_manager

    start = len(notification_manager.records)

    def _get(severity=None):
        out = []
        for r in notification_manager.records[start:]:
            sev = str(getattr(r.severity, "value", r.severity))
            if severity is None or sev == severity:
                out.append(str(r.message))
        return out

    return _get


def _canvas(viewer, qtbot):
    qtbot.wait(200)
    return np.asarray(viewer.screenshot(canvas_only=True, flash=False), dtype=np.int16)


def test_tutorial_through_the_dock(make_napari_viewer, qtbot, wait_widget, notes, tmp_path):
    import tifffile

    from napari_tissue_cartography import datasets
    from napari_tissue_cartography.viewer import projection_of
    from napari_tissue_cartography.viewer._dock import TissueCartographyWidget

    viewer = make_napari_viewer(show=True)
    win = viewer.window._qt_window
    before = win.minimumSizeHint()
    dock = TissueCartographyWidget(viewer)
    viewer.window.add_dock_widget(dock, name="Tissue cartography", area="right")
    qtbot.wait(100)
    # one dock, every stage; it scrolls: the window's minimum size grows by the dock's width
    # at most, never in height (nine stacked docks made it grow past 3,000 px)
    from napari_tissue_cartography.viewer._dock import STAGES

    assert dock.toolbox.count() == len(STAGES) >= 12
    hint = dock.minimumSizeHint()
    assert hint.width() <= 470 and hint.height() <= 400, (hint.width(), hint.height())
    assert win.minimumSizeHint().height() <= max(before.height(), 600), (before.height(), win.minimumSizeHint().height())

    # 1. Load a tif without calibration: "done", and the 1 µm assumption is a warning notification
    vol = datasets.synthetic_embryo()
    tifffile.imwrite(tmp_path / "membrane.tif", np.asarray(vol.data[0]))
    load = dock.show_stage("load")
    load.path.value = tmp_path / "membrane.tif"
    load.use_spacing.value = False
    load.load()
    wait_widget(load)
    assert any("assuming 1 µm" in m for m in notes("warning")), notes()
    assert "assuming 1 µm" in load._status.value and "pass spacing" not in load._status.value
    viewer.layers.remove("membrane")
    # the calibrated sample
    load.open_sample()
    wait_widget(load)
    assert [lay.name for lay in viewer.layers] == ["membrane", "nuclei"]

    # 2. mesh: quality in words; a second Make mesh makes a new layer, it does not overwrite
    mesh_w = dock.show_stage("mesh")
    mesh_w.layer.value = viewer.layers["membrane"]
    mesh_w.make_mesh()
    wait_widget(mesh_w)
    assert "closed, genus 0" in mesh_w.quality.value and "1 component(s)" in mesh_w.quality.value
    surf = viewer.layers["membrane surface"]

    # 3. UV: flips and distortion in words; the volumes are hidden so the colours show in 3D
    uv_w = dock.show_stage("uv")
    uv_w.surface.value = surf
    uv_w.method.value = "sphere"
    uv_w.compute()
    wait_widget(uv_w)
    assert "flipped triangles: 0 of" in uv_w.quality.value and "area distortion" in uv_w.quality.value
    assert not viewer.layers["membrane"].visible and not viewer.layers["nuclei"].visible
    dock.show_volumes_button.clicked.emit()
    assert viewer.layers["membrane"].visible and viewer.layers["nuclei"].visible
    # the seam-points button with no surface: a notification, no dead layer
    from napari_tissue_cartography.viewer._uv_widget import UVWidget

    empty = make_napari_viewer()
    lone = UVWidget(empty)
    lone.method.value = "seam from points"
    assert lone.add_points() is None and len(empty.layers) == 0
    assert any("choose the Surface layer" in m for m in notes("error"))

    # 4. project; 2D, default sliders: the canvas with the map differs from the canvas without it
    viewer.dims.ndisplay = 2
    proj_w = dock.show_stage("project")
    proj_w.channels.value = [viewer.layers["membrane"]]
    proj_w.surface.value = surf
    proj_w.offsets.value = "-2, 0, 2"
    proj_w.size.value = 128
    proj_w.texture.value = False
    proj_w.project()
    wait_widget(proj_w)
    pl = viewer.layers["projection membrane"]
    assert viewer.dims.axis_labels[0] == "offset µm"
    zaxis = viewer.dims.ndim - 3

    def shown_vs_hidden(name):
        with_map = _canvas(viewer, qtbot)
        pl.visible = False
        without = _canvas(viewer, qtbot)
        pl.visible = True
        from PIL import Image

        Image.fromarray(with_map.astype(np.uint8)).save(tmp_path / f"{name}.png")
        return np.abs(with_map - without).sum(axis=-1)

    diff = shown_vs_hidden("default")
    assert (diff > 30).sum() > 2000, (diff > 30).sum()
    lo, hi = viewer.dims.range[zaxis][:2]
    viewer.dims.set_point(zaxis, (lo + hi) / 2)  # the volume's Z slider in the middle
    diff = shown_vs_hidden("z_middle")
    assert (diff > 30).sum() > 2000, (diff > 30).sum()
    viewer.dims.set_point(zaxis, lo)
    assert (shown_vs_hidden("z_low") > 30).sum() > 2000

    # 5. save, reopen the projection with the plugin's reader, measure it
    save_w = dock.show_stage("save")
    save_w.surface.value = surf
    save_w.projection.value = pl
    save_w.folder.value = tmp_path / "out"
    save_w.save()
    wait_widget(save_w)
    assert (tmp_path / "out" / "tissue_projection.json").exists()
    opened = viewer.open(str(tmp_path / "out" / "tissue_projection.tif"), plugin="napari-tissue-cartography")
    reopened = projection_of(opened[0])
    assert reopened is not None and reopened.data.shape == (1, 3, 128, 128)
    np.testing.assert_allclose(np.nan_to_num(reopened.data), np.nan_to_num(projection_of(pl).data), atol=1e-5)
    labels = np.zeros((128, 128), np.int32)
    labels[40:60, 40:60] = 1
    labels[70:90, 30:50] = 2
    lab = viewer.add_labels(labels, name="cells", scale=opened[0].scale[-2:], translate=opened[0].translate[-2:])
    meas = dock.show_stage("measure")
    meas.reset_choices()
    meas.labels_box.value = lab
    meas.projection_box.value = opened[0]
    meas.run()
    wait_widget(meas)
    assert meas.results is not None and len(meas.results) == 2 and (meas.results["area_um2"] > 0).all()

    # 6. cancel during "making layers": nothing added, the status says so
    from napari_tissue_cartography.viewer import _steps

    def slow_step(*a, **k):
        yield "projecting"
        yield "making layers"
        time.sleep(1.5)  # layer making; Cancel is pressed now
        return [(np.zeros((4, 4)), dict(name="must not appear"), "image")]

    worker = proj_w._run(slow_step, on_done=proj_w._add, total=2)
    qtbot.waitUntil(lambda: "making layers" in proj_w._status.value, timeout=10_000)
    proj_w.cancel()
    wait_widget(proj_w)
    assert "must not appear" not in viewer.layers
    assert "cancelled" in proj_w._status.value and "cancelling" not in proj_w._status.value
    assert proj_w.project_button.enabled and not proj_w._cancel.enabled
    del worker, _steps

    # 7. quality warnings: a torus (genus 1) warns (notification + status line + words)
    z, y, x = np.mgrid[:24, :48, :48].astype(np.float32)
    ring = (np.hypot(y - 23.5, x - 23.5) - 14) ** 2 + (z - 11.5) ** 2 < 5.5**2
    viewer.add_image(ring.astype(np.float32), name="ring", scale=(1, 1, 1))
    mesh_w = dock.show_stage("mesh")
    mesh_w.reset_choices()
    mesh_w.layer.value = viewer.layers["ring"]
    mesh_w.sigma.value = 0.5
    mesh_w.make_mesh()
    wait_widget(mesh_w)
    assert "genus 1" in mesh_w.quality.value, mesh_w.quality.value
    assert any("genus 1" in m for m in notes("warning")), notes()
    assert "warning:" in mesh_w._status.value and "genus 1" in mesh_w._status.value
