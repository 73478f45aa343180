"""Projections of btc's Blender workflow: along an axis (view), cylindrical and spherical,
with proper seams at the wrap of the angle and one UV per face at the poles."""

from __future__ import annotations

import warnings

import numpy as np

from .._geometry import face_areas, orientation_flips, signed_uv_area
from ..errors import InputError
from ..types import Mesh
from ._common import (
    as_axis,
    check_margin,
    check_uv_mesh,
    normalize_used,
    normalize_uv,
    orthonormal_frame,
    principal_frame,
    with_uv,
)
def uv_axis(mesh: Mesh, axis: int = 0, directions=None, margin: float = 0.0) -> Mesh:
    """Orthographic projection along a coordinate axis (Blender's "project from view").

    The two remaining axes (rows, columns) in (Z, Y, X) order give ``u`` = the column axis
    and ``v`` = minus the row axis, so that the UV image looks like napari's view of the
    volume along ``axis`` (e.g. ``axis=0``: u = X, v = -Y, the usual Z projection). Seamless
    and distortion-free for a height field over that plane; a surface that folds over along
    the projection (front and back) gets a warning.

    Parameters
    ----------
    mesh : Mesh
    axis : {0, 1, 2}
        Projection direction: 0 = Z, 1 = Y, 2 = X.
    directions : ((3,), (3,)) array_like, optional
        Instead of ``axis``: the (Z, Y, X) directions that become ``u`` and ``v``
        (btc's ``project_from_axis(mesh, axis1, axis2)``), normalised.
    margin : float

    Returns
    -------
    Mesh
        One UV per vertex (``uv_faces == faces``).
    """
    mesh = check_uv_mesh(mesh, "uv_axis: mesh")
    margin = check_margin(margin, "uv_axis")
    if directions is not None:
        try:
            d = np.asarray(directions, dtype=np.float64)
        except (TypeError, ValueError):
            d = np.zeros(0)
        if d.shape != (2, 3) or not np.all(np.isfinite(d)) or np.any(np.linalg.norm(d, axis=1) == 0):
            raise InputError(f"uv_axis: directions must be two non-zero (Z, Y, X) vectors, got {directions!r}")
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        if abs(d[0] @ d[1]) > 1 - 1e-9:
            raise InputError("uv_axis: the two directions are parallel")
        uv = mesh.vertices @ d.T
        axis_txt = "the projection"
    else:
        if isinstance(axis, bool) or np.ndim(axis) != 0 or axis not in (0, 1, 2):
            raise InputError(f"uv_axis: axis must be 0 (Z), 1 (Y) or 2 (X), got {axis!r}")
        axis = int(axis)
        r, c = [k for k in range(3) if k != axis]
        uv = np.stack([mesh.vertices[:, c], -mesh.vertices[:, r]], axis=1)
        axis_txt = f"axis {axis}"
    sa = signed_uv_area(uv, mesh.faces)
    a = face_areas(mesh.vertices, mesh.faces)
    # folded = flipped against the area-weighted majority; faces seen (nearly) edge-on are not
    folded = orientation_flips(sa, a)["flipped"] & (np.abs(sa) > 1e-12 * max(a.max(), 1e-300))
    if folded.any():
        warnings.warn(
            f"uv_axis: {int(folded.sum())} of {mesh.n_faces} faces fold back along {axis_txt} "
            "(the surface is not a height field over that plane): their UV triangles overlap others",
            stacklevel=2,
        )
    return with_uv(mesh, normalize_used(uv, mesh.faces, margin), mesh.faces.copy())


