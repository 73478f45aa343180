"""2D ↔ 3D: points and tracks to 3D, 3D points to UV, labels to vertex values. (see :mod:`napari_tissue_cartography.measure`)."""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import InputError
from ..types import Mesh, Projection
from ._common import _bilinear, _positions_of, uv_to_pixel, vertex_uv
from ._labels import _check_labels


def points_to_3d(projection, points_rc) -> np.ndarray:
    """3D positions (N, 3) µm (Z, Y, X) of points given in pixel (row, col) coordinates.

    Bilinear interpolation of the positions map (NaN corners left out); NaN for points
    outside the layout. Extra leading coordinates (napari Points on a (C, L, H, W) image) are
    dropped: the last two columns are (row, col).

    Parameters
    ----------
    projection : Projection or (3, H, W) positions array
    points_rc : (N, 2) or (N, k > 2) array_like
        Fractional pixel coordinates; the last two columns are (row, col).

    Returns
    -------
    (N, 3) float64, µm (Z, Y, X).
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

    Parameters
    ----------
    mesh : Mesh
        With the UV map the projection was made on.
    projection : Projection or (3, H, W) positions array
        Gives the grid (size and convention).
    labels : (H, W) int array_like
        On the projection's grid, 0 background.

    Returns
    -------
    (V,) int64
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
