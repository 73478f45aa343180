"""Distortion of a projection: Jacobian, metric, area factor, angle distortion; of a mesh's UV map. (see :mod:`napari_tissue_cartography.measure`)."""

from __future__ import annotations

import numpy as np
from scipy import ndimage as ndi

from ..errors import InputError
from ..types import Mesh
from ._common import _JUMP_RATIO, _positions_of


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
    from .. import _kernels as K
    from .._project import _KERNEL_LOCK

    h, w = shape
    corner_uv = np.ascontiguousarray(mesh.uv[mesh.uv_faces], dtype=np.float64)
    ok = np.ones(mesh.n_faces, dtype=np.bool_)
    dummy = np.zeros((mesh.n_faces, 3, 1))
    out = np.empty((1, h, w))
    face_id = np.empty((h, w), dtype=np.int32)
    au, bu, av, bv = K.grid_affine(h, w, grid)
    # the projection stage serialises its parallel kernels (one shared thread pool)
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


def _check_same_mesh(projection, mesh) -> None:
    """Refuse a ``mesh`` other than the one that made ``projection`` (its sidecar's
    ``mesh_hash``): its per-face Jacobian would silently describe another map."""
    stored = (getattr(projection, "metadata", None) or {}).get("mesh_hash")
    if stored is None:
        return
    from ..mesh import mesh_hash

    if not isinstance(mesh, Mesh):
        raise InputError(f"mesh: expected a Mesh with a UV map, got {type(mesh).__name__}")
    got = mesh_hash(mesh)
    if got != stored:
        raise InputError(
            f"mesh: not the mesh that made the projection (its hash {got}, the projection's mesh_hash "
            f"{stored}); pass the mesh the projection was made from, or leave mesh out to use the positions"
        )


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
        _check_same_mesh(projection, mesh)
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
    if mesh is not None:
        _check_same_mesh(projection, mesh)  # before the projection is reduced to its positions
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

    Parameters
    ----------
    projection : Projection or (3, H, W) array
        Its ``positions`` (µm, Z, Y, X; NaN outside the layout).
    mesh : Mesh, optional
        The mesh (with UV) that made the projection: exact per-face Jacobian.
    grid : {"center", "btc"}, optional
        Overrides the projection's grid (see :func:`pixel_jacobian`).

    Returns
    -------
    (H, W) float64, ≥ 1; NaN as above.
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
            from .._grid import runs_to_mask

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
    from .._geometry import map_distortion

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
