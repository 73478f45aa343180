"""The entry points (transfer/_api.py): transfer_uv / transfer_with_report, bad input, loose vertices."""

from __future__ import annotations

import numpy as np
import pytest

from _transfer_cases import *  # noqa: F401,F403 -- the shared surfaces and fixtures
from _transfer_cases import _movie, _read, _rot  # noqa: F401
from _transfer_cases import old_distortion, old_inverted_faces, old_mean_edge, old_rotvec, old_similarity  # noqa: F401
from _transfer_cases import folded, old_uniform_laplacian  # noqa: F401
from napari_tissue_cartography import transfer as T
from napari_tissue_cartography.errors import ComputationError, InputError
from napari_tissue_cartography.types import Mesh

def test_rigid_output_is_a_copy(sphere_case):
    ref, tgt, _ = sphere_case
    v0 = ref.vertices.copy()
    out = T.transfer_uv(ref, tgt, "rigid")
    assert out is not ref and np.array_equal(ref.vertices, v0)



# ----------------------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------------------
def test_bad_input(sphere_case):
    ref, tgt, _ = sphere_case
    empty = Mesh(np.zeros((0, 3)), np.zeros((0, 3), int))
    with pytest.raises(InputError, match="reference: the mesh is empty"):
        T.transfer_uv(empty, tgt)
    with pytest.raises(InputError, match="target: the mesh is empty"):
        T.transfer_uv(ref, empty)
    with pytest.raises(InputError, match="method"):
        T.transfer_uv(ref, tgt, "elastic")
    with pytest.raises(InputError, match="Mesh"):
        T.transfer_uv(ref.vertices, tgt)
    # a long thin tube cannot be brought onto the ellipsoid: the frames do not overlap
    thin, _, _ = tube(24, 40, radius=2.0, length=200.0)
    with pytest.raises(InputError, match="do not overlap"):
        T.transfer_uv(ref, thin)
    with pytest.raises(InputError, match="do not overlap"):
        T.transfer_uv(ref, tgt, max_rigid_distance=1e-6)



def test_loose_vertices_are_not_part_of_the_surface():
    # OBJ files (Blender exports, btc's Drosophila mesh) may hold vertices that no face uses;
    # one far away must not make the frames "not overlap" nor fail the QC distances
    ref = ellipsoid_mesh((0, 0, 0), AXES, 24, 48)
    ico = trimesh.creation.icosphere(3)  # 642 vertices: all of them are ICP samples
    v = np.asarray(ico.vertices) * AXES
    tgt = Mesh(np.vstack([v, [[1e4, 0.0, 0.0]]]), np.asarray(ico.faces))
    plain = Mesh(v, np.asarray(ico.faces))
    for method in ("shrinkwrap", "conformal"):
        out, rep = T.transfer_with_report(ref, tgt, method=method)
        assert rep["rigid_mean_distance"] < 0.5
        qc = T.transfer_qc(out, tgt, ref)
        assert qc["ok"], (method, qc["reason"])
        assert qc["hausdorff"] < 0.5 and qc["max_distance_back"] < 0.5
        # the loose vertex changes nothing
        np.testing.assert_allclose(out.vertices, T.transfer_uv(ref, plain, method).vertices, atol=1e-9)
    loose_ref = Mesh(np.vstack([ref.vertices, [[1e4, 0.0, 0.0]]]), ref.faces, uv=ref.uv, uv_faces=ref.uv_faces)
    for method in ("rigid", "shrinkwrap", "conformal"):
        out = T.transfer_uv(loose_ref, plain, method)
        assert np.array_equal(out.faces, loose_ref.faces)
        qc = T.transfer_qc(out, plain, loose_ref)
        assert qc["ok"], (method, qc["reason"])
        assert qc["max_distance"] < 0.5 and not qc["mirror"]


