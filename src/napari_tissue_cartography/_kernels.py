"""The projection stage's hot loops (compiled C, ``_ckernels.c``), each with a numpy reference.

The ``*_kernel`` functions check and convert their arguments at this boundary (dtypes,
C-contiguity) and run the C loops of ``_ckernels.c``, compiled when the package is installed
(no JIT: a fresh process projects at full speed; docs/architecture.md). The ``*_reference``
functions compute the same thing with vectorised numpy, slowly but obviously, and the tests
compare the two.

UV grids are described by an affine map from pixel index to UV coordinate::

    u = au * j + bu        (column j)
    v = av * i + bv        (row i, av < 0: row 0 at the top)

so that the kernels do not need to know the grid convention (see :func:`grid_affine`).

Conventions: ``corner_uv`` is (F, 3, 2) float64 (the UV of each face corner), ``corner_values``
is (F, 3, K) float64 (a K-vector per face corner, e.g. positions and normals), outputs are
(K, H, W) float32 or float64 arrays, overwritten.
"""

from __future__ import annotations

import numpy as np

from . import _clib
from ._grid import INSIDE_TOL, OVERLAP_TOL, grid_affine  # noqa: F401 -- grid_affine re-exported

__all__ = [
    "grid_affine",
    "rasterize_kernel",
    "boundary_band_kernel",
    "sample_kernel",
    "rasterize_reference",
    "boundary_band_reference",
    "sample_reference",
]

# Work (pixels, or samples) from which the kernels run on all threads. Below it one thread is
# faster: waking a thread pool costs milliseconds on a loaded machine, and live vertex shading
# calls these kernels many times a second.
PARALLEL_MIN_PIXELS = 1 << 20
PARALLEL_MIN_SAMPLES = 1 << 22
# Bands of rows the work is cut into (threads take them in turn, so uneven layouts balance).
N_BANDS = 64

# volume dtype -> code of ntc_sample_rows (VOL_TYPES in _ckernels.c)
_VOL_CODES = {np.dtype(t): k for k, t in enumerate(
    ("uint8", "uint16", "float32", "float64", "int8", "int16", "int32", "uint32", "int64", "uint64"))}


def _use_threads(work: int, threshold: int, parallel) -> bool:
    if parallel is None:
        return work >= threshold and _clib.n_threads() > 1
    return bool(parallel)


def _c(a, dtype) -> np.ndarray:
    """``a`` as a C-contiguous array of ``dtype`` (a view when it already is one)."""
    return np.ascontiguousarray(a, dtype=dtype)


