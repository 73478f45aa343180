"""Synthetic projected movies with a known flow, for tests/test_flow.py and the Flow widget test.

A flat sheet (Z = 5 µm) seen through a square projection of ``n × n`` pixels, ``px`` µm each,
rows along Y and columns along X (row 0 at Y = 0): positions ``(5, r·px, c·px)``, normals
``(1, 0, 0)``. The tissue carries a speckle texture (smoothed noise, ≈ 3 px grains) and moves
by ``X(t) = C + (1 + g t) R(ω t) (X₀ − C) + s t`` (µm, (Y, X) in the sheet): a uniform dilation
at ``g`` per frame and a rotation at ``ω`` rad per frame about the centre ``C`` (counter-clockwise
seen from +Z, the normals' side: Y turns towards X) plus a translation ``s`` µm per frame. Frame
t's image is the texture at the material point ``X₀ = C + R(−ω t) (X − C − s t) / (1 + g t)``.

Exact answers for the pair t → t+1 (what ``surface_velocity`` measures, ``(P₁(r+f) − P₀(r)) / dt``):
with ``d = X − C − s t`` and ``λ = (1 + g (t+1)) / (1 + g t)``, ``v = ((λ R(ω) − I) d + s) / dt``, a
linear field: divergence ``2 (λ cos ω − 1) / dt``, curl ``2 λ sin ω / dt``, zero normal velocity;
the area rate equals the divergence (a flat sheet, H = 0).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage as ndi

import napari_tissue_cartography as ntc

Z0 = 5.0


def _rot(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


def plane_movie(n_frames=3, n=128, px=0.5, shift=(0.4, -0.6), growth=0.0, spin=0.0, seed=0, grain=1.2):
    """``n_frames`` Projections of the moving sheet (see the module docstring).

    ``shift``: (Y, X) µm per frame; ``growth``: g per frame; ``spin``: ω rad per frame.
    Returns (frames, centre (Y, X) µm).
    """
    rng = np.random.default_rng(seed)
    m = 3 * n  # the texture spans well beyond the view (material flows in and out)
    base = ndi.gaussian_filter(rng.standard_normal((m, m)), grain)
    base = (base - base.mean()) / base.std()
    r, c = np.mgrid[0:n, 0:n].astype(np.float64)
    yy, xx = r * px, c * px
    cen = np.array([(n - 1) * px / 2, (n - 1) * px / 2])
    pos = np.stack([np.full_like(yy, Z0), yy, xx]).astype(np.float32)
    nrm = np.stack([np.ones_like(yy), np.zeros_like(yy), np.zeros_like(yy)]).astype(np.float32)
    frames = []
    for t in range(n_frames):
        rb = _rot(-spin * t) / (1 + growth * t)
        dy, dx = yy - cen[0] - shift[0] * t, xx - cen[1] - shift[1] * t
        y0 = cen[0] + rb[0, 0] * dy + rb[0, 1] * dx
        x0 = cen[1] + rb[1, 0] * dy + rb[1, 1] * dx
        # texture pixel k sits at (k - n) px µm: the view is the middle third
        img = ndi.map_coordinates(base, [y0 / px + n, x0 / px + n], order=3, mode="reflect")
        frames.append(ntc.Projection(data=img[None, None].astype(np.float32), positions=pos, normals=nrm,
                                     offsets=[0.0], channel_names=["speckle"]))
    return frames, cen


def plane_velocity(frames, cen, t=0, shift=(0.4, -0.6), growth=0.0, spin=0.0, dt=1.0):
    """The exact (3, n, n) velocity of pair t → t+1 (µm per dt) at frame t's pixels."""
    pos = frames[t].positions.astype(np.float64)
    lam = (1 + growth * (t + 1)) / (1 + growth * t)
    a = lam * _rot(spin) - np.eye(2)
    d = [pos[1] - cen[0] - shift[0] * t, pos[2] - cen[1] - shift[1] * t]
    v = np.zeros_like(pos)
    for k in range(2):
        v[k + 1] = (a[k, 0] * d[0] + a[k, 1] * d[1] + shift[k]) / dt
    return v


def plane_rates(t=0, growth=0.0, spin=0.0, dt=1.0):
    """(divergence, curl) of pair t → t+1, 1 per dt (exact: the velocity is linear)."""
    lam = (1 + growth * (t + 1)) / (1 + growth * t)
    return 2 * (lam * np.cos(spin) - 1) / dt, 2 * lam * np.sin(spin) / dt
