"""Tests of uv._seams (several seams) and of the disk solvers x boundaries (uv._disk).

Conformal (angle) distortion of a face is the ratio σ1/σ2 of the singular values of the
Jacobian of the affine map from the 3D triangle (in its own plane) to its UV triangle
(``_geometry.map_distortion``, reported by ``uv_quality`` as ``conformal_*``): 1 for a face
whose angles are kept.
"""

from __future__ import annotations

import numpy as np
import pytest

from napari_tissue_cartography import uv as U
from napari_tissue_cartography.mesh import boundary_loops
from napari_tissue_cartography.pipeline import UV_BOUNDARIES, UV_SOLVERS, uv_map
from napari_tissue_cartography.types import InputError
from _uv_meshes import flat_disk, hemisphere, plane_grid, three_fingers, torus

COMBOS = [(m, b) for m in U.DISK_METHODS for b in U.DISK_BOUNDARIES if not (m == "harmonic" and b == "free")]


@pytest.fixture(scope="module")
def fingers():
    return three_fingers()


def test_three_protrusions_unwrap_flip_free_and_conformal(fingers):
    m, tips = fingers
    # the surface: closed genus 0, the tips are its three farthest points from the centre
    assert len(boundary_loops(m.faces)) == 0
    far = np.argsort(np.linalg.norm(m.vertices, axis=1))[-1]
    assert np.min(np.linalg.norm(tips - m.vertices[far], axis=1)) < 1.0
    # seam 1 through tips 0 and 1; seam 2 from tip 2 towards the top of the body (joined to seam 1)
    seams = [tips[:2], [tips[2], [20.0, 0.0, 0.0]]]
    paths = U.seam_paths(m, seams)
    assert len(paths) == 2
    assert np.intersect1d(paths[0], paths[1]).size >= 1  # joined: one tree
    tip_v = U.closest_vertices(m, tips)
    assert {tip_v[0], tip_v[1]} == {paths[0][0], paths[0][-1]} and tip_v[2] in (paths[1][0], paths[1][-1])
    cut, n2o = U.cut_along_paths(m, paths)
    assert len(boundary_loops(cut.faces)) == 1 and np.array_equal(n2o[cut.faces], m.faces)
    res = {}
    for method in ("lscm", "arap", "slim"):
        out = U.uv_from_seams(m, paths, method=method, boundary="free")
        q = U.uv_quality(out)
        res[method] = q
        assert np.array_equal(out.faces, m.faces) and np.array_equal(out.vertices, m.vertices)
        assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0, method
        assert q["n_charts"] == 1 and q["n_uv_boundary_loops"] == 1, method
        # measured: LSCM p95 1.056, SLIM 1.175, ARAP 1.197 (deterministic; ARAP given a hair of slack)
        assert q["conformal_p95"] <= (1.21 if method == "arap" else 1.2), (method, q["conformal_p95"])
    assert res["lscm"]["conformal_p95"] < 1.1
    # SLIM and ARAP trade angles for areas
    assert res["slim"]["area_log_abs_mean"] < 0.5 * res["lscm"]["area_log_abs_mean"]
    # a fixed circle boundary forces the seams' shape: far more angle distortion, still flip-free
    qc = U.uv_quality(U.uv_from_seams(m, paths, method="harmonic", boundary="circle"))
    assert qc["n_flipped"] == 0 and qc["conformal_p95"] > 2.0


def test_seam_uv_edges_are_both_sides_of_each_seam(fingers):
    m, tips = fingers
    paths = U.seam_paths(m, [tips[:2], [tips[2], [20.0, 0.0, 0.0]]])
    out = U.uv_from_seams(m, paths, method="lscm")
    segs = U.seam_uv_edges(out, paths)
    for p, s in zip(paths, segs):
        n_edges = len(np.unique(np.sort(np.stack([p[:-1], p[1:]], 1), axis=1), axis=0))
        assert s.shape == (2 * n_edges, 2, 2)  # one UV segment per side
    # every UV boundary edge of the map is a seam side (the surface itself is closed)
    n_bnd = len(np.concatenate(boundary_loops(out.uv_faces)))
    n_seam = len(np.unique(np.sort(np.concatenate([s.reshape(-1, 4) for s in segs]).reshape(-1, 2, 2), axis=1)
                           .reshape(-1, 4), axis=0))
    assert n_seam == n_bnd


