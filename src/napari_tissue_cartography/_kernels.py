"""Compiled hot loops of the projection stage, each with a plain numpy reference.

The numba kernels (``*_kernel``) do the work; the ``*_reference`` functions compute the same
thing with vectorised numpy, slowly but obviously, and the tests compare the two.

UV grids are described by an affine map from pixel index to UV coordinate::

    u = au * j + bu        (column j)
    v = av * i + bv        (row i, av < 0: row 0 at the top)

so that the kernels do not need to know the grid convention (see :func:`grid_affine`).

Conventions: ``corner_uv`` is (F, 3, 2) float64 (the UV of each face corner), ``corner_values``
is (F, 3, K) float64 (a K-vector per face corner, e.g. positions and normals), outputs are
(K, H, W) arrays initialised to NaN by the caller.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = [
    "grid_affine",
    "rasterize_kernel",
    "boundary_band_kernel",
    "sample_kernel",
    "rasterize_reference",
    "boundary_band_reference",
    "sample_reference",
    "douglas_peucker_kernel",
    "douglas_peucker_reference",
]

from ._grid import INSIDE_TOL, OVERLAP_TOL, grid_affine  # noqa: F401 -- used by the kernels; grid_affine re-exported


@njit(cache=True, inline="always")
def _bary(u, v, u0, v0, u1, v1, u2, v2, inv_d):
    l1 = ((u - u0) * (v2 - v0) - (u2 - u0) * (v - v0)) * inv_d
    l2 = ((u1 - u0) * (v - v0) - (u - u0) * (v1 - v0)) * inv_d
    return 1.0 - l1 - l2, l1, l2


@njit(cache=True)
def _index_range(lo, hi, a, b, n, margin):
    """Pixel indices k with a*k + b in [lo, hi] (a may be negative), widened by margin, clipped."""
    if a == 0.0:
        if b >= lo - 1e-12 and b <= hi + 1e-12:
            return 0, n - 1
        return 0, -1
    k0 = (lo - b) / a
    k1 = (hi - b) / a
    if k0 > k1:
        k0, k1 = k1, k0
    s = max(int(np.floor(k0)) - margin, 0)
    e = min(int(np.ceil(k1)) + margin, n - 1)
    return s, e


@njit(cache=True, inline="always")
def _scan_range(c, s, ja, jb):
    """Columns j in [ja, jb] where c + s*j >= -INSIDE_TOL, widened by one for rounding."""
    t = -INSIDE_TOL - c
    if s > 0:
        lo = t / s
        if lo > jb + 1:
            return 1, 0
        ja = max(ja, int(np.floor(lo)) - 1)
    elif s < 0:
        hi = t / s
        if hi < ja - 1:
            return 1, 0
        jb = min(jb, int(np.ceil(hi)) + 1)
    elif c < -INSIDE_TOL:
        return 1, 0
    return ja, jb


# Work (pixels, or samples) from which the kernels run on all threads. Below it one thread is
# faster: waking a thread pool costs milliseconds on a loaded machine, and live vertex shading
# calls these kernels many times a second.
PARALLEL_MIN_PIXELS = 1 << 20
PARALLEL_MIN_SAMPLES = 1 << 22


def _use_threads(work: int, threshold: int, parallel) -> bool:
    if parallel is None:
        from numba import get_num_threads

        return work >= threshold and get_num_threads() > 1
    return bool(parallel)


def rasterize_kernel(corner_uv, corner_values, face_ok, au, bu, av, bv, out, face_id, renorm_from, parallel=None):
    """Rasterise UV triangles; each covered pixel gets the barycentric mix of corner values.

    Faces are drawn in index order and a pixel keeps the first face that covers it, so on
    overlaps the lowest face index wins (deterministic). The grid is cut into bands of rows;
    each band draws, in face order, the faces that reach into it, so the result does not
    depend on the number of threads. A scanline per row limits the work to the columns inside
    each triangle.

    Parameters
    ----------
    corner_uv : (F, 3, 2) float64
    corner_values : (F, 3, K) float64
    face_ok : (F,) bool
        Faces to draw (False: no UV).
    au, bu, av, bv : float
        Grid affine map, see :func:`grid_affine`.
    out : (K, H, W) float array
        Overwritten: NaN where no face covers the pixel.
    face_id : (H, W) int32
        Overwritten: index of the covering face, -1 where none.
    renorm_from : int
        Components ``renorm_from:renorm_from+3`` are rescaled to unit length (normals);
        -1 for none.
    parallel : bool, optional
        Bands on all threads; default: when the grid has at least ``PARALLEL_MIN_PIXELS``.

    Returns
    -------
    n_overlap : int
        Pixels that lie strictly inside two or more triangles.
    """
    h, w = out.shape[1], out.shape[2]
    n_bands = min(h, 64)
    box, band_start, band_faces = _raster_prepare(corner_uv, face_ok, au, bu, av, bv, h, w, n_bands)
    args = (corner_uv, corner_values, box, band_start, band_faces, au, bu, av, bv, out, face_id, renorm_from)
    if _use_threads(h * w, PARALLEL_MIN_PIXELS, parallel):
        return int(_raster_parallel(n_bands, *args))
    return int(_raster_serial(n_bands, *args))


@njit(cache=True)
def _raster_prepare(corner_uv, face_ok, au, bu, av, bv, h, w, n_bands):
    """Pixel box of each face and, per band of rows, the faces reaching into it (in order)."""
    nf = corner_uv.shape[0]
    box = np.empty((nf, 4), np.int64)
    row_band = np.empty(h, np.int64)
    for band in range(n_bands):
        for i in range(band * h // n_bands, (band + 1) * h // n_bands):
            row_band[i] = band
    count = np.zeros(n_bands + 1, np.int64)
    for f in range(nf):
        u0 = corner_uv[f, 0, 0]
        v0 = corner_uv[f, 0, 1]
        u1 = corner_uv[f, 1, 0]
        v1 = corner_uv[f, 1, 1]
        u2 = corner_uv[f, 2, 0]
        v2 = corner_uv[f, 2, 1]
        d = (u1 - u0) * (v2 - v0) - (u2 - u0) * (v1 - v0)
        i0, i1 = _index_range(min(v0, v1, v2), max(v0, v1, v2), av, bv, h, 1)
        j0, j1 = _index_range(min(u0, u1, u2), max(u0, u1, u2), au, bu, w, 1)
        if not face_ok[f] or d == 0.0 or i0 > i1 or j0 > j1:
            box[f, 0] = 0
            box[f, 1] = -1
            continue
        box[f, 0] = i0
        box[f, 1] = i1
        box[f, 2] = j0
        box[f, 3] = j1
        for band in range(row_band[i0], row_band[i1] + 1):
            count[band + 1] += 1
    band_start = np.cumsum(count)
    band_faces = np.empty(band_start[-1], np.int64)
    fill = band_start[:-1].copy()
    for f in range(nf):
        if box[f, 1] < box[f, 0]:
            continue
        for band in range(row_band[box[f, 0]], row_band[box[f, 1]] + 1):
            band_faces[fill[band]] = f
            fill[band] += 1
    return box, band_start, band_faces


@njit(cache=True)
def _raster_band(band, n_bands, corner_uv, corner_values, box, band_start, band_faces, au, bu, av, bv, out,
                 face_id, renorm_from):
    """Draw one band of rows; returns its count of overlapping pixels."""
    k_dim = corner_values.shape[2]
    h = out.shape[1]
    w = out.shape[2]
    r0 = band * h // n_bands
    r1 = (band + 1) * h // n_bands  # exclusive
    for i in range(r0, r1):
        for j in range(w):
            face_id[i, j] = -1
    n_overlap = 0
    for q in range(band_start[band], band_start[band + 1]):
        f = band_faces[q]
        ia = max(box[f, 0], r0)
        ib = min(box[f, 1], r1 - 1)
        u0 = corner_uv[f, 0, 0]
        v0 = corner_uv[f, 0, 1]
        u1 = corner_uv[f, 1, 0]
        v1 = corner_uv[f, 1, 1]
        u2 = corner_uv[f, 2, 0]
        v2 = corner_uv[f, 2, 1]
        inv_d = 1.0 / ((u1 - u0) * (v2 - v0) - (u2 - u0) * (v1 - v0))
        for i in range(ia, ib + 1):
            v = av * i + bv
            # scanline: the barycentrics are affine in j, l_k = c_k + s_k * j; keep the
            # columns where all three are >= -INSIDE_TOL (then test each pixel anyway)
            c0_, c1_, c2_ = _bary(bu, v, u0, v0, u1, v1, u2, v2, inv_d)
            e0_, e1_, e2_ = _bary(bu + au, v, u0, v0, u1, v1, u2, v2, inv_d)
            ja, jb = _scan_range(c0_, e0_ - c0_, box[f, 2], box[f, 3])
            ja2, jb2 = _scan_range(c1_, e1_ - c1_, ja, jb)
            ja, jb = _scan_range(c2_, e2_ - c2_, ja2, jb2)
            for j in range(ja, jb + 1):
                u = au * j + bu
                l0, l1, l2 = _bary(u, v, u0, v0, u1, v1, u2, v2, inv_d)
                if l0 < -INSIDE_TOL or l1 < -INSIDE_TOL or l2 < -INSIDE_TOL:
                    continue
                g = face_id[i, j]
                if g >= 0:
                    if min(l0, l1, l2) > OVERLAP_TOL:
                        gu0 = corner_uv[g, 0, 0]
                        gv0 = corner_uv[g, 0, 1]
                        gu1 = corner_uv[g, 1, 0]
                        gv1 = corner_uv[g, 1, 1]
                        gu2 = corner_uv[g, 2, 0]
                        gv2 = corner_uv[g, 2, 1]
                        gd = (gu1 - gu0) * (gv2 - gv0) - (gu2 - gu0) * (gv1 - gv0)
                        m0, m1, m2 = _bary(u, v, gu0, gv0, gu1, gv1, gu2, gv2, 1.0 / gd)
                        if min(m0, m1, m2) > OVERLAP_TOL:
                            n_overlap += 1
                    continue
                face_id[i, j] = f
                for k in range(k_dim):
                    out[k, i, j] = (
                        l0 * corner_values[f, 0, k] + l1 * corner_values[f, 1, k] + l2 * corner_values[f, 2, k]
                    )
                if renorm_from >= 0:
                    r = renorm_from
                    a = np.float64(out[r, i, j])
                    b = np.float64(out[r + 1, i, j])
                    c = np.float64(out[r + 2, i, j])
                    nrm = np.sqrt(a * a + b * b + c * c)
                    if nrm > 0:
                        out[r, i, j] = a / nrm
                        out[r + 1, i, j] = b / nrm
                        out[r + 2, i, j] = c / nrm
    for i in range(r0, r1):  # NaN where nothing was drawn
        for j in range(w):
            if face_id[i, j] < 0:
                for k in range(k_dim):
                    out[k, i, j] = np.nan
    return n_overlap


@njit(cache=True, parallel=True)
def _raster_parallel(n_bands, corner_uv, corner_values, box, band_start, band_faces, au, bu, av, bv, out,
                     face_id, renorm_from):
    counts = np.zeros(n_bands, np.int64)
    for band in prange(n_bands):
        counts[band] = _raster_band(band, n_bands, corner_uv, corner_values, box, band_start, band_faces,
                                    au, bu, av, bv, out, face_id, renorm_from)
    return counts.sum()


@njit(cache=True)
def _raster_serial(n_bands, corner_uv, corner_values, box, band_start, band_faces, au, bu, av, bv, out,
                   face_id, renorm_from):
    n = 0
    for band in range(n_bands):
        n += _raster_band(band, n_bands, corner_uv, corner_values, box, band_start, band_faces,
                          au, bu, av, bv, out, face_id, renorm_from)
    return n


@njit(cache=True)
def boundary_band_kernel(edge_uv, edge_values, au, bu, av, bv, max_d2, out, face_id, best_d2):
    """btc's boundary band: uncovered pixels within ``sqrt(max_d2)`` UV of a boundary edge.

    Each such pixel takes the value at the closest point of the closest boundary edge (linear
    interpolation of the edge's two corner values), as btc's closest-point bake does.

    Parameters
    ----------
    edge_uv : (E, 2, 2) float64
        UV of both ends of each boundary edge of the UV layout.
    edge_values : (E, 2, K) float64
        Corner values at both ends.
    max_d2 : float
        Squared UV distance threshold (btc: 1e-4); pixels at distance² <= max_d2 are filled.
    out : (K, H, W) float array
    face_id : (H, W) int32
        Coverage from :func:`rasterize_kernel`; pixels >= 0 are left alone.
    best_d2 : (H, W) float64, +inf on entry
        Squared distance of the best edge so far (scratch).

    Returns
    -------
    n_band : int
        Number of band pixels written at least once.
    """
    ne = edge_uv.shape[0]
    k_dim = edge_values.shape[2]
    h = out.shape[1]
    w = out.shape[2]
    r = np.sqrt(max_d2)
    n_band = 0
    for e in range(ne):
        ua = edge_uv[e, 0, 0]
        va = edge_uv[e, 0, 1]
        ub = edge_uv[e, 1, 0]
        vb = edge_uv[e, 1, 1]
        du = ub - ua
        dv = vb - va
        ll = du * du + dv * dv
        j0, j1 = _index_range(min(ua, ub) - r, max(ua, ub) + r, au, bu, w, 1)
        i0, i1 = _index_range(min(va, vb) - r, max(va, vb) + r, av, bv, h, 1)
        for i in range(i0, i1 + 1):
            v = av * i + bv
            for j in range(j0, j1 + 1):
                if face_id[i, j] >= 0:
                    continue
                u = au * j + bu
                if ll > 0:
                    t = ((u - ua) * du + (v - va) * dv) / ll
                    t = min(max(t, 0.0), 1.0)
                else:
                    t = 0.0
                pu = ua + t * du - u
                pv = va + t * dv - v
                d2 = pu * pu + pv * pv
                if d2 <= max_d2 and d2 < best_d2[i, j]:
                    if best_d2[i, j] == np.inf:
                        n_band += 1
                    best_d2[i, j] = d2
                    for k in range(k_dim):
                        out[k, i, j] = (1.0 - t) * edge_values[e, 0, k] + t * edge_values[e, 1, k]
    return n_band


@njit(cache=True, inline="always")
def _axis(q, n, order):
    """Lower index and weight along one axis; index -1 when outside [0, n-1]."""
    if not (q >= 0.0 and q <= n - 1):  # also catches NaN
        return -1, 0.0
    if order == 0:
        return int(np.floor(q + 0.5)), 0.0
    i0 = int(np.floor(q))
    if i0 >= n - 1:
        i0 = n - 2 if n >= 2 else 0
    f = q - i0
    if n == 1:
        f = 0.0
    return i0, f


def sample_kernel(vol, positions, normals, offsets, spacing, order, out, parallel=None):
    """Sample a 3D volume at ``(position + offset * n̂) / spacing`` for every pixel and layer.

    Trilinear (``order=1``) or nearest (``order=0``) interpolation; NaN where the point is
    outside ``[0, n-1]`` along any axis or the pixel's position is NaN. The normal is rescaled
    to unit length here, so un-normalised (btc) normals give the same sample points as btc.

    Parameters
    ----------
    vol : (Z, Y, X) array, any real dtype
    positions, normals : (3, H, W) float arrays, µm
    offsets : (L,) float64, µm
    spacing : (3,) float64, µm per voxel
    order : int, 0 or 1
    out : (L, H, W) float32, written in place
    parallel : bool, optional
        Rows on all threads; default: from ``PARALLEL_MIN_SAMPLES`` samples on.
    """
    h = positions.shape[1]
    inv = 1.0 / np.asarray(spacing, dtype=np.float64)
    threads = _use_threads(h * positions.shape[2] * len(offsets), PARALLEL_MIN_SAMPLES, parallel)
    n_bands = min(h, 64)
    if order == 1 and min(vol.shape) >= 2:
        if threads:
            _trilinear_parallel(n_bands, vol, positions, normals, offsets, inv, out)
        else:
            _trilinear_serial(vol, positions, normals, offsets, inv, out)
    elif threads:
        _generic_parallel(n_bands, vol, positions, normals, offsets, spacing, order, out)
    else:
        _generic_serial(vol, positions, normals, offsets, spacing, order, out)


# no "nnan"/"ninf" fast-math flags: NaN positions must stay NaN
@njit(cache=True, fastmath={"contract", "arcp", "nsz"})
def _trilinear_row(i, vol, positions, normals, offsets, inv, out):
    """One row of the trilinear fast path (every axis at least 2 voxels long)."""
    nz, ny, nx = vol.shape
    w = positions.shape[2]
    nl = offsets.shape[0]
    isz, isy, isx = inv[0], inv[1], inv[2]
    for j in range(w):
        pz = np.float64(positions[0, i, j])
        if pz != pz:  # outside the layout
            for li in range(nl):
                out[li, i, j] = np.nan
            continue
        py = np.float64(positions[1, i, j])
        px = np.float64(positions[2, i, j])
        a = np.float64(normals[0, i, j])
        b = np.float64(normals[1, i, j])
        c = np.float64(normals[2, i, j])
        nn = np.sqrt(a * a + b * b + c * c)
        if nn > 0:
            a /= nn
            b /= nn
            c /= nn
        for li in range(nl):
            o = offsets[li]
            qz = (pz + o * a) * isz
            qy = (py + o * b) * isy
            qx = (px + o * c) * isx
            if not (qz >= 0 and qz <= nz - 1 and qy >= 0 and qy <= ny - 1 and qx >= 0 and qx <= nx - 1):
                out[li, i, j] = np.nan
                continue
            iz = min(int(qz), nz - 2)  # int() is floor for q >= 0; q = n-1 uses the last cell
            iy = min(int(qy), ny - 2)
            ix = min(int(qx), nx - 2)
            fz = qz - iz
            fy = qy - iy
            fx = qx - ix
            v000 = np.float64(vol[iz, iy, ix])
            v010 = np.float64(vol[iz, iy + 1, ix])
            v100 = np.float64(vol[iz + 1, iy, ix])
            v110 = np.float64(vol[iz + 1, iy + 1, ix])
            c00 = v000 + fx * (vol[iz, iy, ix + 1] - v000)
            c01 = v010 + fx * (vol[iz, iy + 1, ix + 1] - v010)
            c10 = v100 + fx * (vol[iz + 1, iy, ix + 1] - v100)
            c11 = v110 + fx * (vol[iz + 1, iy + 1, ix + 1] - v110)
            c0 = c00 + fy * (c01 - c00)
            c1 = c10 + fy * (c11 - c10)
            out[li, i, j] = c0 + fz * (c1 - c0)


@njit(cache=True, parallel=True)
def _trilinear_parallel(n_bands, vol, positions, normals, offsets, inv, out):
    h = positions.shape[1]
    for band in prange(n_bands):
        for i in range(band, h, n_bands):  # interleaved rows: layouts are uneven top to bottom
            _trilinear_row(i, vol, positions, normals, offsets, inv, out)


@njit(cache=True)
def _trilinear_serial(vol, positions, normals, offsets, inv, out):
    for i in range(positions.shape[1]):
        _trilinear_row(i, vol, positions, normals, offsets, inv, out)


@njit(cache=True)
def _generic_row(i, vol, positions, normals, offsets, spacing, order, out):
    """One row of :func:`sample_kernel` for any order and any axis length (also 1)."""
    nz, ny, nx = vol.shape
    w = positions.shape[2]
    nl = offsets.shape[0]
    sz, sy, sx = spacing[0], spacing[1], spacing[2]
    for j in range(w):
        pz = np.float64(positions[0, i, j])
        py = np.float64(positions[1, i, j])
        px = np.float64(positions[2, i, j])
        nz_ = np.float64(normals[0, i, j])
        ny_ = np.float64(normals[1, i, j])
        nx_ = np.float64(normals[2, i, j])
        nn = np.sqrt(nz_ * nz_ + ny_ * ny_ + nx_ * nx_)
        if nn > 0:
            nz_ /= nn
            ny_ /= nn
            nx_ /= nn
        for li in range(nl):
            o = offsets[li]
            qz = (pz + o * nz_) / sz
            qy = (py + o * ny_) / sy
            qx = (px + o * nx_) / sx
            iz, fz = _axis(qz, nz, order)
            iy, fy = _axis(qy, ny, order)
            ix, fx = _axis(qx, nx, order)
            if iz < 0 or iy < 0 or ix < 0:
                out[li, i, j] = np.nan
                continue
            if order == 0:
                out[li, i, j] = vol[iz, iy, ix]
                continue
            jz = iz + 1 if nz > 1 else iz
            jy = iy + 1 if ny > 1 else iy
            jx = ix + 1 if nx > 1 else ix
            c00 = (1.0 - fx) * vol[iz, iy, ix] + fx * vol[iz, iy, jx]
            c01 = (1.0 - fx) * vol[iz, jy, ix] + fx * vol[iz, jy, jx]
            c10 = (1.0 - fx) * vol[jz, iy, ix] + fx * vol[jz, iy, jx]
            c11 = (1.0 - fx) * vol[jz, jy, ix] + fx * vol[jz, jy, jx]
            c0 = (1.0 - fy) * c00 + fy * c01
            c1 = (1.0 - fy) * c10 + fy * c11
            out[li, i, j] = (1.0 - fz) * c0 + fz * c1


@njit(cache=True, parallel=True)
def _generic_parallel(n_bands, vol, positions, normals, offsets, spacing, order, out):
    h = positions.shape[1]
    for band in prange(n_bands):
        for i in range(band, h, n_bands):
            _generic_row(i, vol, positions, normals, offsets, spacing, order, out)


@njit(cache=True)
def _generic_serial(vol, positions, normals, offsets, spacing, order, out):
    for i in range(positions.shape[1]):
        _generic_row(i, vol, positions, normals, offsets, spacing, order, out)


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


# -- numpy references ----------------------------------------------------------------------


def rasterize_reference(corner_uv, corner_values, face_ok, h, w, grid, renormalize=None):
    """Numpy version of :func:`rasterize_kernel` (lowest face index wins); returns (out, face_id)."""
    au, bu, av, bv = grid_affine(h, w, grid)
    k_dim = corner_values.shape[2]
    out = np.full((k_dim, h, w), np.nan)
    face_id = np.full((h, w), -1, np.int64)
    u = au * np.arange(w) + bu
    v = av * np.arange(h) + bv
    U, V = np.meshgrid(u, v)
    for f in np.flatnonzero(face_ok):
        (u0, v0), (u1, v1), (u2, v2) = corner_uv[f]
        d = (u1 - u0) * (v2 - v0) - (u2 - u0) * (v1 - v0)
        if d == 0:
            continue
        l1 = ((U - u0) * (v2 - v0) - (u2 - u0) * (V - v0)) / d
        l2 = ((u1 - u0) * (V - v0) - (U - u0) * (v1 - v0)) / d
        l0 = 1 - l1 - l2
        m = (l0 >= -INSIDE_TOL) & (l1 >= -INSIDE_TOL) & (l2 >= -INSIDE_TOL) & (face_id < 0)
        face_id[m] = f
        lam = np.stack([l0[m], l1[m], l2[m]], axis=1)  # (n, 3)
        out[:, m] = (lam @ corner_values[f]).T
    if renormalize is not None:
        r = renormalize
        n = out[r : r + 3]
        out[r : r + 3] = n / np.linalg.norm(n, axis=0)
    return out, face_id


def boundary_band_reference(edge_uv, edge_values, h, w, grid, max_d2, out, face_id):
    """Numpy version of :func:`boundary_band_kernel`: brute force over all edges, in place."""
    au, bu, av, bv = grid_affine(h, w, grid)
    ii, jj = np.nonzero(face_id < 0)
    if len(ii) == 0 or len(edge_uv) == 0:
        return
    q = np.stack([au * jj + bu, av * ii + bv], axis=1)  # (n, 2)
    a = edge_uv[:, 0]  # (E, 2)
    d = edge_uv[:, 1] - a
    ll = (d**2).sum(1)
    t = np.einsum("nek,ek->ne", q[:, None, :] - a[None], d) / np.where(ll > 0, ll, 1.0)
    t = np.clip(np.where(ll > 0, t, 0.0), 0.0, 1.0)
    p = a[None] + t[..., None] * d[None]
    d2 = ((p - q[:, None, :]) ** 2).sum(-1)
    e = np.argmin(d2, axis=1)
    n = np.arange(len(q))
    keep = d2[n, e] <= max_d2
    te = t[n, e][keep]
    vals = (1 - te)[:, None] * edge_values[e[keep], 0] + te[:, None] * edge_values[e[keep], 1]
    out[:, ii[keep], jj[keep]] = vals.T


def sample_reference(vol, positions, normals, offsets, spacing):
    """Trilinear sampling with ``scipy.ndimage.map_coordinates(order=1)``, NaN outside.

    Same meaning as :func:`sample_kernel`; returns (L, H, W) float64.
    """
    from scipy.ndimage import map_coordinates

    vol = np.asarray(vol, dtype=np.float64)
    p = np.asarray(positions, np.float64)
    n = np.asarray(normals, np.float64)
    n = n / np.linalg.norm(n, axis=0)
    shape = np.asarray(vol.shape)[:, None, None]
    sp = np.asarray(spacing, np.float64)[:, None, None]
    res = []
    for o in np.asarray(offsets, np.float64):
        q = (p + o * n) / sp
        inside = np.all((q >= 0) & (q <= shape - 1), axis=0)
        qq = np.where(np.isfinite(q), q, 0.0)
        val = map_coordinates(vol, qq.reshape(3, -1), order=1, mode="nearest").reshape(q.shape[1:])
        res.append(np.where(inside, val, np.nan))
    return np.stack(res)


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
