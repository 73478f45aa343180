"""Snapping a coarse mesh onto the signal (refine_to_signal)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import napari_tissue_cartography as ntc
from napari_tissue_cartography.errors import InputError

SP = np.array([1.0, 0.8, 0.8])
C = np.array([27.0, 28.0, 28.5])
R = 20.0


def shell_volume(kind="shell", seed=1, shape=(56, 70, 70)):
    z, y, x = [np.arange(n) * s for n, s in zip(shape, SP)]
    Z, Y, X = np.meshgrid(z, y, x, indexing="ij")
    r = np.sqrt((Z - C[0]) ** 2 + (Y - C[1]) ** 2 + (X - C[2]) ** 2)
    rng = np.random.default_rng(seed)
    sig = 100 * np.exp(-((r - R) ** 2) / (2 * 1.5**2)) if kind == "shell" else 100.0 * (r < R)
    return (sig + rng.normal(0, 5, r.shape)).astype(np.float32)


def coarse_sphere(r=17.0, shift=(1.5, -1.0, 0.5), sub=3):
    t = trimesh.creation.icosphere(subdivisions=sub, radius=r)
    v = np.asarray(t.vertices)
    uv = np.stack([0.5 + 0.5 * np.arctan2(v[:, 1], v[:, 2]) / np.pi, 0.5 + 0.5 * v[:, 0] / r], 1)
    return ntc.Mesh(v + C + np.asarray(shift), np.asarray(t.faces), uv=uv)


def test_displaced_sphere_lands_on_its_shell():
    m = coarse_sphere()
    d_before = np.abs(np.linalg.norm(m.vertices - C, axis=1) - R)
    assert d_before.max() > 3.0
    out = ntc.refine_to_signal(m, shell_volume(), spacing=SP, search_um=6.0)
    d = np.abs(np.linalg.norm(out.vertices - C, axis=1) - R)
    assert d.max() < 0.5  # measured 0.33 µm max, 0.10 µm RMS
    # same faces, UV map and vertex order
    np.testing.assert_array_equal(out.faces, m.faces)
    np.testing.assert_array_equal(out.uv, m.uv)
    np.testing.assert_array_equal(out.uv_faces, m.uv_faces)
    assert np.einsum("ij,ij->i", out.normals, out.vertices - C).min() > 0


def test_solid_object_edge():
    m = coarse_sphere()
    out = ntc.refine_to_signal(m, shell_volume("solid"), spacing=SP, search_um=6.0, target="falling_edge", sigma_um=1.0)
    d = np.linalg.norm(out.vertices - C, axis=1) - R
    assert np.abs(d).max() < 0.5  # measured 0.47 µm max, -0.07 µm mean
    # "edge" (either sign) finds the same single edge
    out2 = ntc.refine_to_signal(m, shell_volume("solid"), spacing=SP, search_um=6.0, target="edge", sigma_um=1.0)
    assert np.abs(np.linalg.norm(out2.vertices - C, axis=1) - R).max() < 0.5


def test_regularisation_carries_vertices_without_signal():
    vol = shell_volume()
    z = np.arange(vol.shape[0]) * SP[0]
    vol[z > C[0] + 12] = 0.0  # no signal on the top cap
    m = coarse_sphere(shift=(0.0, 0.0, 0.0))
    out = ntc.refine_to_signal(m, vol, spacing=SP, search_um=6.0, smoothness=20.0, iterations=4)
    r = np.linalg.norm(out.vertices - C, axis=1)
    cap = out.vertices[:, 0] > C[0] + 15
    assert np.abs(r[~cap] - R).max() < 1.0
    assert r[cap].mean() > 17.5  # pulled outwards by its neighbours, not left at 17


def test_refine_bad_input():
    m = coarse_sphere(sub=1)
    vol = shell_volume(shape=(20, 20, 20))
    with pytest.raises(InputError, match="search_um"):
        ntc.refine_to_signal(m, vol, search_um=0)
    with pytest.raises(InputError, match="target"):
        ntc.refine_to_signal(m, vol, search_um=2, target="min")
    with pytest.raises(InputError, match="step_um"):
        ntc.refine_to_signal(m, vol, search_um=2, step_um=1e-4)
    far = ntc.Mesh(m.vertices + 1000, m.faces)
    with pytest.raises(InputError, match="no profile"):
        ntc.refine_to_signal(far, vol, search_um=2)
