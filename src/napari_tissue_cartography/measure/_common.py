"""Input helpers and pixel ↔ UV coordinates of a projection. (see :mod:`napari_tissue_cartography.measure`)."""

from __future__ import annotations

import numpy as np

from .._project import _check_grid, _check_size
from ..errors import InputError
from ..types import Mesh, Projection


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
    """Fractional pixel (row, col) -> (u, v); the inverse of :func:`uv_to_pixel`.

    Parameters
    ----------
    rc : (N, 2) array_like
        Fractional pixel coordinates (row down, col right).
    size : int or (H, W)
    grid : {"center", "btc"}
        As in :func:`uv_to_pixel`.

    Returns
    -------
    (N, 2) float64 (u, v), v up (row 0 is v near 1).
    """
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
