"""Height maps: an open sheet from the per-column position of the signal along one axis.

The approach of LocalZProjector (Herbert et al. 2021): for every column of the volume along
``axis`` (after binning the other two axes) find where the signal is, as the maximum of a local
mean, the maximum of a local standard deviation (in-focus texture), or the first crossing of a
threshold; median-filter the height field, optionally regularise it with a smoothness prior,
and mesh it as a grid. The mesh is open (a disk), carries a UV map along the axis (the
projection image is the slice seen along ``axis``: rows along the first remaining axis,
columns along the second, row 0 at the lowest index as in a napari slice), and its normals
point towards increasing ``axis`` (``facing="+"``) or decreasing (``facing="-"``).
"""

from __future__ import annotations

import numpy as np

from .._validate import as_finite_real, as_int, channel_array, check_alloc, check_finite
from ..errors import InputError
from ..types import Mesh

__all__ = ["height_map"]

_METHODS = ("max_mean", "max_std", "threshold")


def _bin_lateral(d: np.ndarray, b: int):
    """Block means over ``b × b`` lateral blocks of (N, A, B) data; partial blocks at the end
    average the voxels they have. Returns the binned data and each block's centre index."""
    n, a, bb = d.shape
    na, nb = -(-a // b), -(-bb // b)
    if b == 1:
        return d, np.arange(a, dtype=float), np.arange(bb, dtype=float)
    pa, pb = na * b - a, nb * b - bb
    padded = np.pad(d, ((0, 0), (0, pa), (0, pb)))
    ones = np.pad(np.ones((a, bb), np.float32), ((0, pa), (0, pb)))
    s = padded.reshape(n, na, b, nb, b).sum(axis=(2, 4))
    cnt = ones.reshape(na, b, nb, b).sum(axis=(1, 3))
    def centres(length, nblocks):
        start = np.arange(nblocks) * b
        stop = np.minimum(start + b, length)
        return 0.5 * (start + stop - 1)
    return s / cnt[None], centres(a, na), centres(bb, nb)


def _subvoxel_peak(f: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Parabolic refinement of the argmax ``idx`` of ``f`` along axis 0 (kept within ±0.5)."""
    n = f.shape[0]
    i = np.clip(idx, 1, n - 2)
    take = lambda k: np.take_along_axis(f, k[None], axis=0)[0]  # noqa: E731
    fm, f0, fp = take(i - 1), take(i), take(i + 1)
    den = fm - 2 * f0 + fp
    with np.errstate(invalid="ignore", divide="ignore"):
        delta = np.where(den < 0, 0.5 * (fm - fp) / den, 0.0)
    delta = np.clip(np.nan_to_num(delta), -0.5, 0.5)
    inner = (idx >= 1) & (idx <= n - 2)
    return idx + np.where(inner, delta, 0.0)


def _first_crossing(f: np.ndarray, thr: float, from_end: str):
    """Sub-voxel index of the first crossing of ``thr`` along axis 0 (from the low or high
    end) and a mask of the columns that cross."""
    above = f > thr
    if from_end == "high":
        above = above[::-1]
        f = f[::-1]
    n = f.shape[0]
    hit = above.any(axis=0)
    k = np.argmax(above, axis=0)  # first index above
    km = np.maximum(k - 1, 0)
    f1 = np.take_along_axis(f, k[None], 0)[0]
    f0 = np.take_along_axis(f, km[None], 0)[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where((k > 0) & (f1 != f0), (thr - f0) / (f1 - f0), 1.0)
    pos = km + np.clip(t, 0.0, 1.0)
    pos = np.where(k == 0, 0.0, pos)
    if from_end == "high":
        pos = (n - 1) - pos
    return pos, hit


def _grid_laplacian(a: int, b: int):
    """(a·b, a·b) 4-neighbour graph Laplacian of a grid (positive semi-definite, CSR)."""
    import scipy.sparse as sp

    idx = np.arange(a * b).reshape(a, b)
    i = np.concatenate([idx[:-1, :].ravel(), idx[:, :-1].ravel()])
    j = np.concatenate([idx[1:, :].ravel(), idx[:, 1:].ravel()])
    A = sp.csr_matrix((np.ones(len(i)), (i, j)), shape=(a * b, a * b))
    A = A + A.T
    return (sp.diags(np.asarray(A.sum(1)).ravel()) - A).tocsr()


def _sheet_cells(keep: np.ndarray):
    """Grid cells (between 2×2 kept columns) forming a disk: the largest 4-connected piece,
    holes filled, diagonal pinches (two cells meeting at one corner only) removed. None if
    no cell is left."""
    from scipy import ndimage as ndi

    cells = keep[:-1, :-1] & keep[1:, :-1] & keep[:-1, 1:] & keep[1:, 1:]
    for _ in range(100):
        lab, nlab = ndi.label(cells)
        if nlab == 0:
            return None
        cells = lab == (1 + int(np.argmax(np.bincount(lab.ravel())[1:])))
        cells = ndi.binary_fill_holes(cells)
        a, b = cells[:-1, :-1], cells[1:, 1:]
        c, d = cells[:-1, 1:], cells[1:, :-1]
        pinch = (a & b & ~c & ~d) | (c & d & ~a & ~b)
        if not pinch.any():
            return cells
        # fill the pinch: add the two missing cells of each pinched 2×2 window
        ii, jj = np.nonzero(pinch)
        cells[ii, jj] = True
        cells[ii + 1, jj + 1] = True
        cells[ii, jj + 1] = True
        cells[ii + 1, jj] = True
    return cells


def _grid_faces(a: int, b: int, keep: np.ndarray, cells=None) -> np.ndarray:
    """Two triangles per grid cell whose four corners are all kept, or per cell of ``cells``
    (row-major vertex ids)."""
    idx = np.arange(a * b).reshape(a, b)
    p00, p01 = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    p10, p11 = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    k = keep.ravel()
    ok = k[p00] & k[p01] & k[p10] & k[p11] if cells is None else cells.ravel()
    f = np.concatenate([np.stack([p00, p10, p11], 1)[ok], np.stack([p00, p11, p01], 1)[ok]])
    return f


def height_map(
    volume,
    *,
    axis: int = 0,
    method: str = "max_mean",
    channel=0,
    spacing=None,
    sigma_um=None,
    bin: int = 1,  # noqa: A002 - LocalZProjector's name
    median: int = 3,
    smoothness: float = 0.0,
    threshold=None,
    from_end: str = "low",
    min_contrast: float = 0.0,
    facing: str = "+",
    return_info: bool = False,
):
    """Open surface at the per-column position of the signal along ``axis``.

    Parameters
    ----------
    volume : Volume or array_like
        (C, Z, Y, X) or (Z, Y, X) intensities; a plain array takes ``spacing=``.
    axis : {0, 1, 2}
        Axis of the columns (0 = Z: a sheet seen from above).
    method : {"max_mean", "max_std", "threshold"}
        Position of the signal in a column: the maximum of the local (Gaussian) mean, the
        maximum of the local standard deviation (in-focus texture, LocalZProjector's default),
        or the first crossing of ``threshold`` seen from ``from_end``.
    channel : int or str
        Channel of a multichannel volume.
    spacing : (3,) float, optional
        µm per voxel (Z, Y, X); overrides the Volume's.
    sigma_um : float, optional
        Size of the local window (Gaussian sigma, µm, the same along every axis, at least half
        a voxel). Default: one voxel along ``axis``.
    bin : int, default 1
        Lateral binning (voxels): one mesh vertex per ``bin × bin`` block of columns.
    median : int, default 3
        Size of the median filter of the height field (binned pixels; 1 for none). Removes
        single columns locked onto noise.
    smoothness : float, default 0
        Smoothness prior λ: the height field minimises ``Σ w (h - h₀)² + λ Σ |∇h|²`` (grid
        neighbours), ``w`` the column's contrast scaled to [0, 1]: weak columns follow their
        neighbours. 0: no prior (columns without a position copy their nearest neighbour).
    threshold : float, optional
        Level for ``method="threshold"``, in the channel's units. Default: the midpoint of the
        smoothed data's 1st and 99th percentiles.
    from_end : {"low", "high"}
        For ``method="threshold"``: search from index 0 (``"low"``) or from the far end.
    min_contrast : float in [0, 1), default 0
        Drop columns whose contrast (peak minus column median of the feature, or crossing
        present) is below this fraction of the 95th percentile contrast: the sheet keeps only
        where there is signal (its largest connected piece). 0 keeps every column.
    facing : {"+", "-"}
        Normals towards increasing (``"+"``) or decreasing ``axis``.
    return_info : bool
        Also return a dict: ``height`` (Hb, Wb) µm along ``axis`` (NaN where dropped),
        ``contrast`` (Hb, Wb), ``kept`` (Hb, Wb) bool, ``rows_um`` / ``cols_um`` the lateral
        block centres; for the preview of the height field.

    Returns
    -------
    Mesh
        Open surface (a disk when no column is dropped), µm (Z, Y, X), one vertex per binned
        column, UV per vertex along ``axis``: ``u`` along the second remaining axis, ``v = 1``
        at the first remaining axis's lowest index (so a projection on it looks like the slice
        seen along ``axis``).
    info : dict
        Only with ``return_info=True``.

    Raises
    ------
    InputError
        Bad arguments; a volume with fewer than 2 voxels along a lateral axis after binning
        or 3 along ``axis``; no column with signal.
    """
    from scipy import ndimage as ndi

    data, sp = channel_array(volume, channel, spacing)
    axis = as_int(axis, "axis", lo=0, hi=2)
    if method not in _METHODS:
        raise InputError(f"method: expected one of {_METHODS}, got {method!r}")
    if from_end not in ("low", "high"):
        raise InputError(f"from_end: expected 'low' or 'high', got {from_end!r}")
    if facing not in ("+", "-"):
        raise InputError(f"facing: expected '+' or '-', got {facing!r}")
    b = as_int(bin, "bin", lo=1, expected="a positive integer number of voxels")
    med = as_int(median, "median", lo=1, expected="a positive integer filter size (1: none)")
    lam = as_finite_real(smoothness, "smoothness", "a finite number >= 0", lo=0)
    mc = as_finite_real(min_contrast, "min_contrast", "a fraction in [0, 1)", lo=0, hi=1)
    if mc >= 1:
        raise InputError(f"min_contrast: expected a fraction in [0, 1), got {min_contrast!r}")
    sig = sp[axis] if sigma_um is None else as_finite_real(sigma_um, "sigma_um", "a positive number of µm", lo=0, lo_open=True)
    if data.dtype.kind not in "uifb":
        raise InputError(f"volume: expected real-valued intensities, got dtype {data.dtype}")
    check_alloc(data.size * 4 * 4, "volume", "the height-map work arrays", "bin or crop the volume")
    d = np.moveaxis(np.asarray(data, dtype=np.float32), axis, 0)
    check_finite(d)
    lat = [a for a in range(3) if a != axis]
    n = d.shape[0]
    if n < 3:
        raise InputError(f"volume: {n} voxels along axis {axis}; a height map needs at least 3")
    d, rows, cols = _bin_lateral(d, b)
    ha, wb = d.shape[1:]
    if ha < 2 or wb < 2:
        raise InputError(f"bin: {b} leaves a {ha}×{wb} grid of columns; a sheet needs at least 2×2 (use a smaller bin)")

    # the local window in voxels of the (binned) work array
    s_vox = np.maximum(np.array([sig / sp[axis], sig / (sp[lat[0]] * b), sig / (sp[lat[1]] * b)]), 0.5)
    mean = ndi.gaussian_filter(d, s_vox, mode="nearest")
    if method == "max_std":
        sq = ndi.gaussian_filter(d * d, s_vox, mode="nearest")
        feat = np.sqrt(np.maximum(sq - mean * mean, 0.0))
        del sq
    else:
        feat = mean
    if method == "threshold":
        if threshold is None:
            p1, p99 = np.percentile(feat, [1, 99])
            thr = 0.5 * (p1 + p99)
        else:
            thr = as_finite_real(threshold, "threshold", "a finite number (intensity)")
        pos, hit = _first_crossing(feat, thr, from_end)
        contrast = hit.astype(np.float64)
    else:
        idx = np.argmax(feat, axis=0)
        pos = _subvoxel_peak(feat, idx)
        contrast = (feat.max(axis=0) - np.median(feat, axis=0)).astype(np.float64)
        hit = contrast > 0
    del feat, mean
    if not hit.any():
        raise InputError("volume: no column has signal (constant columns, or the threshold is never crossed)")

    ref = float(np.percentile(contrast[hit], 95)) or 1.0
    w = np.clip(contrast / ref, 0.0, 1.0)
    keep = hit & (w >= mc) if mc > 0 else hit.copy()
    pos = np.where(hit, pos, np.nan)
    if not hit.all():  # fill columns without a position from their nearest neighbour
        _, (ii, jj) = ndi.distance_transform_edt(~hit, return_indices=True)
        pos = pos[ii, jj]
    if med > 1:
        pos = ndi.median_filter(pos, size=med, mode="nearest")
    if lam > 0:
        import scipy.sparse as sps
        from scipy.sparse.linalg import spsolve

        L = _grid_laplacian(ha, wb)
        wv = np.where(hit, w, 0.0).ravel() + 1e-6  # a tiny weight keeps the system regular
        pos = spsolve((sps.diags(wv) + lam * L).tocsc(), wv * pos.ravel()).reshape(ha, wb)
        if not np.all(np.isfinite(pos)):
            from ..errors import ComputationError

            raise ComputationError("height_map: the smoothness solve gave non-finite heights")
    pos = np.clip(pos, 0.0, n - 1.0)
    cells = None
    if mc > 0 or not hit.all():
        cells = _sheet_cells(keep)
        if cells is None:
            raise InputError(f"min_contrast: {mc} leaves fewer than 2×2 neighbouring columns; lower it")
        keep = np.zeros_like(keep)
        keep[:-1, :-1] |= cells
        keep[1:, :-1] |= cells
        keep[:-1, 1:] |= cells
        keep[1:, 1:] |= cells

    # vertices: one per binned column, (axis, row, col) → (Z, Y, X)
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    coords = np.empty((ha * wb, 3))
    coords[:, axis] = pos.ravel() * sp[axis]
    coords[:, lat[0]] = rr.ravel() * sp[lat[0]]
    coords[:, lat[1]] = cc.ravel() * sp[lat[1]]
    faces = _grid_faces(ha, wb, keep, cells)
    if len(faces) == 0:
        raise InputError("min_contrast: fewer than 2×2 neighbouring columns kept; lower min_contrast")
    # orientation: the normal of the first face against the facing direction (a grid is
    # consistently wound, so one test fixes all)
    from .._geometry import face_normals

    nz = face_normals(coords, faces[:1])[0, axis]
    if (nz < 0) == (facing == "+"):
        faces = faces[:, ::-1].copy()
    # UV along the axis: u along the second lateral axis, v = 1 at the first's lowest index
    span_r = max(rows[-1] - rows[0], 1e-12)
    span_c = max(cols[-1] - cols[0], 1e-12)
    uv = np.stack([(cc.ravel() - cols[0]) / span_c, 1.0 - (rr.ravel() - rows[0]) / span_r], axis=1)
    from ..mesh import remove_unreferenced_vertices

    mesh = Mesh(coords, faces, uv=uv, uv_faces=faces.copy(), name="height map")
    if cells is not None:
        mesh = remove_unreferenced_vertices(mesh)[0]
    if not return_info:
        return mesh
    info = {
        "height": np.where(keep, pos * sp[axis], np.nan),
        "contrast": contrast,
        "kept": keep,
        "rows_um": rows * sp[lat[0]],
        "cols_um": cols * sp[lat[1]],
        "axis": axis,
        "method": method,
    }
    return mesh, info
