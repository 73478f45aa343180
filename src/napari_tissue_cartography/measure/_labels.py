"""Measurements on a projection with the distortion corrected: labels, paths; movies frame by frame. (see :mod:`napari_tissue_cartography.measure`)."""

from __future__ import annotations

import os

import numpy as np
from scipy import ndimage as ndi

from ..errors import InputError
from ..types import Mesh, Projection
from ._common import _bilinear, _positions_of
from ._distortion import _cell_weights, _sqrt_det, pixel_jacobian


# --------------------------------------------------------------------------------------------
# corrected measurements
# --------------------------------------------------------------------------------------------
def _check_labels(labels, shape) -> np.ndarray:
    lab = np.asarray(labels)
    if lab.shape != tuple(shape):
        raise InputError(
            f"labels: expected a 2D label image of shape (H, W) = {tuple(shape)} (the projection's "
            f"grid), got shape {lab.shape}"
        )
    if lab.dtype == bool:
        lab = lab.astype(np.int64)
    if not np.issubdtype(lab.dtype, np.integer):
        if not np.all(np.isfinite(lab)) or not np.all(np.mod(lab, 1) == 0):
            raise InputError(f"labels: expected integer labels, got dtype {lab.dtype}")
    lab = lab.astype(np.int64)
    if lab.size and lab.min() < 0:
        raise InputError("labels: negative label values (0 is background, labels are positive ints)")
    return lab


def _unit_normals(projection, pos: np.ndarray, jac: np.ndarray) -> np.ndarray:
    """(3, H, W) unit normals: the projection's when present, else ∂P/∂j × ∂P/∂(-i)."""
    n = None
    if isinstance(projection, Projection) or hasattr(projection, "normals"):
        n = getattr(projection, "normals", None)
    if n is not None:
        n = np.asarray(n, dtype=np.float64)
        if n.shape != pos.shape or not np.isfinite(n).any():
            n = None
    if n is None:
        # orientation of the UV map: u right, v up -> (∂P/∂u × ∂P/∂v) ∝ ∂P/∂j × (-∂P/∂i)
        n = -np.cross(jac[1], jac[0], axis=0)
    ln = np.sqrt((n**2).sum(0))
    with np.errstate(invalid="ignore", divide="ignore"):
        return n / ln


def _contours(mask: np.ndarray, tolerance: float) -> list[np.ndarray]:
    """Closed outlines of a binary mask in pixel (row, col): marching squares at 0.5,
    simplified (Douglas-Peucker, ``tolerance`` px) to remove the pixel staircase."""
    from skimage.measure import find_contours

    cs = find_contours(np.pad(mask.astype(np.float64), 1), 0.5)
    if tolerance > 0:
        from .._polyline import douglas_peucker_kernel  # compiled: skimage's approximate_polygon is 10x slower here

        cs = [c[douglas_peucker_kernel(np.ascontiguousarray(c), float(tolerance))] for c in cs]
    return [c - 1 for c in cs]


def _resample(rc: np.ndarray, step: float, closed: bool) -> np.ndarray:
    """Points along a polyline every <= ``step`` px, both ends included."""
    if closed and len(rc) > 1 and not np.array_equal(rc[0], rc[-1]):
        rc = np.vstack([rc, rc[:1]])
    if len(rc) < 2:
        return rc
    seg = np.diff(rc, axis=0)
    ln = np.sqrt((seg**2).sum(1))
    nsub = np.maximum(np.ceil(ln / step).astype(np.int64), 1)
    idx = np.repeat(np.arange(len(seg)), nsub)
    t = (np.arange(nsub.sum()) - np.repeat(np.cumsum(nsub) - nsub, nsub)) / np.repeat(nsub, nsub)
    return np.vstack([rc[idx] + seg[idx] * t[:, None], rc[-1:]])


