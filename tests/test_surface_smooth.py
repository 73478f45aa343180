"""Taubin smoothing."""

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography import surface as S
from napari_tissue_cartography.mesh import signed_volume, surface_area
from _surface_shared import SPACING, ellipsoid_area, ellipsoid_g, grid_um, mc_sphere, sphere_checks, sphere_sdf


def test_taubin_smoothing_denoises_and_keeps_volume(rng):
    m, c, r = mc_sphere()
    noisy = m.copy(vertices=m.vertices + rng.normal(0, 0.15, m.vertices.shape))
    err0 = np.abs(np.linalg.norm(noisy.vertices - c, axis=1) - r).mean()
    for w in ("uniform", "cotan"):
        sm = S.smooth_taubin(noisy, 10, weights=w)
        err = np.abs(np.linalg.norm(sm.vertices - c, axis=1) - r).mean()
        assert err < 0.5 * err0
        assert signed_volume(sm.vertices, sm.faces) == pytest.approx(4 / 3 * np.pi * r**3, rel=0.02)
        assert np.array_equal(sm.faces, m.faces)
    # plain Laplacian steps (mu = -lamb would be neutral; a tiny mu) shrink noticeably more
    lap = S.smooth_taubin(noisy, 10, lamb=0.5, mu=-1e-9)
    assert signed_volume(lap.vertices, lap.faces) < 0.97 * signed_volume(m.vertices, m.faces)


@pytest.mark.parametrize("lamb, mu, gain", [(1.0, -1.1, 3.2), (0.9, -0.95, 2.32), (0.5, -2.0, 1.5625)])
def test_taubin_refuses_parameters_that_blow_the_mesh_up(lamb, mu, gain):
    m, c, r = mc_sphere()
    # these pairs satisfy lamb > 0 > mu (and lamb < -mu) but amplify the mesh geometrically:
    # the old code returned vertices 1e3..1e9 µm away after 50 iterations
    with pytest.raises(ntc.InputError, match=rf"lamb, mu: .* by x{gain:.3g} per iteration"):
        S.smooth_taubin(m, 50, lamb, mu)
    # the documented stable pairs run 200 iterations and stay near the sphere (measured: at
    # most 0.64 µm off an 11 µm sphere, the passband's slight gain; no blow-up)
    for lamb, mu in ((0.5, -0.53), (0.6307, -0.6732), (0.33, -0.34)):
        sm = S.smooth_taubin(m, 200, lamb, mu)
        assert np.abs(np.linalg.norm(sm.vertices - c, axis=1) - r).max() < 1.0


def test_taubin_nan_and_bad_counts_raise_input_errors():
    m, _, _ = mc_sphere()
    for kw, name in ((dict(lamb=float("nan")), "lamb"), (dict(mu=float("nan")), "mu"),
                     (dict(iterations=float("nan")), "iterations"), (dict(iterations=-1), "iterations")):
        with pytest.raises(ntc.InputError, match=name):
            S.smooth_taubin(m, **kw)
