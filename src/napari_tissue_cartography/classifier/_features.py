"""Multiscale pixel features for the classifier, computed block by block with a halo.

For every channel and every scale σ (µm, converted per axis with the voxel spacing, so an
anisotropic stack is smoothed isotropically in space), with ``G_σ`` the Gaussian-smoothed
intensity:

* ``intensity``: the raw intensity (once per channel, not per scale);
* ``gaussian``: ``G_σ``;
* ``gradient``: ``|∇G_σ|`` (per µm, central differences of ``G_σ``);
* ``dog``: ``G_prev − G_σ``, ``G_prev`` the next finer scale (the raw intensity for the first);
* ``hessian``: the three eigenvalues (descending) of the Hessian of ``G_σ`` (per µm²);
* ``structure``: the three eigenvalues (descending) of the structure tensor: the outer
  product of the gradient of ``G_prev`` (inner scale), smoothed at σ (outer scale). Local
  texture energy and orientation: the feature that separates textures of equal mean.

With the default scales doubling, the inner scale of the structure tensor and the finer scale
of the difference of Gaussians are σ/2 (ilastik's conventions are close to these).

Every feature of a voxel depends only on the voxels within :func:`halo` of it (Gaussians
truncated at ``TRUNCATE`` σ, one voxel per finite difference), so features computed on a block
read with that halo are exactly those of the whole volume: prediction block by block equals
prediction in one piece, bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["GROUPS", "TRUNCATE", "n_features", "feature_names", "halo", "sigma_voxels", "block_features",
           "iter_block_features"]

#: feature groups in the order they appear per channel and scale (``intensity`` once per channel)
GROUPS = ("intensity", "gaussian", "gradient", "dog", "hessian", "structure")
_PER_SCALE = {"gaussian": 1, "gradient": 1, "dog": 1, "hessian": 3, "structure": 3}

#: Gaussians are truncated at this many σ (scipy's ``truncate``); the halo follows from it
TRUNCATE = 3.0


def sigma_voxels(sigma_um: float, spacing) -> np.ndarray:
    """(3,) σ in voxels along (Z, Y, X) for a σ in µm."""
    return float(sigma_um) / np.asarray(spacing, dtype=np.float64)


def _radius(s_vox: np.ndarray) -> np.ndarray:
    # scipy.ndimage.gaussian_filter's kernel radius for a σ in voxels
    return np.array([int(TRUNCATE * float(s) + 0.5) for s in s_vox], dtype=np.int64)


def halo(sigmas_um, spacing, groups) -> np.ndarray:
    """(3,) voxels of context each side of a block that its features depend on."""
    h = np.zeros(3, np.int64)
    prev = np.zeros(3, np.int64)
    for s in sigmas_um:
        r = _radius(sigma_voxels(s, spacing))
        need = r.copy()
        if "gradient" in groups or "hessian" in groups:
            need = r + 1
        if "structure" in groups:
            need = np.maximum(need, prev + 1 + r)
        h = np.maximum(h, need)
        prev = r
    return h


def n_features(n_channels: int, n_scales: int, groups) -> int:
    per_scale = sum(_PER_SCALE[g] for g in groups if g in _PER_SCALE)
    return n_channels * (int("intensity" in groups) + n_scales * per_scale)


def feature_names(n_channels: int, sigmas_um, groups) -> list[str]:
    """One name per feature, in the column order of :func:`block_features`."""
    names = []
    for c in range(n_channels):
        if "intensity" in groups:
            names.append(f"c{c} intensity")
        for s in sigmas_um:
            for g in GROUPS[1:]:
                if g not in groups:
                    continue
                if _PER_SCALE[g] == 1:
                    names.append(f"c{c} {g} σ={s:g}µm")
                else:
                    names.extend(f"c{c} {g} λ{k} σ={s:g}µm" for k in (1, 2, 3))
    return names


def _diff(a: np.ndarray, axis: int, h: float) -> np.ndarray:
    """Central difference per µm; one-sided half-differences at the array ends (replicated edge)."""
    n = a.shape[axis]
    out = np.zeros_like(a)
    if n < 2:
        return out
    sl = lambda s: tuple(s if i == axis else slice(None) for i in range(a.ndim))  # noqa: E731
    f = np.float32(0.5 / h)
    out[sl(slice(1, -1))] = (a[sl(slice(2, None))] - a[sl(slice(None, -2))]) * f
    out[sl(slice(0, 1))] = (a[sl(slice(1, 2))] - a[sl(slice(0, 1))]) * f
    out[sl(slice(-1, None))] = (a[sl(slice(-1, None))] - a[sl(slice(-2, -1))]) * f
    return out


def _diff2(a: np.ndarray, axis: int, h: float) -> np.ndarray:
    """Second difference per µm² (replicated edge)."""
    n = a.shape[axis]
    out = np.zeros_like(a)
    if n < 2:
        return out
    sl = lambda s: tuple(s if i == axis else slice(None) for i in range(a.ndim))  # noqa: E731
    f = np.float32(1.0 / (h * h))
    if n > 2:
        out[sl(slice(1, -1))] = (a[sl(slice(2, None))] - 2 * a[sl(slice(1, -1))] + a[sl(slice(None, -2))]) * f
    out[sl(slice(0, 1))] = (a[sl(slice(1, 2))] - a[sl(slice(0, 1))]) * f
    out[sl(slice(-1, None))] = (a[sl(slice(-2, -1))] - a[sl(slice(-1, None))]) * f
    return out


@njit(cache=True, parallel=True)
def _eigvalsh3(a00, a11, a22, a01, a02, a12, e0, e1, e2):
    """Eigenvalues (descending) of symmetric 3x3 matrices, closed form (Smith 1961), float64 inside.

    Elementwise and free of reductions, so a voxel's value does not depend on the block it is
    computed in (the bit-exact block equality rests on this).
    """
    n = a00.shape[0]
    for i in prange(n):
        x00 = np.float64(a00[i])
        x11 = np.float64(a11[i])
        x22 = np.float64(a22[i])
        x01 = np.float64(a01[i])
        x02 = np.float64(a02[i])
        x12 = np.float64(a12[i])
        p1 = x01 * x01 + x02 * x02 + x12 * x12
        q = (x00 + x11 + x22) / 3.0
        d0 = x00 - q
        d1 = x11 - q
        d2 = x22 - q
        p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1
        if p2 <= 0.0:
            l0 = q
            l1 = q
            l2 = q
        elif p1 == 0.0:
            # diagonal: sort the three values
            l0 = max(x00, max(x11, x22))
            l2 = min(x00, min(x11, x22))
            l1 = x00 + x11 + x22 - l0 - l2
        else:
            p = np.sqrt(p2 / 6.0)
            b00 = d0 / p
            b11 = d1 / p
            b22 = d2 / p
            b01 = x01 / p
            b02 = x02 / p
            b12 = x12 / p
            r = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02))
            if r <= -1.0:
                c = 0.5
            elif r >= 1.0:
                c = 1.0
            else:
                c = np.cos(np.arccos(r) / 3.0)
            # cos(phi + 2 pi / 3) = -c / 2 - sin(phi) sqrt(3) / 2, phi in [0, pi / 3]
            sn = np.sqrt(max(1.0 - c * c, 0.0))
            l0 = q + 2.0 * p * c
            l2 = q + p * (-c - 1.7320508075688772 * sn)
            l1 = 3.0 * q - l0 - l2
        e0[i] = l0
        e1[i] = l1
        e2[i] = l2


def _eig_columns(comps, core, out, col):
    """Eigenvalues of the symmetric tensor ``comps`` (00, 11, 22, 01, 02, 12) on the core into
    three columns of ``out``."""
    flat = [np.ascontiguousarray(c[core], dtype=np.float32).reshape(-1) for c in comps]
    n = flat[0].shape[0]
    e = [np.empty(n, np.float32) for _ in range(3)]
    _eigvalsh3(*flat, *e)
    for k in range(3):
        out[:, col + k] = e[k]
    return col + 3


def _threads(n_jobs) -> int:
    import os

    n = os.cpu_count() or 1
    return n if n_jobs is None or int(n_jobs) < 1 else min(int(n_jobs), n)


def block_features(ext: np.ndarray, spacing, sigmas_um, groups, core, out=None, n_jobs=None) -> np.ndarray:
    """Features of the core of a block read with its halo.

    Parameters
    ----------
    ext : (C, z, y, x) float32
        The block with its halo (clipped at the volume's faces, where the Gaussians reflect as
        they do on the whole volume).
    spacing : (3,) float
        µm per voxel (Z, Y, X).
    sigmas_um : sequence of float
        Scales, ascending, µm.
    groups : sequence of str
        Feature groups (:data:`GROUPS`).
    core : tuple of 3 slices
        The core within ``ext``.
    out : (N, F) float32 array, optional
        Written in place (e.g. rows of a whole-volume feature cache) and returned.
    n_jobs : int, optional
        Threads for the Gaussians (scipy releases the GIL in them); default every core. The
        values do not depend on it.

    Returns
    -------
    (N, F) float32
        One row per core voxel (C order of the core), columns as :func:`feature_names`.
    """
    sp = np.asarray(spacing, dtype=np.float64)
    C = ext.shape[0]
    shape = tuple(s.stop - s.start for s in core)
    N = int(np.prod(shape))
    F = n_features(C, len(sigmas_um), groups)
    if out is None:
        out = np.empty((N, F), np.float32)
    elif out.shape != (N, F) or out.dtype != np.float32:
        raise ValueError(f"out: expected a ({N}, {F}) float32 array, got {out.shape} {out.dtype}")
    gen = iter_block_features(ext, sp, sigmas_um, groups, core, out, n_jobs)
    while True:
        try:
            next(gen)
        except StopIteration as stop:
            return stop.value


def iter_block_features(ext, spacing, sigmas_um, groups, core, out, n_jobs=None):
    """:func:`block_features` as a generator: yields ``(channel, scale index)`` after each scale
    (a worker can stop there), returns ``out`` filled."""
    from scipy import ndimage as ndi

    sp = np.asarray(spacing, dtype=np.float64)
    F = n_features(ext.shape[0], len(sigmas_um), groups)
    nt = _threads(n_jobs)
    pool = None
    if nt > 1:
        from concurrent.futures import ThreadPoolExecutor

        pool = ThreadPoolExecutor(nt)

    def smooth_all(arrays, sv):
        # the six structure-tensor components are independent: smoothed side by side
        f = lambda a: ndi.gaussian_filter(a, sv, mode="reflect", truncate=TRUNCATE, output=np.float32)  # noqa: E731
        return list(pool.map(f, arrays)) if pool is not None else [f(a) for a in arrays]

    try:
        col = yield from _fill(ext, sp, sigmas_um, groups, core, out, smooth_all)
    finally:
        if pool is not None:
            pool.shutdown()
    assert col == F
    return out


def _fill(ext, sp, sigmas_um, groups, core, out, smooth_all):
    from scipy import ndimage as ndi

    C = ext.shape[0]
    col = 0
    pairs = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
    for c in range(C):
        x = ext[c]
        if "intensity" in groups:
            out[:, col] = x[core].reshape(-1)
            col += 1
        prev = x
        prev_grad = None
        for si, s in enumerate(sigmas_um):
            sv = sigma_voxels(s, sp)
            g = ndi.gaussian_filter(x, sv, mode="reflect", truncate=TRUNCATE, output=np.float32)
            need_grad = "gradient" in groups
            grad = [_diff(g, a, sp[a]) for a in range(3)] if need_grad else None
            for grp in GROUPS[1:]:
                if grp not in groups:
                    continue
                if grp == "gaussian":
                    out[:, col] = g[core].reshape(-1)
                    col += 1
                elif grp == "gradient":
                    mag = np.sqrt(grad[0][core] ** 2 + grad[1][core] ** 2 + grad[2][core] ** 2)
                    out[:, col] = mag.reshape(-1)
                    col += 1
                elif grp == "dog":
                    out[:, col] = (prev[core] - g[core]).reshape(-1)
                    col += 1
                elif grp == "hessian":
                    comps = []
                    for a, b in pairs:
                        if a == b:
                            comps.append(_diff2(g, a, sp[a]))
                        else:
                            comps.append(_diff(_diff(g, a, sp[a]), b, sp[b]))
                    col = _eig_columns(comps, core, out, col)
                elif grp == "structure":
                    pg = prev_grad if prev_grad is not None else [_diff(prev, a, sp[a]) for a in range(3)]
                    comps = smooth_all([pg[a] * pg[b] for a, b in pairs], sv)
                    col = _eig_columns(comps, core, out, col)
            prev = g
            prev_grad = grad
            yield c, si
    return col