def _polyline_length_3d(pos: np.ndarray, rc: np.ndarray, step: float = 0.5, closed: bool = False) -> float:
    """3D length of a polyline in pixel coordinates, resampled every ``step`` px."""
    pts = _resample(np.asarray(rc, dtype=np.float64), step, closed)
    if len(pts) < 2:
        return 0.0
    p3 = _bilinear(pos, pts)
    return float(np.nansum(np.sqrt((np.diff(p3, axis=0) ** 2).sum(1))))


def measure_labels(
    projection,
    labels,
    *,
    intensity: bool = True,
    layer=None,
    mesh: Mesh | None = None,
    perimeter_tolerance: float = 1.0,
):
    """Per-label measurements of a 2D label image on a projection, corrected to true 3D.

    Parameters
    ----------
    projection : Projection or (3, H, W) positions array; or a movie
        A positions array gives geometry only (no intensity columns). A movie is a movie
        store path (``name.ome.zarr`` of :func:`~napari_tissue_cartography.batch_project`),
        a list of per-frame Projections, or a BatchResult; its labels are ``(T, H, W)`` and
        each frame is measured with its own geometry (one frame read at a time).
    labels : (H, W) int array, or (T, H, W) for a movie
        0 is background; each positive value is one object (a cell). Same grid as the projection.
    intensity : bool
        Add the mean intensity of every channel and layer.
    layer : int or sequence of int, optional
        Restrict the intensity columns to these layers (default: all).
    mesh : Mesh, optional
        The projection's mesh: exact per-face area factor (see :func:`area_factor`).
    perimeter_tolerance : float
        Each label's outline is traced at 0.5 on its mask (marching squares) and simplified
        with the Douglas-Peucker algorithm at this tolerance in pixels before it is mapped to
        3D. The raw outline (0) follows the pixel staircase and overestimates the length of a
        smooth boundary by ~5 %; at 1 px digitised disks of radius ≥ 8 px come within 1 % and
        polygons (cells with corners) within 2 %.

    Returns
    -------
    pandas.DataFrame, one row per label (sorted; for a movie one row per frame and label,
    with a first column ``frame``; frames without labels add no rows), columns:

    ``label``; ``area_px`` (pixels); ``area_um2`` (sum of :func:`area_factor` over the label's
    pixels, µm²); ``perimeter_um`` (the label's outline in pixel space, traced with
    ``skimage.measure.find_contours`` and simplified (see ``perimeter_tolerance``), resampled
    every 0.5 px, mapped through the positions map by bilinear
    interpolation and integrated in 3D, µm); ``centroid_z/_y/_x`` (area-weighted mean 3D
    position, µm; lies slightly inside a curved surface); ``normal_z/_y/_x`` (area-weighted mean
    unit normal); ``major_axis_um``, ``minor_axis_um`` (4·sqrt(λ) of the second-moment tensor
    of the label's 3D points projected to the tangent plane at the centroid, λ1 ≥ λ2: the axes
    of the ellipse with the same moments); ``anisotropy`` = 1 - λ2/λ1 (0 for a round cell, → 1
    for an elongated one); ``orientation``: the angle (radians, (-π/2, π/2]) of the major axis
    in the tangent plane, measured in 3D from the map's u direction (image right) towards its
    v direction (image up), both averaged over the label: 0 for a cell elongated left-right
    in the image, π/4 up-right, ±π/2 up-down (an axis: near ±π/2 the sign is arbitrary);
    ``orient_z/_y/_x``: the 3D unit vector of the major axis (sign chosen so its largest
    component is positive); ``touches_edge``: the label touches the image border
    or a pixel outside the layout (its outline there is the layout's edge, not the cell's);
    ``mean_c{c}_l{l}``: true-area-weighted mean intensity of channel c, layer l (NaN pixels
    left out). ``df.attrs`` holds the units and the channel name of each intensity column.

    Raises
    ------
    InputError
        Labels of the wrong shape or type; a projection without (finite) positions.
    """
    import pandas as pd

    if _is_movie(projection, labels):
        return _measure_movie(projection, labels, intensity=intensity, layer=layer,
                              perimeter_tolerance=perimeter_tolerance)
    pos, grid = _positions_of(projection)
    h, w = pos.shape[1:]
    lab = _check_labels(labels, (h, w))
    from .._validate import nonneg_real

    perimeter_tolerance = nonneg_real(perimeter_tolerance, "perimeter_tolerance", " pixels")
    inside = np.isfinite(pos[0])
    jac = pixel_jacobian(pos, mesh=mesh, grid=grid)
    g = np.einsum("akhw,bkhw->abhw", jac, jac)
    af = _sqrt_det(g) * _cell_weights(h, w, grid)
    af[~inside] = np.nan
    nrm = _unit_normals(projection, pos, jac)

    # compact label index 1..n (0 = background) for bincount; np.unique rather than a
    # lookup table of size max(label) + 1, which any large label id would blow up
    uniq, inv = np.unique(lab, return_inverse=True)
    compact = inv.reshape(lab.shape) + (0 if uniq[0] == 0 else 1)
    ids = uniq[uniq > 0]
    n = len(ids)
    cols: dict[str, np.ndarray] = {"label": ids}
    if n == 0:
        base = ["label", "area_px", "area_um2", "perimeter_um", "centroid_z", "centroid_y", "centroid_x"]
        return pd.DataFrame({c: np.zeros(0) for c in base}).astype({"label": np.int64, "area_px": np.int64})
    li = compact.ravel()
    m = n + 1

    def bsum(wts):
        return np.bincount(li, weights=wts, minlength=m)[1:]

    cols["area_px"] = np.bincount(li, minlength=m)[1:].astype(np.int64)
    a = np.where(np.isfinite(af), af, 0.0).ravel()
    area = bsum(a)
    cols["area_um2"] = area
    with np.errstate(invalid="ignore", divide="ignore"):
        p = [np.where(inside, pos[k], 0.0).ravel() for k in range(3)]
        cen = np.stack([bsum(a * p[k]) / area for k in range(3)], axis=1)  # (n, 3)
        second = np.empty((n, 3, 3))
        for x in range(3):
            for y in range(x, 3):
                second[:, x, y] = second[:, y, x] = bsum(a * p[x] * p[y]) / area
        cov = second - cen[:, :, None] * cen[:, None, :]
        nn = [np.where(np.isfinite(nrm[k]), nrm[k], 0.0).ravel() for k in range(3)]
        nmean = np.stack([bsum(a * nn[k]) for k in range(3)], axis=1)
        nmean /= np.linalg.norm(nmean, axis=1, keepdims=True)
    # tangent-plane second moments: (I - n nᵀ) C (I - n nᵀ)
    ok = np.all(np.isfinite(cov), axis=(1, 2)) & np.all(np.isfinite(nmean), axis=1)
    tp = np.eye(3)[None] - nmean[:, :, None] * nmean[:, None, :]
    ct = np.einsum("nab,nbc,ncd->nad", tp, np.where(ok[:, None, None], cov, 0.0), tp)
    ct[~ok] = 0.0
    evals, evecs = np.linalg.eigh(ct)  # ascending; the smallest is ~0 along the normal
    l1 = np.clip(evals[:, 2], 0, None)
    l2 = np.clip(evals[:, 1], 0, None)
    major = evecs[:, :, 2]
    flip = np.take_along_axis(major, np.abs(major).argmax(1)[:, None], 1)[:, 0] < 0
    major[flip] *= -1
    with np.errstate(invalid="ignore", divide="ignore"):
        aniso = np.where(l1 > 0, 1 - l2 / l1, 0.0)
        # the major axis as an angle in the tangent plane: from the map's u direction
        # (∂P/∂col, image right) towards v (-∂P/∂row, image up), both averaged over the
        # label (true-area weights) and made orthonormal in the plane at the centroid
        jz = [np.where(np.isfinite(jac[b, k]), jac[b, k], 0.0).ravel() for b in range(2) for k in range(3)]
        eu = np.stack([bsum(a * jz[3 + k]) for k in range(3)], axis=1)
        ev = -np.stack([bsum(a * jz[k]) for k in range(3)], axis=1)
        eu -= np.einsum("nk,nk->n", eu, nmean)[:, None] * nmean
        eu /= np.linalg.norm(eu, axis=1, keepdims=True)
        ev -= np.einsum("nk,nk->n", ev, nmean)[:, None] * nmean + np.einsum("nk,nk->n", ev, eu)[:, None] * eu
        ev /= np.linalg.norm(ev, axis=1, keepdims=True)
        ang = np.arctan2(np.einsum("nk,nk->n", major, ev), np.einsum("nk,nk->n", major, eu))
    ang = np.where(ang > np.pi / 2, ang - np.pi, ang)
    ang = np.where(ang <= -np.pi / 2, ang + np.pi, ang)
    for k, ax in enumerate("zyx"):
        cols[f"centroid_{ax}"] = cen[:, k]
    touches = np.zeros(n, dtype=bool)
    objs = ndi.find_objects(compact)
    border = ~inside
    border[[0, -1], :] = True
    border[:, [0, -1]] = True
    # a label touches the edge when it has a pixel on the image border or next to a
    # pixel outside the layout: one dilation of the "outside" mask for all labels
    near = ndi.binary_dilation(~inside, structure=np.ones((3, 3), bool)) | border
    touch_ids = np.unique(compact[near])
    touches[touch_ids[touch_ids > 0] - 1] = True
    # outlines of all labels, resampled, then one interpolation through the positions map
    pts_all, owner, last = [], [], []
    for k, sl in enumerate(objs):
        if sl is None:
            continue
        r0, c0 = sl[0].start, sl[1].start
        mask = compact[sl] == k + 1
        for c in _contours(mask, perimeter_tolerance):
            q = _resample(c + (r0, c0), 0.5, closed=True)
            pts_all.append(q)
            owner.append(np.full(len(q), k))
            stop = np.zeros(len(q), bool)
            stop[-1] = True  # no segment from one outline to the next
            last.append(stop)
    perim = np.zeros(n)
    if pts_all:
        q = np.concatenate(pts_all)
        p3 = _bilinear(pos, q)
        seg = np.sqrt((np.diff(p3, axis=0) ** 2).sum(1))
        own = np.concatenate(owner)[:-1]
        use = ~np.concatenate(last)[:-1] & np.isfinite(seg)
        perim = np.bincount(own[use], weights=seg[use], minlength=n)
    cols["perimeter_um"] = perim
    for k, ax in enumerate("zyx"):
        cols[f"normal_{ax}"] = nmean[:, k]
    cols["major_axis_um"] = 4 * np.sqrt(l1)
    cols["minor_axis_um"] = 4 * np.sqrt(l2)
    cols["anisotropy"] = aniso
    cols["orientation"] = np.where(ok, ang, np.nan)
    for k, ax in enumerate("zyx"):
        cols[f"orient_{ax}"] = np.where(ok, major[:, k], np.nan)
    cols["touches_edge"] = touches
    attrs = {
        "units": {
            "area_px": "pixel",
            "area_um2": "µm²",
            "perimeter_um": "µm",
            "centroid": "µm (Z, Y, X)",
            "major_axis_um": "µm",
            "minor_axis_um": "µm",
        },
        "grid": grid,
        "intensity_columns": {},
    }
    data = None if isinstance(projection, np.ndarray) else getattr(projection, "data", None)
    if intensity and data is not None:
        data = np.asarray(data)
        nl = data.shape[1]
        layers = range(nl) if layer is None else np.atleast_1d(layer).astype(int).tolist()
        names = getattr(projection, "channel_names", None) or [f"channel {c}" for c in range(data.shape[0])]
        for c in range(data.shape[0]):
            for ll in layers:
                if not -nl <= ll < nl:
                    raise InputError(f"layer: index {ll} out of range for {nl} layers")
                ll = ll % nl
                img = data[c, ll].astype(np.float64).ravel()
                okp = np.isfinite(img)
                wgt = np.where(okp, a, 0.0)
                with np.errstate(invalid="ignore", divide="ignore"):
                    mean = bsum(wgt * np.where(okp, img, 0.0)) / bsum(wgt)
                key = f"mean_c{c}_l{ll}"
                cols[key] = mean
                attrs["intensity_columns"][key] = {
                    "channel": names[c],
                    "layer": ll,
                    "offset_um": float(projection.offsets[ll]) if hasattr(projection, "offsets") else None,
                }
    df = pd.DataFrame(cols)
    df.attrs.update(attrs)
    return df


