"""Taubin (lambda|mu) smoothing, refused where its parameters would amplify the mesh."""

from __future__ import annotations

import numpy as np

from .._geometry import vertex_adjacency
from .._validate import as_finite_real, as_int
from ..errors import ComputationError, InputError
from ..types import Mesh
from ._cleanup import _boundary_vertex_mask

# Largest per-iteration gain accepted (see _taubin_gain). The classic parameters stay far
# below it (lamb=0.5, mu=-0.53: 1.00085; Taubin's lamb=0.6307, mu=-0.6732: 1.001).
MAX_TAUBIN_GAIN = 1.01


def _taubin_gain(lamb: float, mu: float) -> float:
    """Largest amplification of one Taubin iteration over the Laplacian's spectrum.

    With row-normalised non-negative weights, ``P = D^-1 W`` (``W`` symmetric) has real
    eigenvalues in [-1, 1], so the Laplacian ``I - P`` has frequencies ``k`` in [0, 2]; one
    iteration scales the component of frequency ``k`` by ``f(k) = (1 - lamb k)(1 - mu k)``.
    ``f`` is a downward parabola (``lamb mu < 0``): its largest ``|f|`` on [0, 2] is at an end or
    at its vertex ``k* = (lamb + mu) / (2 lamb mu)``.
    """
    ks = [0.0, 2.0]
    kstar = (lamb + mu) / (2.0 * lamb * mu)
    if 0.0 < kstar < 2.0:
        ks.append(kstar)
    return float(max(abs((1.0 - lamb * k) * (1.0 - mu * k)) for k in ks))


def smooth_taubin(
    mesh: Mesh,
    iterations: int = 10,
    lamb: float = 0.5,
    mu: float = -0.53,
    *,
    weights="uniform",
    fixed_boundary: bool = True,
) -> Mesh:
    """Taubin (lambda|mu) smoothing: removes noise without the shrinkage of plain Laplacian steps.

    Each iteration moves every vertex by ``lamb`` times its Laplacian, then by ``mu``
    (negative, ``|mu|`` slightly above ``lamb``) times the new Laplacian, so low frequencies
    (the shape, its volume) survive and high frequencies (voxel steps) are damped.

    Parameters
    ----------
    mesh : Mesh
    iterations : int
        >= 0.
    lamb, mu : float
        Step sizes, ``lamb > 0 > mu`` (usually ``0 < lamb < -mu``, e.g. 0.5 and -0.53), and
        *stable*: one iteration multiplies the part of the shape at Laplacian frequency ``k``
        (0 to 2) by ``(1 - lamb k)(1 - mu k)``, and its largest magnitude must stay at most
        1.01. Pairs beyond that (e.g. ``lamb=1, mu=-1.1``: x3.2 per iteration at the highest
        frequency; ``lamb=0.5, mu=-2``: x1.56 in the middle) grow the mesh geometrically
        and are refused with an InputError naming the gain rather than run.
    weights : {"uniform", "cotan"}
        Umbrella (neighbour mean) or cotangent weights (from the input geometry, negative
        weights clipped to 0), each normalised per vertex.
    fixed_boundary : bool
        Keep boundary vertices in place (open meshes).

    Returns
    -------
    Mesh
        Same faces (and UVs), new vertex positions.

    Raises
    ------
    InputError
        NaN / non-numeric steps, ``lamb <= 0`` or ``mu >= 0``, an unstable pair, a negative
        iteration count, unknown weights.
    ComputationError
        Non-finite vertices after smoothing (e.g. from non-finite input coordinates).
    """
    lamb = as_finite_real(lamb, "lamb", "a finite step size > 0")
    mu = as_finite_real(mu, "mu", "a finite step size < 0")
    if not (lamb > 0 and mu < 0):
        raise InputError(f"lamb, mu: expected lamb > 0 > mu, got {lamb}, {mu}")
    gain = _taubin_gain(lamb, mu)
    if gain > MAX_TAUBIN_GAIN:
        raise InputError(
            f"lamb, mu: lamb={lamb}, mu={mu} amplify part of the mesh by x{gain:.3g} per iteration "
            f"(at most x{MAX_TAUBIN_GAIN} is stable): the mesh would blow up; use e.g. lamb=0.5, mu=-0.53 "
            "(|(1 - 2 lamb)(1 - 2 mu)| <= 1 and mu only slightly below -lamb)"
        )
    iterations = as_int(iterations, "iterations", lo=0)
    import scipy.sparse as sp

    v = mesh.vertices.copy()
    nv = len(v)
    if weights == "uniform":
        w = vertex_adjacency(nv, mesh.faces)
    elif weights == "cotan":
        import igl

        L = igl.cotmatrix(v, mesh.faces).tocsr()
        w = L - sp.diags(L.diagonal())
        w.data = np.maximum(w.data, 0.0)
        w.eliminate_zeros()
    else:
        raise InputError(f"weights: expected 'uniform' or 'cotan', got {weights!r}")
    deg = np.asarray(w.sum(axis=1)).ravel()
    inv = np.divide(1.0, deg, out=np.zeros_like(deg), where=deg > 0)
    p = sp.diags(inv) @ w  # row-normalised: p @ v is the weighted neighbour mean
    free = (deg > 0)[:, None]
    if fixed_boundary:
        free = free & ~_boundary_vertex_mask(nv, mesh.faces)[:, None]
    for _ in range(iterations):
        for s in (lamb, mu):
            v = v + s * np.where(free, p @ v - v, 0.0)
    if not np.all(np.isfinite(v)):
        raise ComputationError("smooth_taubin: the smoothed vertices are not finite (check the input coordinates)")
    return mesh.copy(vertices=v)
