"""Measuring on a projection with the map's distortion corrected, and mapping between 2D and 3D.

A cartographic projection is an (H, W) image of the UV plane; its ``positions`` map
(3, H, W) gives the 3D point (µm, Z, Y, X) of every pixel. Everything here is computed from
that map (or, optionally, from the mesh that made it), so what is measured in 2D is true in 3D:

* distortion: :func:`area_factor` (µm² of tissue per pixel), :func:`metric_tensor` (the
  induced metric g = JᵀJ), :func:`angle_distortion` (σ1/σ2 of the Jacobian, 1 = conformal),
  :func:`pixel_jacobian`, and per face / per vertex for a mesh, :func:`mesh_distortion`;
* measurements: :func:`measure_labels` (true area, perimeter, centroid, orientation,
  anisotropy and intensities of the labels of a 2D segmentation), :func:`path_length_3d`;
* 2D ↔ 3D: :func:`points_to_3d`, :func:`tracks_to_3d`, :func:`points_3d_to_uv`,
  :func:`labels_to_vertex_values`, :func:`uv_to_pixel`, :func:`pixel_to_uv`.

Pixel coordinates are (row, col) = (i, j), as napari's Points and Shapes store them for a 2D
image. The UV grid conventions (``docs/conventions.md``, :mod:`._grid`): ``grid="center"``: pixel (i, j)
is u = (j + 0.5) / W, v = 1 - (i + 0.5) / H; ``grid="btc"``: u = j / (W - 1),
v = 1 - i / (H - 1).
"""

from __future__ import annotations

import os
import warnings

import numpy as np
from scipy import ndimage as ndi

from ._project import _check_grid, _check_size
from .errors import InputError
from .types import Mesh, Projection

__all__ = [
    "pixel_jacobian",
    "metric_tensor",
    "area_factor",
    "angle_distortion",
    "mesh_distortion",
    "measure_labels",
    "path_length_3d",
    "points_to_3d",
    "tracks_to_3d",
    "points_3d_to_uv",
    "labels_to_vertex_values",
    "uv_to_pixel",
    "pixel_to_uv",
    "vertex_uv",
]

# A one-sided difference is used instead of the central one when the other side is this many
# times longer: a jump across a seam or a fold, not a smooth change of the map.
_JUMP_RATIO = 3.0


# --------------------------------------------------------------------------------------------
# input helpers
# --------------------------------------------------------------------------------------------
def _positions_of(projection, grid: str | None = None) -> tuple[np.ndarray, str]:
    """(3, H, W) float64 positions and the grid of a Projection or a positions array."""
    if isinstance(projection, Projection):
        pos = projection.positions
        g = projection.grid if grid is None else grid
    elif hasattr(projection, "positions"):
        pos = projection.positions
        g = getattr(projection, "grid", "center") if grid is None else grid
    else:
        pos = projection
        g = "center" if grid is None else grid
    if pos is None:
        raise InputError("projection: has no positions map (expected positions (3, H, W) in µm)")
    pos = np.asarray(pos, dtype=np.float64)
    if pos.ndim != 3 or pos.shape[0] != 3:
        raise InputError(f"projection positions: expected shape (3, H, W) µm (Z, Y, X), got {pos.shape}")
    if not np.isfinite(pos).any():
        raise InputError(
            "projection positions: all NaN (no pixel lies in the UV layout); "
            "was the projection made from a mesh with a UV map?"
        )
    return pos, _check_grid(g)


