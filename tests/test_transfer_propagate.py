"""Propagation through a movie (transfer/propagate.py), synthetic and the btc midgut time-lapse."""

from __future__ import annotations

import numpy as np
import pytest
import threading
import warnings

from _transfer_cases import *  # noqa: F401,F403 -- the shared surfaces and fixtures
from _transfer_cases import _movie, _read, _rot  # noqa: F401
from _transfer_cases import old_distortion, old_inverted_faces, old_mean_edge, old_rotvec, old_similarity  # noqa: F401
from _transfer_cases import folded, old_uniform_laplacian  # noqa: F401
from napari_tissue_cartography import transfer as T
from napari_tissue_cartography.errors import ComputationError, InputError
from napari_tissue_cartography.types import Mesh

# ----------------------------------------------------------------------------------------
# propagation
# ----------------------------------------------------------------------------------------
def test_propagate_both_directions():
    frames, maps = _movie(5)
    key = 2
    ref0 = uv_sphere_ref(24, 48)
    ref = ref0.copy(vertices=maps[key](ref0.vertices))
    calls = []
    meshes, tab = T.propagate_uv(ref, key, frames, progress=lambda d, t, r: calls.append((d, t, r["frame"])))
    assert meshes[key] is ref
    assert [c[2] for c in calls] == [2, 3, 4, 1, 0] and calls[-1][:2] == (5, 5)
    assert list(tab["frame"]) == [0, 1, 2, 3, 4]
    assert tab["ok"].all(), tab["reason"].tolist()
    assert list(tab["source_frame"]) == [1, 2, 2, 2, 3]
    for i, m in enumerate(meshes):
        assert np.array_equal(m.faces, ref.faces) and np.array_equal(m.uv, ref.uv)
        err = np.linalg.norm(m.vertices - maps[i](ref0.vertices), axis=1)
        assert err.mean() < 0.15, (i, err.mean())
        if i != key:  # (the reference is the analytic surface, not the frame's polygons)
            assert surf_dist(m, frames[i]).max() < 1e-6


def test_propagate_reports_failed_frames_and_cancel():
    frames, maps = _movie(5)
    ref0 = uv_sphere_ref(24, 48)
    ref = ref0.copy(vertices=maps[0](ref0.vertices))
    bad = list(frames)
    bad[2] = Mesh(np.zeros((0, 3)), np.zeros((0, 3), int))  # an empty frame
    thin, _, _ = tube(24, 40, radius=2.0, length=200.0)
    bad[3] = thin  # a frame that does not overlap
    with pytest.warns(RuntimeWarning, match="frame 2 failed"):
        meshes, tab = T.propagate_uv(ref, 0, bad, direction="forward")
    assert meshes[2] is None and meshes[3] is None
    assert not tab.loc[2, "ok"] and "empty" in tab.loc[2, "reason"]
    assert not tab.loc[3, "ok"] and "do not overlap" in tab.loc[3, "reason"]
    # frame 4 is reached from the last good frame (1), and is fine
    assert tab.loc[4, "ok"] and tab.loc[4, "source_frame"] == 1
    err = np.linalg.norm(meshes[4].vertices - maps[4](ref0.vertices), axis=1)
    assert err.mean() < 0.3
    # direction: frames not visited are reported
    _, tab2 = T.propagate_uv(ref, 0, frames[:2], direction="backward")
    assert not tab2.loc[1, "ok"] and "not computed" in tab2.loc[1, "reason"]
    # cancel after the first frame
    ev = threading.Event()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        m3, tab3 = T.propagate_uv(ref, 0, frames, progress=lambda d, t, r: ev.set() if d == 2 else None, cancel=ev)
    assert list(tab3["ok"]) == [True, True, False, False, False]
    assert (tab3["reason"][2:] == "cancelled").all() and m3[2] is None
    with pytest.raises(InputError, match="key_frame_index"):
        T.propagate_uv(ref, 7, frames)
    with pytest.raises(InputError, match="empty"):
        T.propagate_uv(ref, 0, [])
    with pytest.raises(InputError, match="frames\\[1\\]"):
        T.propagate_uv(ref, 0, [frames[0], "mesh.obj"])


