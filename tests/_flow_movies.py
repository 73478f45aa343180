"""Synthetic projected movies with a known flow, for tests/test_flow.py and the Flow widget test.

A flat sheet (Z = 5 µm) seen through a square projection of ``n × n`` pixels, ``px`` µm each,
rows along Y and columns along X (row 0 at Y = 0): positions ``(5, r·px, c·px)``, normals
``(1, 0, 0)``. The tissue carries a speckle texture (smoothed noise, ≈ 3 px grains) and moves
by ``X(t) = C + (1 + g t) (X₀ − C) + s t`` (µm, in the sheet): a uniform dilation at ``g``
per frame about the centre ``C`` plus a translation ``s`` µm per frame. Frame t's image is the
texture at the material point ``X₀ = C + (X − C − s t) / (1 + g t)``.

Exact answers for the pair t → t+1 (what ``surface_velocity`` measures, ``(P₁(r+f) − P₀(r)) / dt``):
``v(X) = (g (X − C − s t) / (1 + g t) + s) / dt``, a divergence of ``2 g / (1 + g t) / dt``, zero
curl, zero normal velocity; the area rate equals the divergence (a flat sheet, H = 0).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage as ndi

import napari_tissue_cartography as ntc

Z0 = 5.0


def plane_movie(n_frames=3, n=128, px=0.5, shift=(0.4, -0.6), growth=0.0, seed=0, grain=1.2):
    """``n_frames`` Projections of the moving sheet (see the module docstring).

    ``shift``: (Y, X) µm per frame; ``growth``: g per frame. Returns (frames, centre (Y, X) µm).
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
        y0 = cen[0] + (yy - cen[0] - shift[0] * t) / (1 + growth * t)
        x0 = cen[1] + (xx - cen[1] - shift[1] * t) / (1 + growth * t)
        # texture pixel k sits at (k - n) px µm: the view is the middle third
        img = ndi.map_coordinates(base, [y0 / px + n, x0 / px + n], order=3, mode="reflect")
        frames.append(ntc.Projection(data=img[None, None].astype(np.float32), positions=pos, normals=nrm,
                                     offsets=[0.0], channel_names=["speckle"]))
    return frames, cen


def plane_velocity(frames, cen, t=0, shift=(0.4, -0.6), growth=0.0, dt=1.0):
    """The exact (3, n, n) velocity of pair t → t+1 (µm per dt) at frame t's pixels."""
    pos = frames[t].positions.astype(np.float64)
    v = np.zeros_like(pos)
    for k, ax in ((0, 1), (1, 2)):
        v[ax] = (growth * (pos[ax] - cen[k] - shift[k] * t) / (1 + growth * t) + shift[k]) / dt
    return v