def _is_movie(projection, labels) -> bool:
    if isinstance(projection, (list, tuple)):
        return True
    if isinstance(projection, (str, os.PathLike)):
        return True
    return hasattr(projection, "qc") and hasattr(projection, "store") and hasattr(projection, "projection")


def _measure_movie(movie, labels, **kw):
    """:func:`measure_labels` frame by frame with each frame's own geometry, one table."""
    import pandas as pd

    if isinstance(movie, (str, os.PathLike)):
        from ..io.zarr import open_movie

        store = open_movie(movie)
        n, get = store.n_frames, store.projection
    elif isinstance(movie, (list, tuple)):
        n, get = len(movie), movie.__getitem__
    else:  # a BatchResult
        n, get = len(movie.qc), movie.projection
    lab = np.asarray(labels)
    if lab.ndim != 3 or lab.shape[0] != n:
        raise InputError(f"labels: expected (T, H, W) labels with T = {n} frames, got shape {lab.shape}")
    tables = []
    for t in range(n):
        if not (lab[t] > 0).any():
            continue
        p = get(t)
        if p is None:
            raise InputError(f"labels: frame {t} has labels but no projection (the frame failed)")
        df = measure_labels(p, lab[t], **kw)
        df.insert(0, "frame", np.full(len(df), t, np.int64))
        tables.append(df)
    if not tables:
        out = measure_labels(get(0), np.zeros(lab.shape[1:], np.int32), **kw)
        out.insert(0, "frame", np.zeros(0, np.int64))
        return out
    out = pd.concat(tables, ignore_index=True)
    out.attrs.update(tables[0].attrs)
    return out


