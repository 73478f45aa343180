"""Shrink-wrap (transfer/_shrinkwrap.py): sphere, tube and disk transfers, inversion detection
and repair, and a long deforming chain that must stay fold-free."""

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
from napari_tissue_cartography._geometry import face_areas, uniform_laplacian
from napari_tissue_cartography.transfer._shrinkwrap import _inverted_faces, _repair_inversions
from napari_tissue_cartography.transfer._target import _Surface

# ----------------------------------------------------------------------------------------
# shrink-wrap and conformal on the sphere
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("method, tol_mean, tol_max", [("shrinkwrap", 0.1, 0.3), ("conformal", 0.8, 2.5)])
def test_sphere_onto_rotated_ellipsoid(sphere_case, method, tol_mean, tol_max):
    ref, tgt, f = sphere_case
    out, rep = T.transfer_with_report(ref, tgt, method=method)
    # contract: same faces and UV map, vertices on the target surface
    assert np.array_equal(out.faces, ref.faces)
    assert np.array_equal(out.uv, ref.uv) and np.array_equal(out.uv_faces, ref.uv_faces)
    assert surf_dist(out, tgt).max() < 1e-6
    # correspondence: each vertex lands on the transformed material point
    err = np.linalg.norm(out.vertices - f(ref.vertices), axis=1)
    assert err.mean() < tol_mean and err.max() < tol_max, (err.mean(), err.max())
    # the landmark (bump apex) lands on the transformed apex
    apex = int(np.argmax(ref.vertices @ BUMP / np.linalg.norm(ref.vertices, axis=1)))
    assert np.linalg.norm(out.vertices[apex] - f(ref.vertices[apex])) < tol_max
    assert rep["inverted_remaining"] == 0
    qc = T.transfer_qc(out, tgt, ref)
    assert qc["inverted"] == 0 and not qc["mirror"]
    assert qc["ok"], qc["reason"]



@pytest.mark.parametrize("method, tol_mean", [("shrinkwrap", 1.5), ("conformal", 1.5)])
def test_straight_tube_onto_bent_tube(tube_case, method, tol_mean):
    ref, tgt, expected = tube_case
    out, rep = T.transfer_with_report(ref, tgt, method=method)
    d = surf_dist(out, tgt)
    assert d.max() < 1e-6
    err = np.linalg.norm(out.vertices - expected, axis=1)
    assert err.mean() < tol_mean, err.mean()  # µm, on a 60 µm long, 10 µm radius tube
    # the tube stays a tube: the middle ring goes to the middle of the target
    assert rep["inverted_remaining"] == 0
    qc = T.transfer_qc(out, tgt, ref)
    assert qc["inverted"] == 0 and not qc["mirror"]



def test_disk_conformal_and_shrinkwrap():
    ref, (pr, pt), _ = cap(16, 48)
    R = _rot([0.5, 0.1, 0.3])
    tgt, _, embed = cap(21, 61, rot=R, shift=np.array([4.0, 0, 1]))
    expected = embed(pr, pt)
    for method, tol in (("shrinkwrap", 0.5), ("conformal", 1.0)):
        out = T.transfer_uv(ref, tgt, method)
        assert surf_dist(out, tgt).max() < 1e-6
        err = np.linalg.norm(out.vertices - expected, axis=1)
        assert err.mean() < tol, (method, err.mean())



# ----------------------------------------------------------------------------------------
# inversion repair
# ----------------------------------------------------------------------------------------
def test_inversion_repair_untangles_fold():
    ico = trimesh.creation.icosphere(3)
    tgt = Mesh(np.asarray(ico.vertices) * 10, np.asarray(ico.faces))
    surf = _Surface(tgt.vertices, tgt.faces)
    x = tgt.vertices.copy()
    f = tgt.faces
    w = face_areas(tgt.vertices, f)
    # fold: push a vertex across its neighbours, along the surface
    nb = np.unique(f[(f == 0).any(1)])
    nb = nb[nb != 0]
    x[0] = x[0] + 2.5 * (x[nb[0]] - x[0])
    _, I, x = surf.closest(x)
    fl = _inverted_faces(x, f, surf, I, w)
    bad = fl["flipped"] | fl["degenerate"]
    assert fl["flipped"].sum() > 0 and not fl["mirrored"]
    L = uniform_laplacian(len(x), f)
    x2, I2, n0, n1 = _repair_inversions(x, f, surf, I, w, L)
    assert n0 == bad.sum() and n1 == 0
    assert np.sqrt(surf.closest(x2)[0]).max() < 1e-9  # still on the target
    # the same answer without a precomputed Laplacian
    x3, _, n0b, n1b = _repair_inversions(x, f, surf, I, w)
    assert (n0b, n1b) == (n0, n1) and np.allclose(x3, x2)


