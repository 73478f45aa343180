"""The Time-lapse widget: chain / direct, directions, transfer-only, the movie store, progress,
cancel and resume (napari under Xvfb).

The movie is a sphere that grows (radius 7 + 1.5 t µm) in a linear intensity field; the
reference UV map lies on frame 0 (or the key frame) and is carried to the others.
"""

from __future__ import annotations


import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("zarr")
pytest.importorskip("ome_zarr")

import napari_tissue_cartography as ntc  # noqa: E402
from napari_tissue_cartography.datasets import ellipsoid_mesh  # noqa: E402
from napari_tissue_cartography.errors import Cancelled  # noqa: E402

DOCS_IMAGES = Path(__file__).resolve().parents[2] / "docs" / "images"
T = 3
SHAPE = (26, 28, 30)
CENTER = np.array([13.0, 14.0, 15.0])
SIZE = 24


def radius(t):
    return 7.0 + 1.5 * t


def sphere(t, uv=False):
    m = ellipsoid_mesh(CENTER, (radius(t),) * 3, 12, 24)
    return m if uv else ntc.Mesh(m.vertices, m.faces, name=f"frame {t}")


def volumes():
    zz, yy, xx = np.meshgrid(*[np.arange(n, dtype=np.float32) for n in SHAPE], indexing="ij")
    return np.stack([100 + 2 * zz - yy + 0.5 * xx + 3 * t for t in range(T)]).astype(np.float32)


@pytest.fixture
def scene(make_napari_viewer, tmp_path):
    from napari_tissue_cartography.io import write_obj
    from napari_tissue_cartography.viewer._layers import mesh_to_surface_tuple
    from napari_tissue_cartography.viewer._timelapse_widget import TimelapseWidget

    (tmp_path / "meshes").mkdir()
    for t in range(T):
        write_obj(sphere(t), tmp_path / "meshes" / f"frame_{t}.obj")
    viewer = make_napari_viewer(show=True)
    data, kw, _ = mesh_to_surface_tuple(sphere(0, uv=True), "reference")
    viewer.add_surface(data, **kw)
    viewer.add_image(volumes(), name="movie", scale=(1, 1, 1, 1))
    for t in range(T):
        data, kw, _ = mesh_to_surface_tuple(sphere(t), f"mesh {t}")
        viewer.add_surface(data, **kw)
    w = TimelapseWidget(viewer)
    viewer.window.add_dock_widget(w, name="Time-lapse")
    w.reference.value = viewer.layers["reference"]
    w.mesh_glob.value = str(tmp_path / "meshes" / "*.obj")
    w.volume_layer.value = viewer.layers["movie"]
    w.size.value = SIZE
    w.offsets.value = "-1, 0, 1"
    return viewer, w, tmp_path


def _wait(w, seen=None, timeout=180.0):
    """Wait for the widget's worker, recording what its status line shows meanwhile."""
    import time

    from qtpy.QtWidgets import QApplication

    t0 = time.time()
    while w.worker is not None and time.time() - t0 < timeout:
        QApplication.processEvents()
        if seen is not None and (not seen or seen[-1] != w._status.value):
            seen.append(w._status.value)
        time.sleep(0.005)
    assert w.worker is None


def test_project_into_a_movie_store(scene, wait_widget, errors):
    viewer, w, tmp = scene
    store = tmp / "tl.ome.zarr"
    w.store.value = str(store)
    seen = []
    worker = w.run()
    assert worker is not None
    assert worker.pbar.total == 2 * T + 2  # napari's progress: transfer, projection, start, layers
    _wait(w, seen)
    assert not errors(), errors()
    # progress per phase: every step of the transfer and of the projection, with counts
    msgs = w.messages
    assert [m.split(":")[0] for m in msgs if m.startswith(("transfer", "project"))] == [
        f"transfer {k}/{T}" for k in range(1, T + 1)] + [f"project {k}/{T}" for k in range(1, T + 1)], msgs
    assert "done 3, failed 0, skipped 0" in msgs[-2], msgs
    # ... and reached the status line
    assert any(m.startswith("Time-lapse: transfer") or m.startswith("Time-lapse: project") for m in seen), seen
    assert w._status.value.startswith("Time-lapse: done")
    lay = viewer.layers["timelapse channel 0"]
    assert lay.data.shape == (3, T, 1, SIZE, SIZE) and hasattr(lay.data, "compute")  # read back from the store
    assert lay.metadata["ntc_store"] == str(store)
    # every QC row is in the widget's table
    assert w.qc_view.native.rowCount() == T and w.qc_table["ok"].all()
    assert list(w.qc_table["status"]) == ["done"] * T
    assert "3 frames, 0 flagged" in w.qc_label.value
    for t in range(T):
        p = ntc.read_projection(store, t=t)
        assert np.array_equal(np.asarray(lay.data[:, t, 0]), p.data[0], equal_nan=True)
        r = np.nanmax(np.linalg.norm(p.positions - CENTER[:, None, None], axis=0))
        np.testing.assert_allclose(r, radius(t), rtol=0.03)
    # run again: the store is complete, every frame skipped (resume)
    assert w.run() is not None
    wait_widget(w, 180_000)
    assert list(w.qc_table["status"]) == ["skipped"] * T
    assert any("skipped 3" in m for m in w.messages), w.messages
    from qtpy.QtWidgets import QApplication

    QApplication.processEvents()
    img = w.native.grab().toImage()
    # NTC_DOCS_SCREENSHOTS=1 writes the docs' picture (docs/widgets/timelapse.md)
    out = DOCS_IMAGES if os.environ.get("NTC_DOCS_SCREENSHOTS") == "1" else tmp
    img.save(str(out / "timelapse_widget.png"))
    assert img.width() > 100 and img.height() > 300