def _bilinear(field: np.ndarray, rc: np.ndarray) -> np.ndarray:
    """Sample a (K, H, W) field at (N, 2) fractional (row, col) points -> (N, K).

    Bilinear where the four surrounding pixels are valid, extrapolated linearly in the half
    pixel beyond the image's edge pixels (where UV 0 and 1 fall with the centre grid); where
    some corners are NaN (the layout's edge) the valid ones are used, weights renormalised;
    NaN when none is valid. Points are clamped to half a pixel outside the image.
    """
    k, h, w = field.shape
    rc = np.asarray(rc, dtype=np.float64).reshape(-1, 2)
    r = np.clip(rc[:, 0], -0.5, h - 0.5)
    c = np.clip(rc[:, 1], -0.5, w - 0.5)
    i0 = np.clip(np.floor(r).astype(np.int64), 0, max(h - 2, 0))
    j0 = np.clip(np.floor(c).astype(np.int64), 0, max(w - 2, 0))
    i1 = np.minimum(i0 + 1, h - 1)
    j1 = np.minimum(j0 + 1, w - 1)
    tr_x = r - i0  # in [-0.5, 1.5]: extrapolation at the image's edges
    tc_x = c - j0
    tr = np.clip(tr_x, 0, 1)
    tc = np.clip(tc_x, 0, 1)
    corners = [(i0, j0), (i0, j1), (i1, j0), (i1, j1)]
    vals = [field[:, ii, jj].T for ii, jj in corners]  # each (N, K)
    oks = [np.all(np.isfinite(v), axis=1) for v in vals]
    all_ok = oks[0] & oks[1] & oks[2] & oks[3]
    wx = [(1 - tr_x) * (1 - tc_x), (1 - tr_x) * tc_x, tr_x * (1 - tc_x), tr_x * tc_x]
    wc = [(1 - tr) * (1 - tc), (1 - tr) * tc, tr * (1 - tc), tr * tc]
    out = np.zeros((len(rc), k))
    wsum = np.zeros(len(rc))
    for v, ok, a, b in zip(vals, oks, wx, wc):
        wt = np.where(all_ok, a, np.where(ok, b, 0.0))
        out += np.where(ok[:, None], v, 0.0) * wt[:, None]
        wsum += wt
    with np.errstate(invalid="ignore", divide="ignore"):
        out = out / wsum[:, None]
    out[~all_ok & (wsum <= 1e-12)] = np.nan
    return out


# --------------------------------------------------------------------------------------------
# UV <-> pixel
# --------------------------------------------------------------------------------------------
def uv_to_pixel(uv, size, grid: str = "center") -> np.ndarray:
    """UV coordinates -> fractional pixel (row, col) of an (H, W) UV image.

    Parameters
    ----------
    uv : (N, 2) array_like
        (u, v) in the unit square, ``v`` up.
    size : int or (H, W)
    grid : {"center", "btc"}
        ``"center"``: pixel (i, j) is u = (j + 0.5)/W, v = 1 - (i + 0.5)/H;
        ``"btc"``: u = j/(W - 1), v = 1 - i/(H - 1).

    Returns
    -------
    (N, 2) float64 (row, col); round to get the pixel index.
    """
    h, w = _check_size(size, _check_grid(grid))
    uv = np.asarray(uv, dtype=np.float64)
    if uv.shape[-1] != 2:
        raise InputError(f"uv: expected shape (N, 2) (u, v), got {uv.shape}")
    if not np.all(np.isfinite(uv)):
        raise InputError("uv: non-finite UV coordinate (NaN or inf)")
    u, v = uv[..., 0], uv[..., 1]
    if grid == "center":
        return np.stack([(1 - v) * h - 0.5, u * w - 0.5], axis=-1)
    return np.stack([(1 - v) * (h - 1), u * (w - 1)], axis=-1)


def pixel_to_uv(rc, size, grid: str = "center") -> np.ndarray:
    """Fractional pixel (row, col) -> (u, v); the inverse of :func:`uv_to_pixel`."""
    h, w = _check_size(size, _check_grid(grid))
    rc = np.asarray(rc, dtype=np.float64)
    if rc.shape[-1] != 2:
        raise InputError(f"rc: expected shape (N, 2) (row, col), got {rc.shape}")
    if not np.all(np.isfinite(rc)):
        raise InputError("rc: non-finite pixel coordinate (NaN or inf)")
    r, c = rc[..., 0], rc[..., 1]
    if grid == "center":
        return np.stack([(c + 0.5) / w, 1 - (r + 0.5) / h], axis=-1)
    return np.stack([c / max(w - 1, 1), 1 - r / max(h - 1, 1)], axis=-1)


def vertex_uv(mesh: Mesh) -> np.ndarray:
    """(V, 2) one UV per vertex (for a seam vertex: the UV of one of its corners).

    Vertices that no face with UVs uses get NaN.
    """
    if mesh.uv is None:
        raise InputError("mesh: has no UV map (uv is None)")
    out = np.full((mesh.n_vertices, 2), np.nan)
    ok = np.all(mesh.uv_faces >= 0, axis=1)
    out[mesh.faces[ok].ravel()] = mesh.uv[mesh.uv_faces[ok].ravel()]
    return out