def test_uniform_laplacian_matches_the_original(sphere_case):
    ref, _, _ = sphere_case
    Ln = uniform_laplacian(ref.n_vertices, ref.faces)
    Lo = old_uniform_laplacian(ref.n_vertices, ref.faces)
    assert abs(Ln - Lo).max() < 1e-14


# ----------------------------------------------------------------------------------------
# a long chain of a deforming surface: every frame fold-free and on its target
# ----------------------------------------------------------------------------------------
def _chain_shape(u, k, amp=0.03):
    """Ellipsoid with two travelling bumps/dents and a wave, the amplitude growing with k."""
    a = amp * k
    d1 = np.array([np.cos(0.3 * k), np.sin(0.3 * k), 0.4])
    d2 = np.array([0.2, np.cos(0.5 * k + 1), np.sin(0.5 * k + 1)])
    d1, d2 = d1 / np.linalg.norm(d1), d2 / np.linalg.norm(d2)
    r = 1 + a * np.exp(-(1 - u @ d1) / 0.15) - 0.7 * a * np.exp(-(1 - u @ d2) / 0.1)
    r = r + 0.3 * a * np.sin(3 * u[:, 0] + 0.2 * k) * u[:, 1]
    return u * r[:, None] * AXES


def test_long_deforming_chain_stays_fold_free_and_on_target():
    from scipy.spatial.transform import Rotation

    n = 32
    ref0 = ellipsoid_mesh((0, 0, 0), (1, 1, 1), 32, 64)
    u = ref0.vertices / np.linalg.norm(ref0.vertices, axis=1, keepdims=True)
    ref = ref0.copy(vertices=_chain_shape(u, 0))
    frames = []
    for k in range(n):  # each frame its own triangulation: a randomly turned icosphere, coarse/fine
        ico = trimesh.creation.icosphere(2 + (k % 2))
        R = Rotation.random(random_state=np.random.default_rng(100 + k)).as_matrix()
        frames.append(Mesh(_chain_shape(np.asarray(ico.vertices) @ R.T, k), np.asarray(ico.faces)))
    cur, found = ref, 0
    for k in range(1, n):
        cur, rep = T.transfer_with_report(cur, frames[k], method="shrinkwrap")
        found += rep["inverted_found"]
        assert rep["inverted_remaining"] == 0 and rep["degenerate_remaining"] == 0, (k, rep)
        qc = T.transfer_qc(cur, frames[k], ref)
        assert qc["inverted"] == 0 and qc["degenerate"] == 0 and not qc["mirror"], (k, qc)
        # on the target: every vertex on its surface, and the target covered to within ~an edge
        assert qc["max_distance"] < 1e-9, (k, qc["max_distance"])
        assert qc["mean_distance_back"] < 0.15 * qc["edge_length"], (k, qc["mean_distance_back"])
        assert qc["hausdorff"] < 3.0 * qc["edge_length"], (k, qc["hausdorff"], qc["edge_length"])
    # the chain does fold (the repair had work to do), and nothing was left
    assert found > 0


def test_unrepaired_folds_are_reported_never_silent(sphere_case):
    from napari_tissue_cartography.transfer._api import _fold_free

    ref, tgt, _ = sphere_case
    out = T.transfer_uv(ref, tgt, "shrinkwrap")
    x, I, surf = folded(out, vertex=100)
    w = face_areas(ref.vertices, ref.faces)
    _, n0, n1, n_deg = _fold_free(x, I, ref.faces, surf, w, None, repair=False)
    assert n0 > 0 and n1 + n_deg == n0  # counted, not repaired
    x2, m0, m1, m_deg = _fold_free(x, I, ref.faces, surf, w, uniform_laplacian(ref.n_vertices, ref.faces), repair=True)
    assert m0 == n0 and m1 == 0 and m_deg == 0
    assert T.transfer_qc(out.copy(vertices=x2), tgt, ref)["inverted"] == 0