def test_direct_forward_from_a_key_frame(scene, wait_widget, errors):
    viewer, w, tmp = scene
    w.mesh_source.value = "Surface layers"
    w.mesh_layers.value = [viewer.layers[f"mesh {t}"] for t in range(T)]
    assert w.mesh_layers.visible and not w.mesh_glob.visible
    w.mode.value = "direct"
    w.direction.value = "forward"
    w.key_frame.value = 1
    # the reference lies on frame 1 here: frame 1's sphere with the UV map
    from napari_tissue_cartography.viewer._layers import mesh_to_surface_tuple

    data, kw, _ = mesh_to_surface_tuple(sphere(1, uv=True), "reference 1")
    viewer.add_surface(data, **kw)
    w.reference.value = viewer.layers["reference 1"]
    w.name.value = "direct"
    assert w.run() is not None
    wait_widget(w, 180_000)
    assert not errors(), errors()
    q = w.qc_table
    assert list(q["frame"]) == [0, 1, 2]
    assert not q["ok"][0] and "not computed (direction=forward)" in q["reason"][0]
    assert q["ok"][1] and q["ok"][2], q["reason"].tolist()
    assert list(q["status"]) == ["failed", "done", "done"]
    assert w.qc_view.native.rowCount() == T and "1 flagged" in w.qc_label.value
    lay = viewer.layers["direct channel 0"]
    assert lay.data.shape == (3, T, 1, SIZE, SIZE)
    assert np.isnan(lay.data[:, 0]).all() and np.isfinite(lay.data[:, 2]).mean() > 0.5


def test_transfer_meshes_only(scene, wait_widget, errors):
    viewer, w, tmp = scene
    w.job.value = "transfer meshes only"
    assert not w.volume_layer.visible and not w.size.visible and not w.store.visible
    w.out_dir.value = str(tmp / "transferred")
    n_images = sum(1 for lay in viewer.layers if type(lay).__name__ == "Image")
    assert w.run() is not None
    wait_widget(w, 180_000)
    assert not errors(), errors()
    assert any(m.startswith("transfer 3/3") for m in w.messages), w.messages
    assert w.qc_table["ok"].all() and w.qc_view.native.rowCount() == T
    for t in range(T):
        lay = viewer.layers[f"timelapse {t}"]
        m = lay.metadata["ntc_mesh"]
        assert m.has_uv and np.allclose(m.vertices, sphere(t).vertices)
        assert lay.visible == (t == 0)
    # the files ntc transfer writes; no volume read, no image layer made
    assert sorted(p.name for p in (tmp / "transferred").iterdir()) == [
        "frame_0_uv.obj", "frame_1_uv.obj", "frame_2_uv.obj", "qc.csv", "qc.svg"]
    assert sum(1 for lay in viewer.layers if type(lay).__name__ == "Image") == n_images
    # the library's own answer: the same meshes
    ref = w.reference.value.metadata["ntc_mesh"]
    lib, _, _ = ntc.batch.transfer_meshes(ref, [sphere(t) for t in range(T)])
    for t in range(T):
        assert np.allclose(viewer.layers[f"timelapse {t}"].metadata["ntc_mesh"].uv, lib[t].uv)