# --------------------------------------------------------------------------------------------
# distortion of a projection
# --------------------------------------------------------------------------------------------
def _diff(p: np.ndarray, axis: int) -> np.ndarray:
    """Derivative of (3, H, W) positions along pixel axis 1 (rows) or 2 (cols).

    Central differences where both neighbours are valid and continuous; one-sided at the
    layout's edge (NaN neighbour) and across a seam (a jump: one side more than 3x longer
    than the other, then the shorter, continuous side is used). One-sided differences are
    second order, (-3P0 + 4P1 - P2)/2, where the step after the next is valid and continuous.
    """
    q = p if axis == 1 else p.transpose(0, 2, 1)
    n, m = q.shape[1], q.shape[2]
    if n < 2:
        return np.full(p.shape, np.nan)
    # S[:, k] = q[k] - q[k-1] for k = 1..n-1, NaN padding so that S[:, -1] is NaN too
    S = np.full((3, n + 3, m), np.nan)
    S[:, 1:n] = q[:, 1:] - q[:, :-1]
    N = np.sqrt(np.einsum("kij,kij->ij", S, S))
    fwd, bwd = S[:, 1 : n + 1], S[:, 0:n]
    nf, nb = N[1 : n + 1], N[0:n]
    okf, okb = np.isfinite(nf), np.isfinite(nb)
    with np.errstate(invalid="ignore"):
        jump_f = okf & okb & (nf > _JUMP_RATIO * nb) & (nf > 0)
        jump_b = okf & okb & (nb > _JUMP_RATIO * nf) & (nb > 0)
    d = 0.5 * (fwd + bwd)  # NaN where a side is missing
    for use, sgn in (((okf & ~okb) | jump_b, +1), ((okb & ~okf) | jump_f, -1)):
        ii, jj = np.nonzero(use)
        if not len(ii):
            continue
        k0 = ii + 1 if sgn > 0 else ii  # the step on the continuous side
        k1 = ii + 2 if sgn > 0 else ii - 1  # the one after it
        s0, s1 = S[:, k0, jj], S[:, k1, jj]
        n0, n1 = N[k0, jj], N[k1, jj]
        with np.errstate(invalid="ignore"):
            ok2 = np.isfinite(n1) & (n1 <= _JUMP_RATIO * n0) & (n0 <= _JUMP_RATIO * n1)
        d[:, ii, jj] = np.where(ok2[None], 1.5 * s0 - 0.5 * s1, s0)
    return d if axis == 1 else d.transpose(0, 2, 1)


def _fill_isolated(jac: np.ndarray, inside: np.ndarray) -> None:
    """In place: layout pixels without a valid neighbour along an axis (one-pixel strips)
    take the mean derivative of their 8 neighbours."""
    for a in range(2):
        hole = inside & ~np.isfinite(jac[a, 0])
        if not hole.any():
            continue
        ok = np.isfinite(jac[a, 0])
        cnt = ndi.convolve(ok.astype(np.float64), np.ones((3, 3)), mode="constant")
        for k in range(3):
            tot = ndi.convolve(np.where(ok, jac[a, k], 0.0), np.ones((3, 3)), mode="constant")
            with np.errstate(invalid="ignore", divide="ignore"):
                jac[a, k][hole] = (tot / cnt)[hole]


def _cell_weights(h: int, w: int, grid: str) -> np.ndarray:
    """(H, W) fraction of a pixel's cell inside the UV square (btc: edge pixels sit on it)."""
    wt = np.ones((h, w))
    if grid == "btc":
        if h > 1:
            wt[[0, -1], :] *= 0.5
        if w > 1:
            wt[:, [0, -1]] *= 0.5
    return wt


def _rasterize_faces(mesh: Mesh, shape: tuple[int, int], grid: str, where=None) -> np.ndarray:
    """(H, W) int64 index of the UV face under each pixel (-1: none; overlaps: lowest index).

    The projection stage's compiled rasteriser, so the pixels are exactly those its bake
    fills from a face (btc's boundary band excluded). ``where`` (H, W) bool masks the result.
    """
    if not mesh.has_uv:
        raise InputError("mesh: every face needs UV coordinates (uv / uv_faces) for the per-face Jacobian")
    from . import _kernels as K
    from ._project import _KERNEL_LOCK

    h, w = shape
    corner_uv = np.ascontiguousarray(mesh.uv[mesh.uv_faces], dtype=np.float64)
    ok = np.ones(mesh.n_faces, dtype=np.bool_)
    dummy = np.zeros((mesh.n_faces, 3, 1))
    out = np.empty((1, h, w))
    face_id = np.empty((h, w), dtype=np.int32)
    au, bu, av, bv = K.grid_affine(h, w, grid)
    # the projection stage serialises its parallel kernels (numba's thread pool is shared)
    with _KERNEL_LOCK:
        K.rasterize_kernel(corner_uv, dummy, ok, au, bu, av, bv, out, face_id, -1)
    fi = face_id.astype(np.int64)
    if where is not None:
        fi[~np.asarray(where, bool)] = -1
    return fi