@pytest.mark.parametrize("method,boundary", COMBOS)
def test_every_solver_and_boundary_on_flat_and_curved(method, boundary):
    # a flat surface keeps its shape where the boundary lets it: distortion 1
    m = flat_disk() if boundary != "square" else plane_grid(nx=8, ny=8)
    q = U.uv_quality(U.uv_disk(m, method=method, boundary=boundary))
    assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0
    # circle: the disk's boundary vertices are on a circle already; square: the grid's four
    # corners are at the quarter points of its perimeter, so the square boundary is the identity
    assert q["conformal_max"] < 1 + 2e-3, q["conformal_max"]
    assert max(abs(q["area_log_min"]), abs(q["area_log_max"])) < 1e-2
    # a hemisphere: flip-free, one piece; on a circle its angles are nearly kept
    h = hemisphere()
    qh = U.uv_quality(U.uv_disk(h, method=method, boundary=boundary))
    assert qh["n_flipped"] == 0 and qh["n_charts"] == 1 and qh["n_uv_boundary_loops"] == 1
    if boundary == "circle" and method in ("harmonic", "lscm"):
        assert qh["conformal_mean"] < 1.08


def test_square_boundary_puts_the_loop_on_a_square():
    m = hemisphere()
    out = U.uv_disk(m, method="harmonic", boundary="square")
    loop = boundary_loops(out.uv_faces)[0]
    b = out.uv[loop]
    lo, hi = b.min(0), b.max(0)
    on_side = np.isclose(b[:, 0], lo[0]) | np.isclose(b[:, 0], hi[0]) | np.isclose(b[:, 1], lo[1]) | np.isclose(b[:, 1], hi[1])
    assert on_side.all()
    assert (hi - lo) == pytest.approx([1.0, 1.0])  # a square, filling the unit square
    # exactly four boundary vertices are corners
    corner = (np.isclose(b[:, 0], lo[0]) | np.isclose(b[:, 0], hi[0])) & (np.isclose(b[:, 1], lo[1]) | np.isclose(b[:, 1], hi[1]))
    assert corner.sum() == 4


def test_harmonic_free_boundary_is_an_error():
    with pytest.raises(InputError, match="harmonic.*fixed boundary"):
        U.uv_disk(flat_disk(), method="harmonic", boundary="free")
    with pytest.raises(InputError, match="boundary must be one of"):
        U.uv_disk(flat_disk(), method="lscm", boundary="hexagon")


def test_bad_seams_are_clear_input_errors(fingers):
    m, tips = fingers
    top = np.array([20.0, 0.0, 0.0])
    # seams that stay apart (not joined) give an annulus, not a disk
    with pytest.raises(InputError, match=r"2 boundary loop\(s\).*genus 0.*2 separate group"):
        U.cut_along_paths(m, U.seam_paths(m, [tips[:2], [tips[2], top]], join=False))
    # a seam that closes a loop cuts the surface in two
    loop = U.seam_paths(m, [[tips[0], tips[1], top, tips[0]]])
    with pytest.raises(InputError, match=r"2 piece\(s\).*closed loop"):
        U.cut_along_paths(m, loop)
    # a point off the surface names the seam and the point
    with pytest.raises(InputError, match=r"seams\[1\]: .*point 1 .* from the surface"):
        U.seam_paths(m, [tips[:2], [tips[2], [500.0, 0.0, 0.0]]])
    with pytest.raises(InputError, match=r"seams\[0\] needs at least 2 points"):
        U.seam_paths(m, [[tips[0]]])
    with pytest.raises(InputError, match="all snap to vertex"):
        U.seam_paths(m, [[tips[0], tips[0] * 1.001]])
    with pytest.raises(InputError, match="list of seams"):
        U.seam_paths(m, None)
    with pytest.raises(InputError, match="empty"):
        U.cut_along_paths(m, [])
    with pytest.raises(InputError, match=r"paths\[1\] .* not an edge"):
        U.cut_along_paths(m, [list(m.faces[0, :2]), [0, m.n_vertices - 1]])
    # a torus: one open seam leaves a handle
    t = torus()
    with pytest.raises(InputError, match=r"genus 1.*2 seam loops"):
        U.cut_along_paths(t, [[0, 12, 24, 36]])