def _store_equal(a, b):
    from napari_tissue_cartography.io import zarr as Z

    sa, sb = Z.open_movie(a), Z.open_movie(b)
    assert np.array_equal(sa.status(), sb.status())
    for nm in ("0", "positions", "normals"):
        assert np.array_equal(sa._group[nm][:], sb._group[nm][:], equal_nan=True), nm
    for t in range(sa.n_frames):
        ma, mb = sa.mesh(t), sb.mesh(t)
        assert np.array_equal(ma.vertices, mb.vertices) and np.array_equal(ma.uv, mb.uv)
        qa, qb = ({k: v for k, v in s._frame_attrs(t)["qc"].items() if "seconds" not in k} for s in (sa, sb))
        assert qa == qb
    assert sa.parameters == sb.parameters


def test_cancel_leaves_a_resumable_store(scene, wait_widget, errors):
    from napari_tissue_cartography.io.zarr import open_movie
    from napari_tissue_cartography.viewer._worker import drain
    from napari_tissue_cartography.viewer._timelapse_widget import timelapse_step

    viewer, w, tmp = scene
    ref = sphere(0, uv=True)
    meshes = str(tmp / "meshes" / "*.obj")
    kw = dict(spacing=(1.0, 1.0, 1.0), size=SIZE, offsets=(-1.0, 0.0, 1.0))
    clean = tmp / "clean.ome.zarr"
    drain(timelapse_step(volumes(), meshes, ref, out=str(clean), **kw))
    # cancel mid-run: after the first frame is in the store
    part = tmp / "part.ome.zarr"

    def after_first():
        return part.exists() and int((open_movie(part).status() == 1).sum()) >= 1

    with pytest.raises(Cancelled, match="resume"):
        drain(timelapse_step(volumes(), meshes, ref, out=str(part), cancel=after_first, **kw))
    assert list(open_movie(part).status()) == [1, 0, 0]
    # the widget: Cancel at once, then Run again with resume ticked
    w.store.value = str(part)
    w.name.value = "resumed"
    assert w.run() is not None
    w.cancel()
    wait_widget(w, 180_000)
    assert "resumed channel 0" not in viewer.layers and w._event.is_set()
    assert w.run_button.enabled and not w._cancel.enabled
    assert w.resume.value
    assert w.run() is not None
    wait_widget(w, 180_000)
    assert not errors(), errors()
    assert "resumed channel 0" in viewer.layers
    assert list(w.qc_table["status"]) == ["skipped", "done", "done"]
    _store_equal(part, clean)


def test_segment_each_frame_reports_the_meshing_phase(scene, wait_widget, errors):
    viewer, w, tmp = scene
    zz, yy, xx = np.meshgrid(*[np.arange(n, dtype=np.float32) for n in SHAPE], indexing="ij")
    d = np.sqrt((zz - CENTER[0]) ** 2 + (yy - CENTER[1]) ** 2 + (xx - CENTER[2]) ** 2)
    balls = np.stack([(d < radius(t)).astype(np.float32) * 100 for t in range(T)])
    viewer.add_image(balls, name="balls", scale=(1, 1, 1, 1))
    w.volume_layer.value = viewer.layers["balls"]
    w.mesh_source.value = "segment each frame"
    assert w.threshold.visible and not w.mesh_glob.visible and not w.mesh_layers.visible
    w.threshold.value = "50"
    w.sigma.value = 1.0
    w.name.value = "segmented"
    worker = w.run()
    assert worker is not None and worker.pbar.total == 3 * T + 2
    wait_widget(w, 300_000)
    assert not errors(), errors()
    phases = [m.split(" ")[0] for m in w.messages if m.startswith(("mesh", "transfer", "project"))]
    assert phases == ["mesh"] * T + ["transfer"] * T + ["project"] * T, w.messages
    # every frame projected; the key frame's analytic reference sits ~0.15 µm off the segmented
    # surface, above the strict QC limit: flagged (with its reason), its neighbours pass
    q = w.qc_table
    assert list(q["status"]) == ["done"] * T
    assert q["ok"][1] and q["ok"][2], q["reason"].tolist()
    assert q["ok"][0] or "mean distance" in q["reason"][0]
    lay = viewer.layers["segmented channel 0"]
    assert lay.data.shape == (3, T, 1, SIZE, SIZE)
    from napari_tissue_cartography.viewer._layers import FRAMES_KEY

    for t in range(T):  # each frame's own surface: the ball's radius
        p = lay.metadata[FRAMES_KEY][t]
        r = np.nanmedian(np.linalg.norm(p.positions - CENTER[:, None, None], axis=0))
        np.testing.assert_allclose(r, radius(t), atol=0.6)
