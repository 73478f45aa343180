"""Rigid alignment (transfer/_rigid.py): inertia frames, ICP, mirror refusal, and the
scipy rotation / Procrustes replacements against the hand-written originals."""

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

# ----------------------------------------------------------------------------------------
# rigid
# ----------------------------------------------------------------------------------------
def test_rigid_recovers_similarity(sphere_case):
    ref, tgt, f = sphere_case
    res = T.rigid_align(ref, tgt)
    assert np.linalg.det(res.rotation) == pytest.approx(1.0, abs=1e-9)
    assert res.scale == pytest.approx(1.1, rel=2e-3)
    np.testing.assert_allclose(res.rotation, R0, atol=5e-3)
    err = np.linalg.norm(res.vertices - f(ref.vertices), axis=1)
    assert err.max() < 0.1  # µm, on a ~35 µm shape
    assert not res.mirror_suspected


def test_rigid_without_scale_keeps_size(sphere_case):
    ref, tgt, _ = sphere_case
    res = T.rigid_align(ref, tgt, scale=False)
    assert res.scale == 1.0
    np.testing.assert_allclose(res.rotation, R0, atol=0.1)  # right orientation; a compromise fit


def test_rigid_refuses_mirror_image(sphere_case):
    ref, _, _ = sphere_case
    ico, _ = ico_target(4)
    mirrored = Mesh(ico.vertices * [1, 1, -1] @ R0.T + t0, ico.faces[:, ::-1])
    res = T.rigid_align(ref, mirrored)
    assert np.linalg.det(res.rotation) > 0  # never a reflection
    assert res.mirror_suspected
    with pytest.raises(InputError, match="mirror"):
        T.transfer_uv(ref, mirrored, "rigid")


def test_rigid_symmetric_shape_proper_rotation():
    # a plain ellipsoid is mirror symmetric: any fit is fine but never a reflection
    ref = ellipsoid_mesh((0, 0, 0), AXES, 24, 48)
    ico = trimesh.creation.icosphere(3)
    tgt = Mesh(np.asarray(ico.vertices) * AXES * [1, 1, -1], np.asarray(ico.faces))
    out, rep = T.transfer_with_report(ref, tgt, method="rigid")
    assert rep["rigid_det"] == pytest.approx(1.0)
    assert not rep["mirror_suspected"]
    assert surf_dist(out, tgt).mean() < 0.1




# ----------------------------------------------------------------------------------------
# library replacements against the originals
# ----------------------------------------------------------------------------------------
def test_rotvec_is_scipy_rotation_and_matches_the_original():
    rng = np.random.default_rng(4)
    for r in list(rng.normal(size=(50, 3)) * 1.5) + [np.zeros(3), np.array([1e-17, 0, 0]), np.array([np.pi, 0, 0])]:
        R = T._rigid._rotvec(r)
        np.testing.assert_allclose(R, old_rotvec(r), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


def test_similarity_matches_the_original_umeyama():
    rng = np.random.default_rng(5)
    for k in range(20):
        P = rng.normal(size=(200, 3)) * [5, 3, 2]
        R = _rot(rng.normal(size=3))
        s_true = 0.5 + rng.random()
        Q = s_true * P @ R.T + rng.normal(size=3) * 10 + rng.normal(size=(200, 3)) * 0.3 * (k % 3)
        w = rng.random(200) if k % 2 else None
        for scale in (True, False):
            Rn, sn, tn = T._rigid._similarity(P, Q, w, scale=scale)
            Ro, so, to = old_similarity(P, Q, w, scale=scale)
            np.testing.assert_allclose(Rn, Ro, atol=1e-9)
            assert sn == pytest.approx(so, rel=1e-9)
            np.testing.assert_allclose(tn, to, atol=1e-8)
        if k % 3 == 0:  # noise-free: the exact similarity
            np.testing.assert_allclose(Rn, R, atol=1e-9)
    # a reflection in the data: still a proper rotation, the same one as the original's
    P = rng.normal(size=(100, 3))
    Q = P * [1, 1, -1]
    Rn, _, _ = T._rigid._similarity(P, Q)
    assert np.linalg.det(Rn) == pytest.approx(1.0)
    np.testing.assert_allclose(Rn, old_similarity(P, Q)[0], atol=1e-9)


def test_rigid_bad_parameters_named(sphere_case):
    ref, tgt, _ = sphere_case
    for kw, name in [({"n_samples": 0}, "n_samples"), ({"n_samples": -5}, "n_samples"),
                     ({"n_samples": 2.5}, "n_samples"), ({"max_iterations": -1}, "max_iterations"),
                     ({"tolerance": float("nan")}, "tolerance"), ({"tolerance": 0}, "tolerance")]:
        with pytest.raises(InputError, match=name):
            T.rigid_align(ref, tgt, **kw)
    assert "_target_surface" not in T.rigid_align.__code__.co_varnames[: T.rigid_align.__code__.co_argcount
                                                                         + T.rigid_align.__code__.co_kwonlyargcount]
