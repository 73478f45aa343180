"""Disk maps: a surface with one boundary loop parametrised with libigl (harmonic, LSCM,
ARAP, SLIM), its boundary free, on a circle or on a square."""

from __future__ import annotations

import numpy as np

from .._geometry import boundary_loops, compact_faces, face_areas, signed_uv_area
from ..errors import ComputationError, InputError
from ..types import Mesh
from ._common import (
    DISK_BOUNDARIES,
    DISK_METHODS,
    check_int,
    check_margin,
    check_uv_mesh,
    fix_mirror,
    normalize,
    require_area,
    require_finite_uv,
    require_topology,
    with_uv,
)


def check_disk_args(method, boundary, n_iter, margin, what: str):
    """Validated ``(method, boundary, n_iter, margin)`` of a disk map."""
    if not isinstance(method, str) or method not in DISK_METHODS:
        raise InputError(f"{what}: method must be one of {DISK_METHODS}, got {method!r}")
    if boundary is None:
        boundary = "circle" if method == "harmonic" else "free"
    if not isinstance(boundary, str) or boundary not in DISK_BOUNDARIES:
        raise InputError(f"{what}: boundary must be one of {DISK_BOUNDARIES}, got {boundary!r}")
    if method == "harmonic" and boundary == "free":
        raise InputError(
            f"{what}: method='harmonic' needs a fixed boundary ('circle' or 'square'): a harmonic map with a "
            "free boundary is undefined (it collapses to a point); a free boundary is 'lscm', 'arap' or 'slim'"
        )
    n_iter = check_int(n_iter, "n_iter", what, minimum=1)
    return method, boundary, n_iter, check_margin(margin, what)


def square_boundary(V: np.ndarray, bnd: np.ndarray) -> np.ndarray:
    """(len(bnd), 2) positions of the boundary loop ``bnd`` on a square, counter-clockwise.

    The square has the loop's 3D perimeter (side = perimeter / 4, µm); its four corners are
    the boundary vertices nearest to the quarter points of the arc length (so that each corner
    is a vertex and no boundary edge is bent), the vertices in between are spaced by arc
    length along each side.
    """
    seg = np.linalg.norm(V[bnd] - V[np.roll(bnd, -1)], axis=1)
    perim = float(seg.sum())
    s = np.concatenate([[0.0], np.cumsum(seg)[:-1]])  # arc length at each boundary vertex
    n = len(bnd)
    if n < 4:
        raise InputError(f"boundary='square': the boundary loop has {n} vertices; a square needs at least 4")
    corners = [0]
    for k in (1, 2, 3):
        c = int(np.argmin(np.abs(s - k * perim / 4)))
        corners.append(min(max(c, corners[-1] + 1), n - (4 - k)))  # distinct, in order
    corners.append(n)
    side = perim / 4
    square = np.array([[0.0, 0.0], [side, 0.0], [side, side], [0.0, side], [0.0, 0.0]])
    out = np.empty((n, 2))
    s_end = np.append(s, perim)
    for k in range(4):
        a, b = corners[k], corners[k + 1]
        t = (s_end[a:b] - s_end[a]) / max(s_end[b] - s_end[a], 1e-300)
        out[a:b] = square[k] + t[:, None] * (square[k + 1] - square[k])
    return out


def disk_param(V: np.ndarray, F: np.ndarray, method: str, boundary: str, n_iter: int, what: str) -> np.ndarray:
    """UV of a compact disk mesh (every vertex used, one boundary loop), raw scale.

    Raises ComputationError when libigl fails or returns non-finite UVs.
    """
    import igl

    bnd = boundary_loops(F, len(V))[0]  # in face winding order: the disk lies to its left
    # the circle gets the 3D perimeter's radius so that every method has a physical scale
    perim = np.linalg.norm(V[bnd] - V[np.roll(bnd, -1)], axis=1).sum()
    radius = perim / (2 * np.pi)
    try:
        if boundary == "square":
            circle = square_boundary(V, bnd)  # the fixed boundary ("circle" below) is the square
        else:
            circle = igl.map_vertices_to_circle(np.asfortranarray(V), bnd.astype(np.int32)) * radius
            circle = np.ascontiguousarray(circle)
        if method == "harmonic":
            uv = igl.harmonic(V, F, bnd, circle, 1)
        elif method == "lscm":
            if boundary != "free":
                b, bc = bnd, circle
            else:
                # two pinned boundary vertices far apart fix translation, rotation and scale
                d = np.linalg.norm(V[bnd] - V[bnd[0]], axis=1)
                j = int(np.argmax(d))
                b = np.array([bnd[0], bnd[j]], np.int64)
                bc = np.array([[0.0, 0.0], [d[j], 0.0]])
            uv, _ = igl.lscm(V, F, b, bc)
        else:
            init = require_finite_uv(igl.harmonic(V, F, bnd, circle, 1), what, f"harmonic start of {method}")
            if method == "arap":
                if boundary == "free":
                    # start at the 3D area: the local-global iterations then only fix shapes
                    a_uv = np.abs(signed_uv_area(init, F)).sum()
                    init = init * np.sqrt(face_areas(V, F).sum() / max(a_uv, 1e-300))
                data = igl.ARAPData()
                # the dynamic variant (libigl's tutorial setting) diverges on closed-surface cuts
                data.with_dynamics = False
                data.max_iter = int(n_iter)
                if boundary != "free":
                    b, bc = bnd.astype(np.int32), circle
                else:
                    # one pinned vertex removes the translation null space of the global solve
                    b, bc = bnd[:1].astype(np.int32), init[bnd[:1]]
                igl.arap_precomputation(V, F, 2, b, data)
                uv = igl.arap_solve(bc, data, init)
            else:  # slim
                if boundary != "free":
                    b, bc, soft = bnd.astype(np.int32), np.asfortranarray(circle), 1e5
                else:
                    b, bc, soft = np.zeros(0, np.int32), np.zeros((0, 2), order="F"), 0.0
                data = igl.slim_precompute(
                    np.asfortranarray(V),
                    np.asfortranarray(F.astype(np.int32)),
                    np.asfortranarray(init),
                    igl.SYMMETRIC_DIRICHLET,
                    b,
                    bc,
                    soft,
                )
                uv = np.ascontiguousarray(igl.slim_solve(data, int(n_iter)))
    except (RuntimeError, ValueError) as e:  # libigl's own failures (a factorisation, a bad system)
        raise ComputationError(f"{what}: libigl's {method} solve failed: {e}") from e
    return require_finite_uv(uv, what, f"{method} solve")