def _face_jacobian_uv(mesh: Mesh) -> np.ndarray:
    """(F, 3, 2) Jacobian of the UV -> 3D map per face (columns ∂P/∂u, ∂P/∂v), µm per UV unit."""
    p = mesh.vertices[mesh.faces]
    q = mesh.uv[mesh.uv_faces]
    e = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=2)  # (F, 3, 2)
    d = np.stack([q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]], axis=2)  # (F, 2, 2)
    det = d[:, 0, 0] * d[:, 1, 1] - d[:, 0, 1] * d[:, 1, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        inv = np.stack(
            [np.stack([d[:, 1, 1], -d[:, 0, 1]], 1), np.stack([-d[:, 1, 0], d[:, 0, 0]], 1)], 1
        ) / det[:, None, None]
    j = np.einsum("fab,fbc->fac", e, inv)
    j[det == 0] = np.nan
    return j


def pixel_jacobian(projection, *, mesh: Mesh | None = None, grid: str | None = None) -> np.ndarray:
    """Jacobian of the pixel -> 3D map, (2, 3, H, W) µm per pixel.

    ``J[0] = ∂P/∂i`` (one row down) and ``J[1] = ∂P/∂j`` (one column right), each a (Z, Y, X)
    vector per pixel. Note ``∂P/∂v = -H ∂P/∂i`` (``H - 1`` with ``grid="btc"``) because v goes up.

    Parameters
    ----------
    projection : Projection or (3, H, W) array
        Its ``positions`` (µm, Z, Y, X; NaN outside the layout).
    mesh : Mesh, optional
        The mesh (with UV) that made the projection. When given, the exact per-face Jacobian
        of its piecewise-linear UV -> 3D map is rasterised (pixels outside every UV face fall
        back to finite differences of ``positions``).
    grid : {"center", "btc"}, optional
        Overrides the projection's grid (needed for a plain positions array made with btc's grid).

    Notes
    -----
    Finite differences are central where both neighbours are in the layout and continuous,
    one-sided at the layout's edges, and one-sided on the continuous side of a seam (where a
    step is more than 3x the step on the other side).
    """
    pos, grid = _positions_of(projection, grid)
    h, w = pos.shape[1:]
    jac = np.stack([_diff(pos, 1), _diff(pos, 2)])
    inside = np.isfinite(pos[0])
    jac[:, :, ~inside] = np.nan
    _fill_isolated(jac, inside)
    if mesh is not None:
        fi = _rasterize_faces(mesh, (h, w), grid, where=inside)
        hit = fi >= 0
        juv = _face_jacobian_uv(mesh)  # (F, 3, 2)
        su, sv = (w, h) if grid == "center" else (max(w - 1, 1), max(h - 1, 1))
        jf = juv[fi[hit]]
        jac[1][:, hit] = (jf[:, :, 0] / su).T  # ∂P/∂j = ∂P/∂u · du/dj
        jac[0][:, hit] = (-jf[:, :, 1] / sv).T  # ∂P/∂i = ∂P/∂v · dv/di
    elif min(h, w) == 1 and inside.any():
        # a single row (column) has no derivative across it, so its area and angles are unknown
        # from the positions alone: refuse instead of measuring 0 µm²
        raise InputError(
            f"projection: a {h}×{w} image has no neighbour across its single "
            f"{'row' if h == 1 else 'column'}, so the pixel area is undefined; pass mesh= (the mesh "
            "that made the projection) for the exact per-face Jacobian, or use a larger size"
        )
    return jac


def metric_tensor(projection, *, mesh: Mesh | None = None, grid: str | None = None) -> np.ndarray:
    """Induced metric ``g = JᵀJ`` per pixel, (2, 2, H, W), µm² per pixel².

    Index 0 is the row direction (i, down), 1 the column direction (j, right):
    ``g[0, 0] = |∂P/∂i|²``, ``g[0, 1] = g[1, 0] = ∂P/∂i · ∂P/∂j``, ``g[1, 1] = |∂P/∂j|²``.
    The 3D length of a small pixel displacement ``d = (di, dj)`` is ``sqrt(dᵀ g d)``.
    NaN outside the layout. See :func:`pixel_jacobian` for the arguments.
    """
    jac = pixel_jacobian(projection, mesh=mesh, grid=grid)
    g = np.einsum("akhw,bkhw->abhw", jac, jac)
    return g


def _sqrt_det(g: np.ndarray) -> np.ndarray:
    det = g[0, 0] * g[1, 1] - g[0, 1] * g[1, 0]
    return np.sqrt(np.clip(det, 0, None))


def area_factor(projection, *, mesh: Mesh | None = None, grid: str | None = None) -> np.ndarray:
    """True 3D area of each pixel of a projection, (H, W) float64 µm², NaN outside the layout.

    The area of pixel (i, j) is ``|∂P/∂i × ∂P/∂j|`` (``sqrt(det g)``), times the fraction of
    its cell inside the UV square: with ``grid="btc"`` the first and last rows and columns lie
    on the square's edge and represent half a cell (corners a quarter), so that the sum over
    all pixels is the area of the surface for either grid.

    Parameters
    ----------
    projection : Projection or (3, H, W) array
    mesh : Mesh, optional
        Use the exact per-face Jacobian of the mesh's UV map (see :func:`pixel_jacobian`).
    grid : {"center", "btc"}, optional
        Overrides the projection's grid.

    Returns
    -------
    (H, W) float64, µm² per pixel. Divide by the pixel's UV area (1/(H·W), or
    1/((H-1)(W-1)) for btc) for µm² per UV unit².
    """
    pos, g_ = _positions_of(projection, grid)
    g = metric_tensor(pos, mesh=mesh, grid=g_)
    a = _sqrt_det(g) * _cell_weights(*pos.shape[1:], g_)
    a[~np.isfinite(pos[0])] = np.nan
    return a


def angle_distortion(projection, *, mesh: Mesh | None = None, grid: str | None = None) -> np.ndarray:
    """Conformal (angle) distortion per pixel: σ1/σ2 ≥ 1 of the pixel -> 3D Jacobian.

    1 where the map is conformal in pixel space (a small circle on the image is a circle on
    the surface); a pixel whose image is an ellipse with axes a ≥ b gets a / b. NaN outside
    the layout, where the map is degenerate (σ2 = 0, e.g. btc-grid pixels on a pole), and at
    layout pixels that lie outside every UV triangle (btc's boundary band, dilated pixels: their
    positions are copies pulled onto the boundary edge). Those pixels are known from ``mesh=``
    or, without it, from the projection's own record (``metadata["outside_triangles_runs"]``,
    written by :func:`~napari_tissue_cartography.project` and kept in the sidecar); a plain
    positions array without a mesh has no such record.
    """
    g = metric_tensor(projection, mesh=mesh, grid=grid)
    # Pixels outside every UV triangle (btc's boundary band, dilated pixels) hold copies of
    # boundary values pulled onto the boundary edge: their differences are degenerate
    # (σ1/σ2 up to 1e5) and say nothing about the map, so they are NaN.
    pos, g_ = _positions_of(projection, grid)
    inside = np.isfinite(pos[0])
    outside = None
    if mesh is not None:
        if g_ == "btc":
            outside = inside & (_rasterize_faces(mesh, pos.shape[1:], g_, where=inside) < 0)
    else:
        runs = (getattr(projection, "metadata", None) or {}).get("outside_triangles_runs")
        if runs is not None:
            from ._grid import runs_to_mask

            outside = runs_to_mask(runs, pos.shape[1:])
    if outside is not None and outside.any():
        g = g.copy()
        g[:, :, outside] = np.nan
    tr = g[0, 0] + g[1, 1]
    det = g[0, 0] * g[1, 1] - g[0, 1] ** 2
    disc = np.sqrt(np.clip(tr**2 / 4 - det, 0, None))
    l1 = tr / 2 + disc
    l2 = tr / 2 - disc
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.sqrt(l1 / l2)
    r[~(l2 > 1e-12 * np.maximum(l1, 1e-300))] = np.nan
    return r


def mesh_distortion(mesh: Mesh) -> dict:
    """Distortion of a mesh's UV map, per face and per vertex.

    Returns
    -------
    dict with
        ``area_factor_face`` (F,): 3D area / UV area, µm² per UV unit²;
        ``conformal_face`` (F,): σ1/σ2 ≥ 1 of the UV -> 3D Jacobian (1 = conformal; NaN
        for a degenerate 3D or UV triangle);
        ``flipped_face`` (F,) bool: UV triangle wound against the majority orientation, the
        majority weighted by 3D area (the same faces as ``uv_quality``'s ``flipped``);
        ``area_factor_vertex``, ``conformal_vertex`` (V,): averages over the faces around
        each vertex weighted by their 3D area;
        ``area_factor_total``: total 3D area / total UV area;
        ``area_3d``, ``area_uv`` (F,): face areas, µm² and UV units².
    """
    if not mesh.has_uv:
        raise InputError("mesh: mesh_distortion needs UV coordinates on every face")
    from ._geometry import map_distortion

    # flips and the conformal ratio: the package's one definition (also uv_quality's); the
    # ratio of the 3D -> UV Jacobian equals that of its inverse, the UV -> 3D map
    md = map_distortion(mesh.vertices, mesh.faces, mesh.uv, mesh.uv_faces)
    a3 = md["area_src"]
    auv = md["area_dst"]
    flipped = md["flipped"]
    with np.errstate(invalid="ignore", divide="ignore"):
        af = np.where(auv > 0, a3 / auv, np.nan)
    conf = md["conformal"].copy()
    conf[~np.isfinite(conf)] = np.nan

    def to_vertices(x):
        ok = np.isfinite(x)
        f = mesh.faces[ok]
        wgt = np.repeat(a3[ok], 3)
        num = np.bincount(f.ravel(), weights=wgt * np.repeat(x[ok], 3), minlength=mesh.n_vertices)
        den = np.bincount(f.ravel(), weights=wgt, minlength=mesh.n_vertices)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(den > 0, num / den, np.nan)

    return {
        "area_factor_face": af,
        "conformal_face": conf,
        "flipped_face": flipped,
        "area_factor_vertex": to_vertices(af),
        "conformal_vertex": to_vertices(conf),
        "area_factor_total": float(a3.sum() / auv.sum()) if auv.sum() > 0 else float("nan"),
        "area_3d": a3,
        "area_uv": auv,
    }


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

    from skimage.measure import approximate_polygon

    cs = find_contours(np.pad(mask.astype(np.float64), 1), 0.5)
    if tolerance > 0:
        cs = [approximate_polygon(c, float(tolerance)) for c in cs]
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
    from ._validate import nonneg_real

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
        from .io.zarr import open_movie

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
    from ._validate import check_alloc, positive_real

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


def points_to_3d(projection, points_rc) -> np.ndarray:
    """3D positions (N, 3) µm (Z, Y, X) of points given in pixel (row, col) coordinates.

    Bilinear interpolation of the positions map (NaN corners left out); NaN for points
    outside the layout. Extra leading coordinates (napari Points on a (C, L, H, W) image) are
    dropped: the last two columns are (row, col).
    """
    pos, _ = _positions_of(projection)
    rc = np.asarray(points_rc, dtype=np.float64)
    if rc.ndim == 1 and rc.size == 2:
        rc = rc[None]
    if rc.ndim != 2 or rc.shape[1] < 2:
        raise InputError(f"points_rc: expected (N, 2) (row, col) pixel coordinates, got {rc.shape}")
    rc = rc[:, -2:]
    if not np.all(np.isfinite(rc)):
        raise InputError(f"points_rc: non-finite coordinate (NaN or inf) at point {int(np.argmax(~np.isfinite(rc).all(1)))}")
    h, w = pos.shape[1:]
    out = _bilinear(pos, rc)
    far = (rc[:, 0] < -0.5) | (rc[:, 0] > h - 0.5) | (rc[:, 1] < -0.5) | (rc[:, 1] > w - 0.5)
    out[far] = np.nan
    return out


def tracks_to_3d(projections, tracks) -> np.ndarray:
    """Tracks on a projection movie -> 3D tracks.

    Parameters
    ----------
    projections : Projection, or sequence / dict of Projection indexed by frame
        One projection per frame (e.g. from a UV map carried through the movie); a single
        projection is used for every frame (a static surface).
    tracks : (N, 4) or (N, 3) array_like
        napari Tracks data ``(track_id, t, row, col)``, or ``(t, row, col)``.

    Returns
    -------
    (N, 5) ``(track_id, t, z, y, x)`` or (N, 4) ``(t, z, y, x)``, µm; NaN where a point is
    outside its frame's layout.
    """
    tr = np.asarray(tracks, dtype=np.float64)
    if tr.ndim != 2 or tr.shape[1] not in (3, 4):
        raise InputError(f"tracks: expected (N, 4) (track_id, t, row, col) or (N, 3) (t, row, col), got {tr.shape}")
    tcol = tr.shape[1] - 3
    t = tr[:, tcol]
    if np.any(np.mod(t, 1) != 0):
        raise InputError("tracks: the time column must hold integer frame indices")
    out = np.empty((len(tr), tr.shape[1] + 1))
    out[:, : tcol + 1] = tr[:, : tcol + 1]
    single = isinstance(projections, Projection) or (
        isinstance(projections, np.ndarray) and projections.ndim == 3
    )
    for ti in np.unique(t).astype(int):
        sel = t == ti
        if single:
            proj = projections
        else:
            try:
                proj = projections[ti]
            except (IndexError, KeyError):
                n = len(projections) if hasattr(projections, "__len__") else "?"
                raise InputError(f"tracks: frame {ti} has no projection (got {n} projections)") from None
        out[sel, tcol + 1 :] = points_to_3d(proj, tr[sel, tcol + 1 :])
    return out


def points_3d_to_uv(mesh: Mesh, points, *, return_distance: bool = False):
    """UV coordinates of 3D points: the closest point on the mesh surface, UV interpolated.

    Parameters
    ----------
    mesh : Mesh
        With a UV map on every face.
    points : (N, 3) array_like
        µm, (Z, Y, X).
    return_distance : bool
        Also return the distance (µm) from each point to the surface.

    Returns
    -------
    uv : (N, 2); and ``distance`` (N,) µm when asked. Use :func:`uv_to_pixel` for pixels.
    """
    import igl

    if not mesh.has_uv:
        raise InputError("mesh: points_3d_to_uv needs UV coordinates on every face")
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 1 and p.size == 3:
        p = p[None]
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"points: expected (N, 3) µm (Z, Y, X) 3D points, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError("points: non-finite coordinates")
    sqd, fi, cp = igl.point_mesh_squared_distance(p, mesh.vertices, mesh.faces)
    tri = mesh.vertices[mesh.faces[fi]]
    bc = igl.barycentric_coordinates(cp, tri[:, 0].copy(), tri[:, 1].copy(), tri[:, 2].copy())
    uvt = mesh.uv[mesh.uv_faces[fi]]
    uv = np.einsum("nk,nkd->nd", bc, uvt)
    if return_distance:
        return uv, np.sqrt(sqd)
    return uv


def labels_to_vertex_values(mesh: Mesh, projection, labels) -> np.ndarray:
    """The label under each mesh vertex (V,) int64: for a vertex-coloured napari Surface.

    Each vertex's UV (:func:`vertex_uv`) is mapped to its pixel on the projection's grid
    (nearest pixel); vertices outside the image get 0 (background).
    """
    pos, grid = _positions_of(projection)
    h, w = pos.shape[1:]
    lab = _check_labels(labels, (h, w))
    uv = vertex_uv(mesh)
    rcf = uv_to_pixel(np.nan_to_num(uv, nan=-10.0), (h, w), grid)
    # within half a pixel of the image (UV 0 and 1 with the centre grid): the edge pixel
    ok = np.all((rcf >= -0.5) & (rcf <= np.array([h, w]) - 0.5), axis=1) & np.isfinite(uv[:, 0])
    rc = np.clip(np.rint(rcf), 0, np.array([h, w]) - 1).astype(np.int64)
    out = np.zeros(mesh.n_vertices, dtype=np.int64)
    out[ok] = lab[rc[ok, 0], rc[ok, 1]]
    if not ok.all():
        warnings.warn(
            f"labels_to_vertex_values: {int((~ok).sum())} vertices have no UV pixel in the image; they get label 0",
            stacklevel=2,
        )
    return out
