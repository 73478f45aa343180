"""Douglas-Peucker polyline simplification (numba), with its plain-Python reference.

Used by the outlines of :mod:`napari_tissue_cartography.measure`; numba is imported with this
module only, so the projection stage (compiled C kernels, ``_ckernels.c``) never loads it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["douglas_peucker_kernel", "douglas_peucker_reference"]


# -- outlines -------------------------------------------------------------------------------
# Hand-written instead of skimage.measure.approximate_polygon: that one loops in Python per
# polyline, ten times slower in measure_labels (2,000 cells on 1024²: 9.4 s against under a second
# in all; benchmarks/bench_measure.py). The same rule, tested against douglas_peucker_reference.
@njit(cache=True)
def douglas_peucker_kernel(pts, tol):  # pragma: no cover - compiled
    """Douglas-Peucker: which points of a polyline to keep (distance to the chord segment)."""
    n = pts.shape[0]
    keep = np.zeros(n, np.bool_)
    if n == 0:
        return keep
    keep[0] = True
    keep[n - 1] = True
    stack = np.empty((n + 1, 2), np.int64)
    stack[0, 0] = 0
    stack[0, 1] = n - 1
    top = 1
    tol2 = tol * tol
    while top > 0:
        top -= 1
        s = stack[top, 0]
        e = stack[top, 1]
        if e <= s + 1:
            continue
        ax = pts[s, 0]
        ay = pts[s, 1]
        dx = pts[e, 0] - ax
        dy = pts[e, 1] - ay
        l2 = dx * dx + dy * dy
        best = -1.0
        bi = -1
        for k in range(s + 1, e):
            px = pts[k, 0] - ax
            py = pts[k, 1] - ay
            t = 0.0
            if l2 > 0:
                t = min(max((px * dx + py * dy) / l2, 0.0), 1.0)
            qx = px - t * dx
            qy = py - t * dy
            d = qx * qx + qy * qy
            if d > best:
                best = d
                bi = k
        if best > tol2:
            keep[bi] = True
            stack[top, 0] = s
            stack[top, 1] = bi
            stack[top + 1, 0] = bi
            stack[top + 1, 1] = e
            top += 2
    return keep


def douglas_peucker_reference(pts, tol):
    """Plain-Python version of :func:`douglas_peucker_kernel`: the (N,) keep mask."""
    pts = np.asarray(pts, np.float64)
    n = len(pts)
    keep = np.zeros(n, bool)
    if n == 0:
        return keep
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:
        s, e = stack.pop()
        if e <= s + 1:
            continue
        a, d = pts[s], pts[e] - pts[s]
        p = pts[s + 1 : e] - a
        l2 = d @ d
        t = np.clip(p @ d / l2, 0, 1) if l2 > 0 else np.zeros(len(p))
        dist = ((p - t[:, None] * d) ** 2).sum(1)
        k = int(np.argmax(dist))
        if dist[k] > tol * tol:
            keep[s + 1 + k] = True
            stack += [(s, s + 1 + k), (s + 1 + k, e)]
    return keep