def require_disk(top: dict, what: str):
    nl = top["n_boundary_loops"]
    if top["n_components"] != 1:
        raise InputError(f"{what}: the mesh has {top['n_components']} connected components; a disk map needs one (use ntc.largest_component)")
    if nl != 1 or top["euler"] != 1:
        hint = ""
        if nl == 0 and top["euler"] == 2:
            hint = " It is a closed (sphere-like) surface: cut it open with uv_from_seam, or use uv_spherical / uv_atlas."
        elif nl == 2 and top["euler"] == 0:
            hint = " It is a tube (cylinder topology): use uv_tube."
        raise InputError(
            f"{what}: the mesh is not a disk: {nl} boundary loops and Euler characteristic "
            f"{top['euler']} (a disk has 1 and 1).{hint}"
        )


def uv_disk(mesh: Mesh, method: str = "lscm", boundary: str | None = None, n_iter: int = 20, margin: float = 0.0) -> Mesh:
    """Parametrise a disk-topology surface (one boundary loop, Euler characteristic 1).

    Parameters
    ----------
    mesh : Mesh
        An edge- and vertex-manifold, connected, consistently wound mesh with one boundary
        loop. Vertices that no face uses get no UV.
    method : {"lscm", "harmonic", "arap", "slim"}
        ``"harmonic"``: cotangent-harmonic map with the boundary on a circle (arc-length
        spacing; ``igl.harmonic``). ``"lscm"``: least-squares conformal map (``igl.lscm``); free
        boundary pinned at two far-apart boundary vertices, or the boundary on the circle.
        ``"arap"``: as-rigid-as-possible (``igl.arap_solve``, local-global, ``n_iter``
        iterations, static) from the harmonic map scaled to the 3D area. ``"slim"``: symmetric-Dirichlet energy with SLIM
        (``igl.slim_solve``, ``n_iter`` iterations) from the harmonic map; it keeps the map free
        of flips.
    boundary : {"free", "circle", "square"}, optional
        ``"free"``: the solver places the boundary (LSCM, ARAP, SLIM only; undefined for a
        harmonic map); ``"circle"``: the boundary on a circle of the loop's 3D perimeter, spaced
        by arc length; ``"square"``: on a square of that perimeter, four boundary vertices at
        its corners (:func:`square_boundary`). With a fixed boundary ARAP keeps it exactly and
        SLIM softly (weight 1e5). Default: ``"circle"`` for harmonic, ``"free"`` otherwise.
    n_iter : int
        Iterations of ARAP / SLIM (>= 1).
    margin : float
        Border left in the unit square (UV units).

    Returns
    -------
    Mesh
        Same vertices and faces, ``uv`` one row per used vertex, normalised into the unit
        square (aspect kept), counter-clockwise for the faces' winding.

    Raises
    ------
    InputError
        A bad argument, or a mesh that is not a consistently wound manifold disk.
    ComputationError
        libigl failed or returned non-finite UVs.
    """
    what = "uv_disk"
    mesh = check_uv_mesh(mesh, f"{what}: mesh")
    method, boundary, n_iter, margin = check_disk_args(method, boundary, n_iter, margin, what)
    top = require_topology(mesh.faces, mesh.n_vertices, f"{what}: mesh")
    require_disk(top, f"{what}: mesh")
    require_area(mesh.vertices, mesh.faces, f"{what}: mesh")
    used, fc = compact_faces(mesh.faces, mesh.n_vertices)
    uv = disk_param(mesh.vertices[used], fc, method, boundary, n_iter, what)
    uv = fix_mirror(uv, fc)
    return with_uv(mesh, normalize(uv, margin), fc)
