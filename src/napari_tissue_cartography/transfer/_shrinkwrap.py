"""Shrink-wrap onto the target, and the detection and repair of inverted (folded) triangles."""

from __future__ import annotations

import numpy as np

from .._geometry import face_normals, orientation_flips, uniform_laplacian, vertex_adjacency
from ._target import _Surface


def _orientation_measure(x, faces, tgt: _Surface, vertex_faces) -> np.ndarray:
    """(F,) dot of each face's unit normal with the target normal under it.

    ``vertex_faces`` (V,) is the target face closest to each vertex of ``x``; the target
    normal under a face is the sum of its three vertices' target face normals (a face that
    spans a crease of the target sees the mean). Zero for a degenerate face.
    """
    n = face_normals(x, faces)
    tn = tgt.face_normals[vertex_faces][faces].sum(1)
    return np.einsum("fi,fi->f", n, tn)


def _inverted_faces(x, faces, tgt: _Surface, vertex_faces, weights) -> dict:
    """The inverted faces of ``(x, faces)`` lying on ``tgt``: :func:`.orientation_flips` of
    :func:`_orientation_measure`, the majority weighted by ``weights`` (the reference's face
    areas; faces of zero reference area are left out, as :func:`.map_distortion` does).

    The majority decides the winding relation of the two meshes (the btc midgut files wind
    inward), so a consistently reversed mesh has no inverted faces.

    Returns
    -------
    dict
        ``flipped`` (F,) bool, ``degenerate`` (F,) bool (zero-area faces, or a zero target
        normal under them), ``mirrored`` (the meshes wind oppositely).
    """
    w = np.asarray(weights, dtype=np.float64)
    s = _orientation_measure(x, faces, tgt, vertex_faces)
    return orientation_flips(np.where(w > 0, s, np.nan), w)


def _to_repair(flips: dict) -> np.ndarray:
    """Faces the repair works on: the inverted ones and the degenerate ones."""
    return flips["flipped"] | flips["degenerate"]


def _repair_inversions(x, faces, tgt: _Surface, I, weights, L=None, max_rounds=30, lamb=0.5):
    """Untangle inverted and degenerate triangles by local relaxation and re-projection.

    The vertices of the bad faces, and a neighbourhood that grows by one ring per round (up to
    6 rings), are moved towards the mean of their neighbours (5 uniform-Laplacian steps of size
    ``lamb``) and projected back onto the target by an exact closest-point query, until no face
    is inverted or ``max_rounds`` is reached. The other vertices do not move.

    Returns
    -------
    x : (V, 3) float
        The new positions, on the target.
    I : (V,) int
        Their closest target faces.
    n_found, n_left : int
        Faces to repair (inverted + degenerate) before and after.
    """
    bad = _to_repair(_inverted_faces(x, faces, tgt, I, weights))
    n0 = int(bad.sum())
    if n0 == 0:
        return x, I, 0, 0
    if L is None:
        L = uniform_laplacian(len(x), faces)
    x = x.copy()
    I = I.copy()
    adj = vertex_adjacency(len(x), faces)
    ring = 1
    for _ in range(max_rounds):
        sel = np.zeros(len(x), bool)
        sel[faces[bad].ravel()] = True
        for _ in range(ring):  # grow the neighbourhood that is relaxed
            sel = (adj @ sel.astype(np.float64) > 0) | sel
        idx = np.flatnonzero(sel)
        Ls = L[idx]
        for _ in range(5):
            x[idx] += lamb * (Ls @ x)
        _, I[idx], x[idx] = tgt.closest(x[idx])
        bad = _to_repair(_inverted_faces(x, faces, tgt, I, weights))
        if not bad.any():
            break
        ring = min(ring + 1, 6)
    return x, I, n0, int(bad.sum())


def _shrinkwrap(x0, faces, tgt: _Surface, n_iter=6, n_smooth=5, lamb=0.5, L=None):
    """Closest-point projection alternated with a Laplacian relaxation of the displacement.

    Relaxing the displacement ``x - x0`` (not the positions) keeps the reference's own
    triangle shapes: the mesh slides on the target as a whole instead of drifting towards
    uniform triangles, so the UV correspondence is preserved as well as the target allows.
    Returns the positions (on the target) and their closest target faces.
    """
    if L is None:
        L = uniform_laplacian(len(x0), faces)
    _, I, x = tgt.closest(x0)
    for k in range(n_iter):
        d = x - x0
        for _ in range(n_smooth):
            d = d + lamb * (L @ d)
        y = x0 + d
        if k < n_iter - 1:
            # intermediate rounds: project onto the tangent plane of the face found last
            # time (the relaxation moves vertices by a fraction of an edge); the last round
            # is an exact closest-point query, so the result lies on the target
            n = tgt.face_normals[I]
            p = tgt.V[tgt.F[I, 0]]
            x = y - np.einsum("pi,pi->p", y - p, n)[:, None] * n
        else:
            _, I, x = tgt.closest(y)
    return x, I