def _axis_frame(mesh: Mesh, axis, center, what: str):
    """Centre and unit axis: the given axis or the principal one, through the given centre or
    the area centroid. Without a given centre the axis is re-aimed through the two extreme
    vertices along it when these lie close to it (closed surfaces), so that the poles are
    vertices: a pole that falls inside a face would smear that face across the map."""
    V, Fa = mesh.vertices, mesh.faces
    c0, ax = principal_frame(V, Fa)
    if center is not None:
        try:
            c = np.asarray(center, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            c = np.zeros(0)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise InputError(f"{what}: center must be a finite (Z, Y, X) point in µm, got {center!r}")
    else:
        c = c0
    a = as_axis(axis, f"{what}: axis") if axis is not None else ax[:, 0]
    if center is None:
        used = np.unique(Fa)
        h = (V[used] - c) @ a
        p0, p1 = V[used[np.argmin(h)]], V[used[np.argmax(h)]]
        rho = np.linalg.norm((V[used] - c) - np.outer(h, a), axis=1)
        r_mean = rho.mean()
        rad = lambda p: np.linalg.norm((p - c) - ((p - c) @ a) * a)  # noqa: E731
        if max(rad(p0), rad(p1)) < 0.25 * r_mean:
            a = (p1 - p0) / np.linalg.norm(p1 - p0)
            c = p0 + ((c - p0) @ a) * a
    return c, a


def _wrap_uv(mesh: Mesh, u: np.ndarray, v: np.ndarray, polar: np.ndarray, what: str):
    """Per-corner (u, v) with the wrap of u at 1 -> 0 cut as a seam and polar vertices
    getting one copy per face (u = mean of the face's other corners).

    ``u`` in [0, 1) per vertex. Returns (uv, uv_faces) with u possibly up to ~1 + one face.
    """
    Fa = mesh.faces
    cu = u[Fa].copy()
    cv = v[Fa].copy()
    cp = polar[Fa]
    big = np.where(cp, -np.inf, cu).max(axis=1)
    small = np.where(cp, np.inf, cu).min(axis=1)
    wrap = (big - small) > 0.5
    shift = wrap[:, None] & (cu < 0.5) & ~cp
    cu = cu + shift
    npol = (~cp).sum(axis=1)
    mean_u = np.where(cp, 0.0, cu).sum(axis=1) / np.maximum(npol, 1)
    cu = np.where(cp, mean_u[:, None], cu)
    still = (np.where(cp, -np.inf, cu).max(axis=1) - np.where(cp, np.inf, cu).min(axis=1)) > 0.5
    if still.any():
        warnings.warn(
            f"{what}: {int(still.sum())} faces surround the axis without a vertex on it; their UV "
            "triangles are smeared (pass an axis/center through vertices, or remesh)",
            stacklevel=3,
        )
    nf = len(Fa)
    corner = np.arange(3 * nf).reshape(nf, 3)
    nv = mesh.n_vertices
    key = np.where(cp, 2 * nv + corner, Fa * 2 + shift)
    uniq, first, inv = np.unique(key.ravel(), return_index=True, return_inverse=True)
    uv = np.stack([cu.ravel()[first], cv.ravel()[first]], axis=1)
    return uv, inv.reshape(nf, 3).astype(np.int64)


def _axis_coordinates(mesh: Mesh, axis, center, what: str):
    """Centre ``c``, offsets ``d = v - c`` and the coordinates (x, y, h, rho) of every vertex in
    the frame of the (aimed) axis: h along it, (x, y) across it, rho = hypot(x, y)."""
    c, a = _axis_frame(mesh, axis, center, what)
    e1, e2 = orthonormal_frame(a)
    d = mesh.vertices - c
    x, y, h = d @ e1, d @ e2, d @ a
    return c, d, x, y, h, np.hypot(x, y)


def uv_cylindrical(mesh: Mesh, axis=None, center=None, margin: float = 0.0) -> Mesh:
    """Cylindrical projection: u = angle around the axis, v = height along it.

    Seen from outside the axis, u increases counter-clockwise around ``axis`` and v
    towards ``+axis``. The wrap of the angle is a seam: faces that straddle it get duplicated
    UVs (u past 1), so no triangle is smeared across the map. Vertices on the axis (the
    poles of a closed surface) get one UV per face. The map is scaled to ``2π r̄ : height``,
    ``r̄`` the mean distance of the vertices from the axis, then normalised.

    Parameters
    ----------
    mesh : Mesh
    axis : int or (3,) array_like, optional
        Axis index (0 = Z, 1 = Y, 2 = X) or direction (Z, Y, X). Default: the principal
        (longest) axis of the surface. Without ``center``, the axis (given or principal) of
        a closed surface is aimed through its two extreme vertices along it when these lie
        near it, so that the poles are vertices.
    center : (3,) array_like, optional
        A point on the axis, µm. Default: the area-weighted centroid.
    margin : float

    Returns
    -------
    Mesh
    """
    what = "uv_cylindrical"
    mesh = check_uv_mesh(mesh, f"{what}: mesh")
    margin = check_margin(margin, what)
    c, d, x, y, h, rho = _axis_coordinates(mesh, axis, center, what)
    scale = float(np.linalg.norm(np.ptp(mesh.vertices[np.unique(mesh.faces)], axis=0)))
    polar = rho <= 1e-9 * scale
    u = np.mod(np.arctan2(y, x) / (2 * np.pi), 1.0)
    used = np.unique(mesh.faces)
    r_mean = float(rho[used][~polar[used]].mean()) if (~polar[used]).any() else 1.0
    uv, uvf = _wrap_uv(mesh, u, h, polar, what)
    uv[:, 0] *= 2 * np.pi * r_mean
    return with_uv(mesh, normalize_uv(uv, margin), uvf)


def uv_spherical(mesh: Mesh, center=None, axis=None, margin: float = 0.0) -> Mesh:
    """Spherical (latitude-longitude) projection: u = longitude / 2π, v = 1 - colatitude / π.

    Seen from outside, u increases counter-clockwise around ``axis`` and v towards the
    north pole (``+axis``). The longitude wrap is a seam with duplicated UVs; pole vertices
    get one UV per face, at the mean longitude of the face's other corners (as in a UV
    sphere). Aspect 2 : 1 (equator : meridian).

    Parameters
    ----------
    mesh : Mesh
    center : (3,) array_like, optional
        µm; default the area-weighted centroid.
    axis : int or (3,) array_like, optional
        Polar axis; default the principal (longest) axis. Without ``center``, the axis (given
        or principal) is aimed through the extreme vertices along it when they lie near it, so
        that the poles are vertices.
    margin : float

    Returns
    -------
    Mesh
    """
    what = "uv_spherical"
    mesh = check_uv_mesh(mesh, f"{what}: mesh")
    margin = check_margin(margin, what)
    c, d, x, y, h, rho = _axis_coordinates(mesh, axis, center, what)
    r = np.linalg.norm(d, axis=1)
    if np.any(r[np.unique(mesh.faces)] == 0):
        raise InputError(f"{what}: a vertex lies at the centre {c.tolist()}; pass another center")
    theta = np.arctan2(rho, h)
    polar = rho <= 1e-9 * r
    u = np.mod(np.arctan2(y, x) / (2 * np.pi), 1.0)
    v = 1.0 - theta / np.pi
    uv, uvf = _wrap_uv(mesh, u, v, polar, what)
    uv = uv * np.array([2 * np.pi, np.pi])
    return with_uv(mesh, normalize_uv(uv, margin), uvf)