def path_length_3d(projection, path_rc, *, closed: bool = False, step: float = 0.25) -> float:
    """True 3D length (µm) of a polyline drawn on a projection.

    Parameters
    ----------
    projection : Projection or (3, H, W) positions array
    path_rc : (N, 2) array_like
        Vertices in pixel (row, col) coordinates (napari Shapes data of a path on the 2D image;
        extra leading coordinates, e.g. channel/layer, are dropped: the last two are used).
    closed : bool
        Also count the segment back to the first vertex (a polygon).
    step : float
        Resampling step in pixels; the path is sampled densely so that it follows the
        surface between its vertices.

    Returns
    -------
    float, µm. Parts of the path outside the layout contribute nothing.
    """
    pos, _ = _positions_of(projection)
    rc = np.asarray(path_rc, dtype=np.float64)
    if rc.ndim != 2 or rc.shape[1] < 2:
        raise InputError(f"path_rc: expected an (N, 2) polyline of (row, col) pixel coordinates, got {rc.shape}")
    from .._validate import check_alloc, positive_real

    step = positive_real(step, "step", " pixels")
    if not np.all(np.isfinite(rc)):
        raise InputError("path_rc: non-finite coordinate (NaN or inf) in the polyline")
    rc = rc[:, -2:]
    seg = np.diff(np.vstack([rc, rc[:1]]) if closed else rc, axis=0)
    n_samples = float(np.sum(np.ceil(np.sqrt((seg**2).sum(1)) / step))) + len(rc)
    # about 8 float64 values per sample (the resampled points, the interpolated 3D positions)
    check_alloc(64.0 * n_samples, "step", f"resampling the path every {step:g} px ({n_samples:.3g} samples)",
                "use a step of about 0.25 px")
    return _polyline_length_3d(pos, rc, step=step, closed=closed)
