"""Rigid alignment (transfer/_rigid.py): inertia frames, ICP, mirror refusal, and the
scipy rotation / Procrustes replacements against the hand-written originals."""

from __future__ import annotations

import numpy as np
import pytest

from _transfer_cases import *  # noqa: F401,F403 -- the shared surfaces and fixtures
from _transfer_cases import _movie, _read, _rot  # noqa: F401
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


