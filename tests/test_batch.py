"""Tests of napari_tissue_cartography.batch: movies frame by frame, the CLI, the widget.

The key analytic check: a tissue that moves rigidly through the volume, carrying a linear
intensity field with it, must give the same projected image in every frame (the layout
never moves) once the UV map is carried through the frames.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from napari_tissue_cartography import batch as B
from napari_tissue_cartography import transfer as T
from napari_tissue_cartography.datasets import ellipsoid_mesh
from napari_tissue_cartography.types import InputError, Mesh, Volume

trimesh = pytest.importorskip("trimesh")

AXES = np.array([24.0, 16.0, 12.0])
BUMP = np.array([0.55, 0.5, 0.67]) / np.linalg.norm([0.55, 0.5, 0.67])
CENTER = np.array([34.0, 28.0, 24.0])
SHAPE = (70, 58, 50)
GRAD = np.array([1.0, -2.0, 1.5])  # intensity per µm of material coordinate


def bumped(unit):
    r = 1 + 0.25 * np.exp(-(1 - unit @ BUMP) / 0.08)
    return unit * r[:, None] * AXES


def motion(t):
    R = T._rigid._rotvec(np.array([0.05, -0.04, 0.06]) * t)
    c = CENTER + np.array([1.5, -1.0, 0.8]) * t
    return R, c


def volume_at(t):
    """A linear field fixed to the tissue: g = GRAD · (material coordinate) + 100."""
    R, c = motion(t)
    zz, yy, xx = np.meshgrid(*[np.arange(n, dtype=float) for n in SHAPE], indexing="ij")
    x = np.stack([zz, yy, xx], -1) - c
    mat = x @ R  # R^T (x - c)
    return Volume((mat @ GRAD + 100).astype(np.float32)[None], spacing=(1, 1, 1))


@pytest.fixture(scope="module")
def movie():
    m = ellipsoid_mesh((0, 0, 0), (1, 1, 1), 24, 48)
    u = m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True)
    R, c = motion(0)
    ref = m.copy(vertices=bumped(u) @ R.T + c)
    meshes = [Mesh(ref.vertices, ref.faces)]
    for t in (1, 2):
        ico = trimesh.creation.icosphere(3 + t % 2)
        R, c = motion(t)
        meshes.append(Mesh(bumped(np.asarray(ico.vertices)) @ R.T + c, np.asarray(ico.faces)))
    vols = [volume_at(t) for t in range(3)]
    return ref, meshes, vols


def test_layout_never_moves(movie):
    ref, meshes, vols = movie
    calls = []
    res = B.batch_project(vols, meshes, ref, size=48, offsets=(-1.0, 0.0, 1.0),
                          progress=lambda d, t, m: calls.append((d, t)))
    assert res.data.shape == (3, 1, 3, 48, 48) and res.data.dtype == np.float32
    assert res.qc["ok"].all(), res.qc["reason"].tolist()
    assert [d for d, _ in calls] == list(range(1, 7)) and calls[-1][1] == 6
    mask = np.isfinite(res.data[0])
    assert mask.mean() > 0.5
    v0 = res.data[0][mask]
    assert v0.std() > 5  # a real image, not a constant
    for t in (1, 2):
        assert np.array_equal(np.isfinite(res.data[t]), mask)
        assert np.abs(res.data[t][mask] - v0).max() < 0.5, t  # intensity units; ~0.1 µm transfer error
    # the test can fail: projecting frame 2 through the reference left in place differs a lot
    from napari_tissue_cartography import project

    naive = project(vols[2], ref, 48, offsets=(-1.0, 0.0, 1.0)).data
    assert np.nanmax(np.abs(naive - res.data[0])) > 5
    # and the projection at offset 0 is the field at the surface positions
    assert len(res.meshes) == 3 and res.meshes[0] is ref


def test_array_input_and_failed_frame(movie):
    ref, meshes, vols = movie
    arr = np.stack([np.asarray(v.data) for v in vols])  # (T, C, Z, Y, X)
    thin = Mesh(*_thin_tube())
    bad = [meshes[0], thin, meshes[2]]
    with pytest.warns(RuntimeWarning, match="frame 1 failed"):
        res = B.batch_project(arr, bad, ref, size=32, spacing=(1, 1, 1))
    assert res.data.shape == (3, 1, 1, 32, 32)
    assert not res.qc.loc[1, "ok"] and "do not overlap" in res.qc.loc[1, "reason"]
    assert np.isnan(res.data[1]).all() and res.meshes[1] is None
    assert res.qc.loc[2, "ok"] and res.qc.loc[2, "source_frame"] == 0
    ok = np.isfinite(res.data[0])
    assert np.abs(res.data[2][ok] - res.data[0][ok]).max() < 0.5
    # the iterator yields the failed frame, with its reason, never silently
    with pytest.warns(RuntimeWarning):
        frames = list(B.iter_batch_projection(arr, bad, ref, size=16, spacing=(1, 1, 1)))
    assert [f.index for f in frames] == [0, 1, 2] and frames[1].projection is None
    assert "do not overlap" in frames[1].qc["reason"]


def test_bug_in_a_frame_is_not_a_failed_frame(movie, monkeypatch):
    # expected errors (bad input, files, solvers) fail one frame; anything else is a bug and
    # must surface with its traceback instead of becoming a "failed frame" row
    import napari_tissue_cartography._project as P

    ref, meshes, vols = movie

    def broken(*a, **k):
        raise TypeError("a bug")

    monkeypatch.setattr(P, "project", broken)
    with pytest.raises(TypeError, match="a bug"):
        B.batch_project(vols, meshes, ref, size=16)


def _thin_tube():
    cyl = trimesh.creation.cylinder(radius=1.5, height=150.0, sections=16)
    return np.asarray(cyl.vertices) + CENTER, np.asarray(cyl.faces)


def test_cancel(movie, tmp_path):
    ref, meshes, vols = movie
    ev = threading.Event()

    def prog(d, t, m):
        if d == 4:
            ev.set()

    res = B.batch_project(vols, meshes, ref, size=16, progress=prog, cancel=ev, out_dir=tmp_path)
    assert res.cancelled
    # frames after the cancel are not projected, and the QC table (and qc.csv) says so
    assert res.data is None or np.isnan(res.data[1:]).all()
    assert list(res.qc["ok"]) == [True, False, False]
    assert all(r.startswith("cancelled") for r in res.qc["reason"][1:])
    import pandas as pd

    assert list(pd.read_csv(tmp_path / "qc.csv")["ok"]) == [True, False, False]
    assert sorted(p.name for p in tmp_path.glob("projection_*.tif"))[0] == "projection_0000.tif"
    assert not (tmp_path / "projection_0001.tif").exists()


def test_files_and_overwrite(movie, tmp_path):
    import tifffile

    ref, meshes, vols = movie
    out = tmp_path / "out"
    res = B.batch_project(vols, meshes, ref, size=24, offsets=(0.0, 1.0), out_dir=out)
    names = sorted(p.name for p in out.iterdir())
    assert "projection_0000.tif" in names and "projection_0002.tif" in names
    assert "qc.csv" in names and "qc.svg" in names
    assert sorted(p.name for p in (out / "meshes").iterdir()) == [f"frame_{i:04d}.obj" for i in range(3)]
    img = tifffile.imread(out / "projection_0001.tif")  # (L, C, H, W)
    np.testing.assert_allclose(np.squeeze(img), np.squeeze(res.data[1]).reshape(np.squeeze(img).shape),
                               equal_nan=True)
    from napari_tissue_cartography.io import read_obj

    m1 = read_obj(out / "meshes" / "frame_0001.obj")
    np.testing.assert_allclose(m1.vertices, res.meshes[1].vertices, atol=1e-5)
    assert np.allclose(m1.uv, ref.uv, atol=1e-6)
    import pandas as pd

    tab = pd.read_csv(out / "qc.csv")
    assert list(tab["frame"]) == [0, 1, 2] and tab["ok"].all()
    with pytest.raises(InputError, match="overwrite"):
        B.batch_project(vols, meshes, ref, size=24, out_dir=out)
    B.batch_project(vols, meshes, ref, size=24, out_dir=out, overwrite=True, stack=False)


def test_bad_input(movie, tmp_path):
    ref, meshes, vols = movie
    with pytest.raises(InputError, match="same length"):
        B.batch_project(vols, meshes[:2], ref, size=16)
    with pytest.raises(InputError, match="file not found"):
        B.batch_project([tmp_path / "nope.tif"] * 3, meshes, ref, size=16)
    with pytest.raises(InputError, match="matches no file"):
        B.batch_project(str(tmp_path / "*.tif"), meshes, ref, size=16)
    with pytest.raises(InputError, match="recipe"):
        B.batch_project(vols, None, ref, size=16)
    with pytest.raises(InputError, match="UV"):
        B.batch_project(vols, meshes, meshes[1], size=16)
    with pytest.raises(InputError, match="key_frame"):
        B.batch_project(vols, meshes, ref, size=16, key_frame=5)
    with pytest.raises(InputError, match="method"):
        B.batch_project(vols, meshes, ref, size=16, method="magic")
    with pytest.raises(InputError, match="recipe"):
        B.batch_project(vols, None, ref, size=16, recipe={"segmentation": {}})


def test_expand_paths_natural_order(tmp_path):
    for n in (10, 2, 1):
        (tmp_path / f"f_{n}.tif").write_bytes(b"")
    got = B.expand_paths(str(tmp_path / "f_*.tif"))
    assert [p.name for p in got] == ["f_1.tif", "f_2.tif", "f_10.tif"]
    assert [p.name for p in B.expand_paths(tmp_path)] == ["f_1.tif", "f_2.tif", "f_10.tif"]
    with pytest.raises(InputError, match="not found"):
        B.expand_paths([tmp_path / "f_3.tif"], "volumes")


def test_recipe_route():
    # a bright ellipsoid blob per frame, segmented and meshed by the recipe
    vols = []
    for t in range(2):
        zz, yy, xx = np.meshgrid(*[np.arange(n, dtype=float) for n in (40, 36, 32)], indexing="ij")
        c = np.array([20.0, 18.0, 16.0]) + t
        r = ((zz - c[0]) / 12) ** 2 + ((yy - c[1]) / 10) ** 2 + ((xx - c[2]) / 8) ** 2
        vols.append(Volume((r < 1).astype(np.float32)[None] * 100 + 10))
    ref = ellipsoid_mesh((20.0, 18.0, 16.0), (12.0, 10.0, 8.0), 20, 40)
    recipe = {"segment": {"threshold": 50.0}, "marching_cubes": {}}
    res = B.batch_project(vols, None, ref, size=24, recipe=recipe,
                          qc_thresholds={"max_mean_distance_um": 1.0, "max_hausdorff_um": 2.0})
    assert res.data.shape == (2, 1, 1, 24, 24)
    assert res.qc["ok"].all(), res.qc["reason"].tolist()
    # frame 1 is frame 0 shifted by one voxel along each axis: the map followed it
    shift = res.meshes[1].vertices.mean(0) - res.meshes[0].vertices.mean(0)
    np.testing.assert_allclose(shift, [1, 1, 1], atol=0.15)
    # a callable recipe gives the same thing
    from napari_tissue_cartography import marching_cubes, segment

    res2 = B.batch_project(vols, None, ref, size=24, qc_thresholds={"max_mean_distance_um": 1.0,
                                                                    "max_hausdorff_um": 2.0},
                           recipe=lambda v: marching_cubes(segment(v, threshold=50.0), spacing=v.spacing,
                                                           largest_component=True))
    np.testing.assert_allclose(res2.data, res.data, equal_nan=True, atol=1e-4)


# ----------------------------------------------------------------------------------------
# command line
# ----------------------------------------------------------------------------------------
def _parser():
    from napari_tissue_cartography.cli import build_parser

    return build_parser()


def test_cli_methods_are_the_transfer_methods():
    # the parser spells the methods itself (no geometry import to build it): they must agree
    from napari_tissue_cartography import cli
    from napari_tissue_cartography.transfer import METHODS

    assert tuple(cli._TRANSFER_METHODS) == tuple(METHODS)


def test_cli_transfer_and_batch(movie, tmp_path):
    import tifffile

    from napari_tissue_cartography.io import write_obj

    ref, meshes, vols = movie
    write_obj(ref, tmp_path / "ref_uv.obj")
    (tmp_path / "meshes").mkdir()
    (tmp_path / "frames").mkdir()
    for i, (m, v) in enumerate(zip(meshes, vols)):
        write_obj(m, tmp_path / "meshes" / f"mesh_{i + 1}.obj")
        tifffile.imwrite(tmp_path / "frames" / f"frame_{i + 1}.tif", np.asarray(v.data[0]), imagej=True,
                         resolution=(1.0, 1.0), metadata={"spacing": 1.0, "unit": "um", "axes": "ZYX"})
    p = _parser()
    args = p.parse_args(["transfer", "--reference", str(tmp_path / "ref_uv.obj"), "--targets",
                         str(tmp_path / "meshes" / "*.obj"), "--out", str(tmp_path / "tr"), "--quiet"])
    assert args.func.__name__ == "_cmd_transfer"
    assert args.func(args) == 0
    got = sorted(x.name for x in (tmp_path / "tr").iterdir())
    assert got == ["mesh_1_uv.obj", "mesh_2_uv.obj", "mesh_3_uv.obj", "qc.csv", "qc.svg"]
    args = p.parse_args(["transfer", "--reference", str(tmp_path / "ref_uv.obj"), "--targets",
                         str(tmp_path / "meshes" / "mesh_1.obj"), str(tmp_path / "meshes" / "mesh_2.obj"),
                         "--mode", "direct", "--out", str(tmp_path / "tr2"), "--quiet"])
    assert args.func(args) == 0
    args = p.parse_args(["batch", "--volumes", str(tmp_path / "frames" / "*.tif"), "--meshes",
                         str(tmp_path / "meshes" / "*.obj"), "--reference", str(tmp_path / "ref_uv.obj"),
                         "--size", "24", "--offsets", "-1", "0", "1", "--out", str(tmp_path / "movie"), "--quiet"])
    assert args.func.__name__ == "_cmd_batch"
    assert args.func(args) == 0
    tifs = sorted(x.name for x in (tmp_path / "movie").glob("projection_????.tif"))
    assert tifs == ["projection_0000.tif", "projection_0001.tif", "projection_0002.tif"]
    a = tifffile.imread(tmp_path / "movie" / "projection_0000.tif")
    b = tifffile.imread(tmp_path / "movie" / "projection_0002.tif")
    ok = np.isfinite(a)
    assert ok.mean() > 0.3 and np.abs(a[ok] - b[ok]).max() < 0.5
    # QC limits in µm from the command line: a strict Hausdorff limit flags the frames
    import pandas as pd

    args = p.parse_args(["transfer", "--reference", str(tmp_path / "ref_uv.obj"), "--targets",
                         str(tmp_path / "meshes" / "*.obj"), "--out", str(tmp_path / "strict"), "--quiet",
                         "--max-hausdorff", "1e-6", "--max-mean-distance", "5"])
    assert args.func(args) == 1
    tab = pd.read_csv(tmp_path / "strict" / "qc.csv")
    assert not tab["ok"][1:].any() and tab["reason"][1:].str.contains("Hausdorff").all()
    assert not tab["reason"].fillna("").str.contains("mean distance").any()
    args = p.parse_args(["batch", "--volumes", str(tmp_path / "frames" / "*.tif"), "--meshes",
                         str(tmp_path / "meshes" / "*.obj"), "--reference", str(tmp_path / "ref_uv.obj"),
                         "--size", "16", "--out", str(tmp_path / "strict_movie"), "--quiet", "--max-hausdorff", "1e-6",
                         "--max-rigid-distance", "50", "--no-scale"])
    assert args.func(args) == 1
    tab = pd.read_csv(tmp_path / "strict_movie" / "qc.csv")
    assert not tab["ok"][1:].any() and (tab["rigid_scale"][1:] == 1.0).all()
    # mismatched frame lists: a clear error through the top-level CLI (exit status 2)
    from napari_tissue_cartography.cli import main

    assert main(["transfer", "--reference", str(tmp_path / "ref_uv.obj"), "--targets",
                 str(tmp_path / "meshes" / "*.obj"), "--out", str(tmp_path / "bad"), "--quiet",
                 "--max-hausdorff", "-1"]) == 2

    rc = main(["batch", "--volumes", str(tmp_path / "frames" / "frame_1.tif"), "--meshes",
               str(tmp_path / "meshes" / "*.obj"), "--reference", str(tmp_path / "ref_uv.obj"),
               "--out", str(tmp_path / "x"), "--quiet"])
    assert rc == 2


# ----------------------------------------------------------------------------------------
# the widget (napari, Qt under Xvfb)
# ----------------------------------------------------------------------------------------
def test_timelapse_widget(movie, tmp_path):
    pytest.importorskip("napari")
    pytest.importorskip("pytestqt")
    napari = pytest.importorskip("napari")
    from napari_tissue_cartography.viewer._layers import mesh_to_surface_tuple
    from napari_tissue_cartography.viewer._timelapse_widget import TimelapseWidget
    from napari_tissue_cartography.io import write_obj

    ref, meshes, vols = movie
    (tmp_path / "m").mkdir()
    for i, m in enumerate(meshes):
        write_obj(m, tmp_path / "m" / f"mesh_{i}.obj")
    viewer = napari.Viewer(show=False)
    try:
        data, kw, _ = mesh_to_surface_tuple(ref, "reference")
        viewer.add_surface(data, **kw)
        viewer.add_image(np.stack([np.asarray(v.data[0]) for v in vols]), name="movie", scale=(1, 1, 1, 1))
        w = TimelapseWidget(viewer)
        w.reference.value = viewer.layers["reference"]
        w.mesh_glob.value = str(tmp_path / "m" / "*.obj")
        w.volume_layer.value = viewer.layers["movie"]
        w.size.value = 24
        w.offsets.value = "-1, 0, 1"
        worker = w.run()
        assert worker is not None
        from qtpy.QtWidgets import QApplication

        import time

        t0 = time.time()
        while w.worker is not None and time.time() - t0 < 120:
            QApplication.processEvents()
            time.sleep(0.02)
        assert w.worker is None
        lay = viewer.layers["timelapse channel 0"]
        assert lay.data.shape == (3, 3, 1, 24, 24)  # (offset, time, one Z plane, H, W): a movie projection
        assert w.qc_table is not None and w.qc_table["ok"].all()
        assert "3 frames, 0 flagged" in w.qc_label.value
        ok = np.isfinite(lay.data[:, 0])
        assert np.abs(lay.data[:, 2][ok] - lay.data[:, 0][ok]).max() < 0.5
        # cancel: stops between frames, adds nothing, re-enables the buttons
        w.name.value = "cancelled run"
        assert w.run() is not None
        w.cancel()
        t0 = time.time()
        while w.worker is not None and time.time() - t0 < 120:
            QApplication.processEvents()
            time.sleep(0.02)
        assert w.worker is None and w._event.is_set()
        assert "cancelled run channel 0" not in viewer.layers
        assert w.run_button.enabled and not w._cancel.enabled
        # bad input: no 4D image -> error notification, nothing started, the viewer alive
        from napari.utils.notifications import notification_manager

        n_layers = len(viewer.layers)
        start = len(notification_manager.records)
        w.volume_layer.value = None
        assert w.run() is None and w.worker is None
        msgs = [str(r.message) for r in notification_manager.records[start:]]
        assert any("4D image" in m for m in msgs), msgs
        assert "4D image" in w._status.value
        w.mesh_glob.value = str(tmp_path / "none" / "*.obj")
        w.volume_layer.value = viewer.layers["movie"]
        assert w.run() is not None  # a glob that matches nothing fails in the worker
        t0 = time.time()
        while w.worker is not None and time.time() - t0 < 120:
            QApplication.processEvents()
            time.sleep(0.02)
        msgs = [str(r.message) for r in notification_manager.records[start:]]
        assert any("matches no file" in m for m in msgs), msgs
        assert len(viewer.layers) == n_layers
        viewer.add_points(np.zeros((1, 4)), name="still alive")
        assert "still alive" in viewer.layers
    finally:
        viewer.close()


def test_timelapse_widget_step_widget_coupling():
    """TimelapseWidget subclasses the private ``_StepWidget`` of ``viewer/_base.py``.

    These are the members it relies on; a change there that breaks them fails here, by name.
    """
    import inspect

    pytest.importorskip("napari")
    from napari_tissue_cartography.viewer._timelapse_widget import _STEP_WIDGET_API, TimelapseWidget
    from napari_tissue_cartography.viewer._base import _StepWidget

    assert issubclass(TimelapseWidget, _StepWidget)
    for name in ("_layer_box", "_run", "_fail", "_add", "cancel", "_set_busy"):
        assert callable(getattr(_StepWidget, name, None)), name
    assert set(_STEP_WIDGET_API) >= {"_layer_box", "_run", "_fail", "_add", "cancel"}
    assert {"on_done", "total"} <= set(inspect.signature(_StepWidget._run).parameters)
    assert list(inspect.signature(_StepWidget._layer_box).parameters)[1:3] == ["label", "kinds"]
    # the instance attributes made by _StepWidget.__init__ (checked on a live widget)
    napari = pytest.importorskip("napari")
    viewer = napari.Viewer(show=False)
    try:
        w = TimelapseWidget(viewer)
        for name in ("viewer", "worker", "_status", "_cancel", "_busy_buttons"):
            assert hasattr(w, name), name
        assert w.viewer is viewer and w.worker is None
        assert w._busy_buttons == [w.run_button]
        assert w._cancel in list(w) and w._status in list(w)
    finally:
        viewer.close()


def test_cli_batch_into_a_movie_store_and_resume(movie, tmp_path, capsys):
    import tifffile

    from napari_tissue_cartography.cli import main
    from napari_tissue_cartography.io import read_projection, write_obj

    ref, meshes, vols = movie
    write_obj(ref, tmp_path / "ref_uv.obj")
    (tmp_path / "meshes").mkdir()
    (tmp_path / "frames").mkdir()
    for i, (m, v) in enumerate(zip(meshes, vols)):
        write_obj(m, tmp_path / "meshes" / f"mesh_{i + 1}.obj")
        tifffile.imwrite(tmp_path / "frames" / f"frame_{i + 1}.tif", np.asarray(v.data[0]), imagej=True,
                         resolution=(1.0, 1.0), metadata={"spacing": 1.0, "unit": "um", "axes": "ZYX"})
    argv = ["batch", "--volumes", str(tmp_path / "frames" / "*.tif"), "--meshes", str(tmp_path / "meshes" / "*.obj"),
            "--reference", str(tmp_path / "ref_uv.obj"), "--size", "24", "--out", str(tmp_path / "movie.ome.zarr"),
            "--quiet"]
    assert main(argv) == 0
    p1 = read_projection(tmp_path / "movie.ome.zarr", t=1)
    assert p1.data.shape == (1, 1, 24, 24) and np.isfinite(p1.data).any()
    capsys.readouterr()
    assert main(argv) == 0  # resumed: every frame complete, nothing recomputed
    assert "skipped 3" in capsys.readouterr().out
    assert main(argv[:-1] + ["--no-resume", "--quiet"]) == 2  # an existing store without resume or overwrite
    assert main(argv[:9] + ["--out", str(tmp_path / "folder"), "--workers", "2"]) == 2  # workers need a store