def test_transfer_uv_returns_a_mesh_and_with_report_shares_it(sphere_case):
    import inspect

    ref, tgt, _ = sphere_case
    out = T.transfer_uv(ref, tgt, "shrinkwrap")
    assert isinstance(out, Mesh)
    out2, rep = T.transfer_with_report(ref, tgt, method="shrinkwrap")
    np.testing.assert_array_equal(out.vertices, out2.vertices)
    assert rep["method"] == "shrinkwrap" and rep["rigid_det"] == pytest.approx(1.0)
    assert {"inverted_found", "inverted_remaining", "degenerate_remaining", "seconds"} <= set(rep)
    assert "return_report" not in inspect.signature(T.transfer_uv).parameters
    for fn in (T.transfer_uv, T.transfer_with_report, T.rigid_align, T.transfer_qc, T.propagate_uv, T.plot_qc):
        assert not [p for p in inspect.signature(fn).parameters if p.startswith("_")], fn.__name__
    assert inspect.signature(T.transfer_with_report).parameters["method"].kind is inspect.Parameter.KEYWORD_ONLY


def test_bad_parameters_and_meshes_named(sphere_case):
    ref, tgt, _ = sphere_case
    nan = float("nan")
    for kw, name in [({"icp_samples": 0}, "icp_samples"), ({"icp_samples": -3}, "icp_samples"),
                     ({"icp_samples": True}, "icp_samples"), ({"lamb": nan}, "lamb"), ({"lamb": 2.0}, "lamb"),
                     ({"lamb": -0.5}, "lamb"), ({"max_rigid_distance": nan}, "max_rigid_distance"),
                     ({"max_rigid_distance": -1.0}, "max_rigid_distance"), ({"n_iter": -1}, "n_iter"),
                     ({"n_smooth": 1.5}, "n_smooth"), ({"scale": "yes"}, "scale"), ({"repair": None}, "repair"),
                     ({"seed": -1}, "seed")]:
        with pytest.raises(InputError, match=name):
            T.transfer_uv(ref, tgt, **kw)
        with pytest.raises(InputError, match=name):
            T.transfer_with_report(ref, tgt, **kw)
    with pytest.raises(InputError, match="icp_samples"):
        T.propagate_uv(ref, 0, [tgt, tgt], icp_samples=0)
    with pytest.raises(InputError, match="unknown transfer option"):
        T.propagate_uv(ref, 0, [tgt, tgt], return_report=True)
    # no faces; faces out of range (attributes reassigned after construction); NaN vertices
    nofaces = Mesh(ref.vertices, np.zeros((0, 3), int))
    with pytest.raises(InputError, match="target: the mesh is empty"):
        T.transfer_uv(ref, nofaces)
    broken = tgt.copy()
    broken.faces = broken.faces.copy()
    broken.faces[5, 1] = broken.n_vertices + 10
    with pytest.raises(InputError, match="target: faces index vertices .* out of range"):
        T.transfer_uv(ref, broken)
    neg = tgt.copy()
    neg.faces = neg.faces.copy()
    neg.faces[0, 0] = -1
    with pytest.raises(InputError, match="out of range"):
        T.transfer_qc(neg, neg, neg)
    nanv = tgt.copy()
    nanv.vertices = nanv.vertices.copy()
    nanv.vertices[3] = np.nan
    with pytest.raises(InputError, match="reference: the vertices contain NaN"):
        T.transfer_uv(nanv, tgt)
    with pytest.raises(InputError, match="thresholds"):
        T.transfer_qc(ref, ref, ref, thresholds={"max_inverted": nan})
    with pytest.raises(InputError, match="thresholds"):
        T.transfer_qc(ref, ref, ref, thresholds={"max_invertd": 1})


def test_non_finite_results_are_computation_errors(sphere_case, monkeypatch):
    from napari_tissue_cartography.transfer import _api, _conformal

    ref, tgt, _ = sphere_case
    # a solver that returns garbage: not an InputError, a ComputationError naming the step
    with pytest.raises(ComputationError, match="Möbius"):
        _conformal._least_squares(lambda p: np.full(4, np.nan), np.zeros(2), "sphere Möbius fit")

    def nan_wrap(x0, faces, tgt, **kw):
        return np.full_like(x0, np.nan), np.zeros(len(x0), np.int64)

    monkeypatch.setattr(_api, "_shrinkwrap", nan_wrap)
    with pytest.raises(ComputationError, match="non-finite"):
        T.transfer_uv(ref, tgt)
