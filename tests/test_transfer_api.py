"""The entry points (transfer/_api.py): transfer_uv / transfer_with_report, bad input, loose vertices."""

from __future__ import annotations

import numpy as np
import pytest

from _transfer_cases import *  # noqa: F401,F403 -- the shared surfaces and fixtures
from _transfer_cases import _movie, _read, _rot  # noqa: F401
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