def test_uv_map_seams_solver_boundary(fingers):
    m, tips = fingers
    seams = [tips[:2], [tips[2], [20.0, 0.0, 0.0]]]
    out, cut = uv_map(m, "seam from points", seams=seams, solver="lscm", boundary="free")
    q = U.uv_quality(out)
    assert q["n_flipped"] == 0 and q["conformal_p95"] <= 1.2
    assert len(cut) == 2 and all(c.shape[1] == 3 for c in cut)
    # the cut runs through the tip's vertex (µm)
    assert min(np.linalg.norm(cut[1] - m.vertices[U.closest_vertices(m, tips[2])], axis=1)) == 0
    assert UV_SOLVERS == U.DISK_METHODS and UV_BOUNDARIES == U.DISK_BOUNDARIES
    # the disk method takes the solver and boundary too
    d, _ = uv_map(flat_disk(), "disk", solver="harmonic", boundary="square")
    assert U.uv_quality(d)["n_flipped"] == 0
    with pytest.raises(InputError, match="solver/boundary"):
        uv_map(m, "sphere", solver="lscm")
    with pytest.raises(InputError, match="seams"):
        uv_map(m, "automatic", seams=seams)
    with pytest.raises(InputError, match="not both"):
        uv_map(m, "seam from points", points=tips[:2], seams=seams)
    with pytest.raises(InputError, match="fixed boundary"):
        uv_map(m, "seam from points", seams=seams, solver="harmonic", boundary="free")


def test_uv_step_records_the_seams_for_replay(fingers):
    """The history record of a several-seam UV step holds what replay needs: replaying it
    (pipeline.replay_session's compute_uv branch: uv_map with the record's keys) gives the
    same map."""
    from napari_tissue_cartography.viewer._steps import HISTORY_KEY
    from napari_tissue_cartography.viewer._uv_steps import uv_design_step

    m, tips = fingers
    seams = [tips[:2], [tips[2], [20.0, 0.0, 0.0]]]
    gen = uv_design_step(m, method="seam from points", seams=seams, solver="slim", boundary="square", name="f")
    try:
        while True:
            next(gen)
    except StopIteration as stop:
        tuples = stop.value
    meta = tuples[0][1]["metadata"]
    rec = meta[HISTORY_KEY][-1]
    assert rec["solver"] == "slim" and rec["boundary"] == "square" and len(rec["seams"]) == 2 and rec["join"]
    again, _ = uv_map(m, rec["method"], seams=rec["seams"], solver=rec["solver"], boundary=rec["boundary"],
                      join=rec["join"], points=rec["points"])
    out = meta["ntc_mesh"]
    assert np.array_equal(again.uv_faces, out.uv_faces) and np.allclose(again.uv, out.uv)
    # the layers: surface, the cut's vertices (hidden: the coloured paths show it), paths, map, seams on the map
    names = [t[1]["name"] for t in tuples]
    assert names == ["f", "f seam", "f seam paths", "f UV map", "f UV seams"]
    assert tuples[1][1]["visible"] is False and tuples[2][1]["metadata"]["ntc_seam_paths"] == 2
    # the map beside: unit square side = the surface's (Y, X) extent, to its right
    verts = tuples[3][0][0]
    ext = np.ptp(m.vertices, axis=0)
    assert np.ptp(verts[:, 1:], axis=0).max() == pytest.approx(max(ext[1], ext[2]), rel=1e-5)
    assert verts[:, 2].min() > m.vertices[:, 2].max()


@pytest.mark.parametrize("boundary", ["circle", "square"])
def test_lscm_with_a_fixed_boundary_is_the_harmonic_map(boundary):
    # the conformal energy is the Dirichlet energy minus the map's area, which the boundary fixes
    h = hemisphere()
    a = U.uv_disk(h, method="lscm", boundary=boundary)
    b = U.uv_disk(h, method="harmonic", boundary=boundary)
    np.testing.assert_allclose(a.uv, b.uv, atol=1e-8)