# ----------------------------------------------------------------------------------------
# real data: the btc midgut time-lapse
# ----------------------------------------------------------------------------------------

def test_midgut_movie(shared_data):
    d = shared_data / "midgut"
    ref = _read(d / "initial_uv.obj")
    assert ref.has_uv
    frames = [_read(d / "meshes" / f"mesh_{i:02d}.obj") for i in range(1, 11)]
    meshes, tab = T.propagate_uv(ref, 0, frames, "shrinkwrap")
    assert len(meshes) == 10 and tab["ok"].all(), tab["reason"].tolist()
    for i, m in enumerate(meshes):
        assert np.array_equal(m.faces, ref.faces)
        assert np.array_equal(m.uv, ref.uv) and np.array_equal(m.uv_faces, ref.uv_faces)
    # every frame within 0.2 µm mean and 1.5 µm max of its target, in both directions
    assert (tab["mean_distance"] <= 0.2).all() and (tab["mean_distance_back"] <= 0.2).all()
    assert (tab["max_distance"] <= 1.5).all() and (tab["hausdorff"] <= 1.5).all(), tab["hausdorff"].tolist()
    assert (tab["inverted"] == 0).all() and not tab["mirror"].any()
    # the map is carried smoothly: little angle distortion accumulates over the movie
    assert tab["conformal_p99"].max() < 3.0
    # independent check of the distances against libigl directly, last frame
    import igl

    d2, _, _ = igl.point_mesh_squared_distance(meshes[-1].vertices, frames[-1].vertices, frames[-1].faces)
    assert np.sqrt(d2).max() <= 1.5 and np.sqrt(d2).mean() <= 0.2


def test_midgut_mirror_refused(shared_data):
    d = shared_data / "midgut"
    ref = _read(d / "initial_uv.obj")
    f = _read(d / "meshes" / "mesh_05.obj")
    flipped = Mesh(f.vertices * [1, -1, 1], f.faces)  # Y axis reversed: a mirror image
    with pytest.raises(InputError, match="mirror image"):
        T.transfer_uv(ref, flipped)
    res = T.rigid_align(ref, f)  # the true frame: no suspicion, a proper rotation near identity
    assert not res.mirror_suspected and res.mirror_distance is None
    assert np.linalg.det(res.rotation) > 0 and np.abs(res.rotation - np.eye(3)).max() < 0.1




# ----------------------------------------------------------------------------------------
# error handling per frame
# ----------------------------------------------------------------------------------------
def test_propagate_expected_errors_become_rows_bugs_are_raised(monkeypatch, caplog):
    import logging

    from napari_tissue_cartography.errors import Cancelled
    from napari_tissue_cartography.transfer import propagate as P

    frames, maps = _movie(3)
    ref0 = uv_sphere_ref(24, 48)
    ref = ref0.copy(vertices=maps[0](ref0.vertices))
    real = P._transfer

    def solver_fails(src, tgt, opts):
        if tgt is frames[1]:
            raise ComputationError("conformal transfer: the sphere Möbius fit failed (test)")
        return real(src, tgt, opts)

    monkeypatch.setattr(P, "_transfer", solver_fails)
    with pytest.warns(RuntimeWarning, match="frame 1 failed"):
        meshes, tab = T.propagate_uv(ref, 0, frames, direction="forward")
    assert meshes[1] is None and "ComputationError" in tab.loc[1, "reason"]
    assert tab.loc[2, "ok"] and tab.loc[2, "source_frame"] == 0

    def bug(src, tgt, opts):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(P, "_transfer", bug)
    with caplog.at_level(logging.ERROR, logger=P.__name__), pytest.raises(ZeroDivisionError):
        T.propagate_uv(ref, 0, frames)
    assert any("unexpected error on frame 1" in r.getMessage() and r.exc_info for r in caplog.records)

    def cancelled(src, tgt, opts):
        raise Cancelled("stop")

    monkeypatch.setattr(P, "_transfer", cancelled)
    with pytest.raises(Cancelled):
        T.propagate_uv(ref, 0, frames)