class _Out:
    """A float32/float64 output array as the C code writes it: itself when C-contiguous and
    native, else a scratch copy written back by :meth:`done`."""

    def __init__(self, out: np.ndarray, name: str):
        if out.dtype not in (np.float32, np.float64):
            raise TypeError(f"{name}: expected a float32 or float64 array, got {out.dtype}")
        self.target = out
        direct = out.flags.c_contiguous and out.dtype.isnative and out.flags.writeable
        self.arr = out if direct else np.ascontiguousarray(out, dtype=out.dtype.newbyteorder("="))
        self.f32 = int(self.arr.dtype == np.float32)
        self.ptr = self.arr.ctypes.data

    def done(self) -> None:
        if self.arr is not self.target:
            self.target[...] = self.arr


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
    out : (K, H, W) float32 or float64 array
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
    lib = _clib.lib()
    cuv = _c(corner_uv, np.float64)
    cval = _c(corner_values, np.float64)
    ok = _c(face_ok, np.bool_)
    nf, k_dim = cuv.shape[0], cval.shape[2]
    if cuv.shape != (nf, 3, 2) or cval.shape[:2] != (nf, 3) or ok.shape != (nf,):
        raise ValueError(f"rasterize_kernel: shapes {cuv.shape}, {cval.shape}, {ok.shape} do not match")
    o = _Out(out, "out")
    h, w = o.arr.shape[1], o.arr.shape[2]
    if o.arr.shape[0] != k_dim or face_id.shape != (h, w) or (renorm_from >= 0 and renorm_from + 3 > k_dim):
        raise ValueError(f"rasterize_kernel: out {o.arr.shape}, face_id {face_id.shape}, renorm_from {renorm_from}")
    fid = face_id if (face_id.dtype == np.int32 and face_id.flags.c_contiguous) else np.empty((h, w), np.int32)
    n_bands = min(h, N_BANDS)
    au, bu, av, bv = float(au), float(bu), float(av), float(bv)
    box = np.empty((nf, 4), np.int64)
    count = np.zeros(n_bands + 1, np.int64)
    row_band = np.empty(h, np.int64)
    lib.ntc_raster_boxes(nf, cuv.ctypes.data, ok.ctypes.data, au, bu, av, bv, h, w, n_bands, box.ctypes.data,
                         count.ctypes.data, row_band.ctypes.data)
    band_start = np.cumsum(count)
    band_faces = np.empty(int(band_start[-1]), np.int64)
    fill = band_start[:-1].copy()
    lib.ntc_raster_fill(nf, box.ctypes.data, row_band.ctypes.data, fill.ctypes.data, band_faces.ctypes.data)
    args = (cuv.ctypes.data, cval.ctypes.data, k_dim, box.ctypes.data, band_start.ctypes.data,
            band_faces.ctypes.data, au, bu, av, bv, o.ptr, o.f32, fid.ctypes.data, h, w, int(renorm_from),
            INSIDE_TOL, OVERLAP_TOL)

    def band(b):
        return lib.ntc_raster_band(b, n_bands, *args)

    n = sum(_clib.run_bands(band, n_bands, _use_threads(h * w, PARALLEL_MIN_PIXELS, parallel)))
    o.done()
    if fid is not face_id:
        face_id[...] = fid
    return int(n)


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
    out : (K, H, W) float32 or float64 array
    face_id : (H, W) int32
        Coverage from :func:`rasterize_kernel`; pixels >= 0 are left alone.
    best_d2 : (H, W) float64, +inf on entry
        Squared distance of the best edge so far (scratch, updated).

    Returns
    -------
    n_band : int
        Number of band pixels written at least once.
    """
    lib = _clib.lib()
    euv = _c(edge_uv, np.float64)
    ev = _c(edge_values, np.float64)
    ne, k_dim = euv.shape[0], ev.shape[2]
    o = _Out(out, "out")
    h, w = o.arr.shape[1], o.arr.shape[2]
    if euv.shape != (ne, 2, 2) or ev.shape[:2] != (ne, 2) or o.arr.shape[0] != k_dim or best_d2.shape != (h, w):
        raise ValueError(f"boundary_band_kernel: shapes {euv.shape}, {ev.shape}, {o.arr.shape}, {best_d2.shape}")
    fid = _c(face_id, np.int32)
    best = best_d2 if (best_d2.dtype == np.float64 and best_d2.flags.c_contiguous) else _c(best_d2, np.float64)
    n = lib.ntc_boundary_band(ne, euv.ctypes.data, ev.ctypes.data, k_dim, float(au), float(bu), float(av), float(bv),
                              float(max_d2), o.ptr, o.f32, fid.ctypes.data, best.ctypes.data, h, w)
    o.done()
    if best is not best_d2:
        best_d2[...] = best
    return int(n)


def sample_kernel(vol, positions, normals, offsets, spacing, order, out, parallel=None):
    """Sample a 3D volume at ``(position + offset * n̂) / spacing`` for every pixel and layer.

    Trilinear (``order=1``) or nearest (``order=0``) interpolation; NaN where the point is
    outside ``[0, n-1]`` along any axis or the pixel's position is NaN. The normal is rescaled
    to unit length here, so un-normalised (btc) normals give the same sample points as btc.

    Parameters
    ----------
    vol : (Z, Y, X) array, any real dtype
        Integer and float32/float64 volumes are read as they are; others (bool, float16) are
        converted.
    positions, normals : (3, H, W) float32 or float64 arrays, µm
    offsets : (L,) float64, µm
    spacing : (3,) float64, µm per voxel
    order : int, 0 or 1
    out : (L, H, W) float32 or float64, written in place
    parallel : bool, optional
        Rows on all threads; default: from ``PARALLEL_MIN_SAMPLES`` samples on.
    """
    lib = _clib.lib()
    v = np.asarray(vol)
    if v.dtype == np.bool_:
        v = v.view(np.uint8)
    if v.dtype.newbyteorder("=") not in _VOL_CODES:
        v = v.astype(np.float64 if v.dtype.itemsize > 4 else np.float32)
    v = _c(v, v.dtype.newbyteorder("="))
    if v.ndim != 3:
        raise ValueError(f"sample_kernel: expected a (Z, Y, X) volume, got shape {v.shape}")
    pos_t = np.float32 if (np.asarray(positions).dtype == np.float32 and np.asarray(normals).dtype == np.float32) \
        else np.float64
    pos = _c(positions, pos_t)
    nrm = _c(normals, pos_t)
    offs = _c(offsets, np.float64).reshape(-1)
    sp = _c(spacing, np.float64).reshape(-1)
    o = _Out(out, "out")
    h, w = pos.shape[1], pos.shape[2]
    if pos.shape[0] != 3 or nrm.shape != pos.shape or o.arr.shape != (len(offs), h, w) or sp.shape != (3,):
        raise ValueError(f"sample_kernel: shapes {pos.shape}, {nrm.shape}, {o.arr.shape}, {sp.shape} do not match")
    if order not in (0, 1):
        raise ValueError(f"sample_kernel: order must be 0 or 1, got {order!r}")
    threads = _use_threads(h * w * len(offs), PARALLEL_MIN_SAMPLES, parallel)
    n_bands = min(h, N_BANDS) if threads else 1
    args = (v.ctypes.data, _VOL_CODES[v.dtype], *v.shape, pos.ctypes.data, nrm.ctypes.data,
            int(pos_t == np.float32), h, w, offs.ctypes.data, len(offs), sp.ctypes.data, int(order), o.ptr, o.f32)

    # interleaved rows (band b: rows b, b + n_bands, ...): layouts are uneven top to bottom
    def band(b):
        return lib.ntc_sample_rows(b, n_bands, *args)

    _clib.run_bands(band, n_bands, threads)
    o.done()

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


