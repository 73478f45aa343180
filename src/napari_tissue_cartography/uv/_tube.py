"""Tube maps: an open tube (two boundary loops) or a closed elongated surface with two caps,
to a rectangle of the tube's circumference and length."""

from __future__ import annotations

import numpy as np

from .._geometry import compact_faces, edge_keys, face_areas, face_components, signed_uv_area
from ..errors import ComputationError, InputError
from ..types import Mesh
from ._common import (
    as_vertex_indices,
    check_margin,
    check_real,
    check_uv_mesh,
    edge_graph,
    fix_mirror,
    normalize,
    principal_frame,
    require_finite_uv,
    require_topology,
    with_uv,
)
from ._disk import disk_param
from ._seam import corner_copies, principal_poles
def _loop_length(V, loop):
    return float(np.linalg.norm(V[loop] - V[np.roll(loop, -1)], axis=1).sum())


def _harmonic(V, F, b, bc, what: str, step: str) -> np.ndarray:
    """igl.harmonic of one scalar with Dirichlet values ``bc`` at ``b``; ComputationError when
    libigl fails or returns non-finite values."""
    import igl

    try:
        x = igl.harmonic(V, F, b, np.asarray(bc, np.float64)[:, None], 1)
    except (RuntimeError, ValueError) as e:  # libigl's own failures (a factorisation, a bad system)
        raise ComputationError(f"{what}: libigl's {step} solve failed: {e}") from e
    return require_finite_uv(x, what, step)[:, 0]


def _tube_caps(mesh: Mesh, ends, cap_size: float, what: str):
    """Split a closed tube into (cap A faces, body faces, cap B faces) by the normalised
    geodesic coordinate s = d_A / (d_A + d_B) from the two end vertices."""
    from scipy.sparse.csgraph import dijkstra

    V, Fa = mesh.vertices, mesh.faces
    if ends is None:
        ends = principal_poles(mesh)
    if ends.shape != (2,) or ends[0] == ends[1]:
        raise InputError(f"{what}: ends must be two distinct vertex indices, got {ends.tolist()}")
    g = edge_graph(V, Fa)
    d = dijkstra(g, directed=False, indices=ends)
    with np.errstate(invalid="ignore"):
        s = d[0] / (d[0] + d[1])
    sf = s[Fa].mean(axis=1)
    label = np.ones(len(Fa), np.int64)  # 1 body
    for k, (sel, end) in enumerate(((sf < cap_size, ends[0]), (sf > 1 - cap_size, ends[1]))):
        # the cap is the connected piece of low-s faces around its end vertex
        sub = np.flatnonzero(sel)
        n, lab = face_components(Fa[sub], mesh.n_vertices)
        has_end = np.any(Fa[sub] == end, axis=1)
        if not has_end.any():
            raise InputError(f"{what}: cap {k} around end vertex {int(end)} is empty; increase cap_size")
        label[sub[lab == lab[np.argmax(has_end)]]] = 0 if k == 0 else 2
    # body faces with all three corners on a cap's rim would be flattened (v constant on
    # the rim): give them to the cap, until there are none
    for _ in range(50):
        moved = False
        for k in (0, 2):
            on_cap = np.zeros(mesh.n_vertices, bool)
            on_cap[Fa[label == k].ravel()] = True
            ear = (label == 1) & on_cap[Fa].all(axis=1)
            if ear.any():
                label[ear] = k
                moved = True
        if not moved:
            break
    return label, ends


def uv_tube(
    mesh: Mesh,
    ends=None,
    caps: str = "separate",
    cap_size: float = 0.1,
    margin: float = 0.0,
) -> Mesh:
    """Map a tube to a rectangle: u around, v along, aspect circumference : length.

    The tube is cut along the shortest edge path between its two ends; ``v`` is harmonic with
    ``v = 0`` and ``1`` on the two end loops, ``u`` harmonic with ``u = 0`` and ``1`` on the two
    sides of the cut (free on the loops). The rectangle is scaled to ``C × L`` with
    ``C = sqrt(A / ∫|∇u|²)`` and ``L = sqrt(A / ∫|∇v|²)``, ``A`` the tube's area: exactly the
    circumference and length of a cylinder, energy-weighted averages on other tubes (a
    tapering or bulging tube is not a rectangle, so its map has some conformal distortion).

    Parameters
    ----------
    mesh : Mesh
        Either an open tube (two boundary loops, Euler characteristic 0), or a closed
        genus-0 surface elongated like a tube (e.g. the *Drosophila* midgut), whose two caps
        are cut off along level sets of the normalised geodesic distance between its ends.
    ends : (2,) int, optional
        Closed tubes: the vertices at the two tips. Default: the extreme vertices along
        the principal axis. Open tubes: ``v = 0`` on the loop nearer ``ends[0]``; default the
        loop lower along the principal axis (oriented with its largest component positive).
    caps : {"separate", "none"}
        Closed tubes only: ``"separate"`` maps each cap to its own disk (harmonic, true
        scale) beside the rectangle; ``"none"`` leaves the cap faces without UV
        (``uv_faces == -1``, a partial map).
    cap_size : float
        Closed tubes only: the caps are the faces whose normalised geodesic coordinate
        ``s = d_A / (d_A + d_B)`` is below ``cap_size`` (resp. above ``1 - cap_size``).
    margin : float
        Border in the unit square, UV units.

    Returns
    -------
    Mesh
        Same vertices and faces; v = 0 at the first end (loop or cap), counter-clockwise
        for the faces' winding.
    """
    import igl
    from scipy.sparse.csgraph import dijkstra

    what = "uv_tube"
    mesh = check_uv_mesh(mesh, f"{what}: mesh")
    if not isinstance(caps, str) or caps not in ("separate", "none"):
        raise InputError(f"{what}: caps must be 'separate' or 'none', got {caps!r}")
    if not 0 < check_real(cap_size, "cap_size", what) < 0.5:
        raise InputError(f"{what}: cap_size must be in (0, 0.5), got {cap_size!r}")
    margin = check_margin(margin, what)
    V, Fa = mesh.vertices, mesh.faces
    n = mesh.n_vertices
    if ends is not None:
        ends = as_vertex_indices(ends, "ends", what, n)
        if len(ends) < 1:
            raise InputError(f"{what}: ends must hold vertex indices, got {ends!r}")
    # an inconsistent winding is refused here: the two sides of the seam need it
    top = require_topology(Fa, n, f"{what}: mesh")
    if top["n_components"] != 1:
        raise InputError(f"{what}: the mesh has {top['n_components']} connected components; use ntc.largest_component")
    closed = top["n_boundary_loops"] == 0 and top["euler"] == 2
    if not closed and not (top["n_boundary_loops"] == 2 and top["euler"] == 0):
        raise InputError(
            f"{what}: the mesh is not a tube: {top['n_boundary_loops']} boundary loops and Euler characteristic "
            f"{top['euler']} (an open tube has 2 and 0, a closed one 0 and 2)"
        )
    if closed:
        label, ends = _tube_caps(mesh, ends, cap_size, what)
    else:
        label = np.ones(len(Fa), np.int64)
    body = np.flatnonzero(label == 1)
    bt = require_topology(Fa[body], n, f"{what}: tube body")
    if bt["n_components"] != 1 or bt["n_boundary_loops"] != 2 or bt["euler"] != 0:
        raise InputError(
            f"{what}: without its caps the surface is not a tube ({bt['n_boundary_loops']} boundary loops, Euler "
            f"characteristic {bt['euler']}, {bt['n_components']} pieces); try another cap_size or ends"
        )
    loop_a, loop_b = bt["boundary_loops"]
    if not closed:
        # v = 0 at the loop nearer ends[0], or lower along the principal axis
        if ends is not None:
            e0 = ends
            da = np.linalg.norm(V[loop_a] - V[e0[0]], axis=1).min()
            db = np.linalg.norm(V[loop_b] - V[e0[0]], axis=1).min()
            swap = db < da
        else:
            c0, ax = principal_frame(V, Fa)
            swap = ((V[loop_b] - c0) @ ax[:, 0]).mean() < ((V[loop_a] - c0) @ ax[:, 0]).mean()
        if swap:
            loop_a, loop_b = loop_b, loop_a
    else:
        # loop A is the one bounding cap 0
        cap0_verts = np.unique(Fa[label == 0])
        if not np.isin(loop_a, cap0_verts).all():
            loop_a, loop_b = loop_b, loop_a
    # seam: shortest edge path from loop A to loop B over the body
    g = edge_graph(V, Fa[body])
    dist, pred, src = dijkstra(g, directed=False, indices=loop_a, min_only=True, return_predecessors=True)
    tgt = int(loop_b[np.argmin(dist[loop_b])])
    if not np.isfinite(dist[tgt]):
        raise InputError(f"{what}: the two ends of the tube are not connected")
    path = [tgt]
    while pred[path[-1]] >= 0:
        path.append(int(pred[path[-1]]))
    path = np.asarray(path[::-1], np.int64)  # from loop A to loop B
    cut_keys = edge_keys(path[:-1], path[1:], n)
    if closed:
        for lp in (loop_a, loop_b):
            cut_keys = np.concatenate([cut_keys, edge_keys(lp, np.roll(lp, -1), n)])
    new_faces, new_to_old = corner_copies(Fa, n, cut_keys)
    nc = len(new_to_old)
    Vc = V[new_to_old]
    # --- body: harmonic v (along) and u (around)
    Fb = new_faces[body]
    used_b, Fbc = compact_faces(Fb, nc)
    Vb = Vc[used_b]
    old_b = new_to_old[used_b]
    ia = np.flatnonzero(np.isin(old_b, loop_a))
    ib = np.flatnonzero(np.isin(old_b, loop_b))
    v_al = _harmonic(Vb, Fbc, np.concatenate([ia, ib]), np.concatenate([np.zeros(len(ia)), np.ones(len(ib))]), what, "harmonic v")
    # the two sides of the seam: corners of the faces left of the directed seam edges
    fb_old = Fa[body]
    seam_keys = path[:-1] * n + path[1:]
    left = []
    for k in range(3):
        k1 = (k + 1) % 3
        hit = np.isin(fb_old[:, k] * n + fb_old[:, k1], seam_keys)
        left += [Fbc[hit, k], Fbc[hit, k1]]
    on_seam = np.flatnonzero(np.isin(old_b, path))
    iL = np.unique(np.concatenate(left))
    iR = np.setdiff1d(on_seam, iL)
    if len(iL) != len(path) or len(iR) != len(path):
        raise InputError(f"{what}: could not separate the two sides of the seam (is the mesh consistently oriented?)")
    u_al = _harmonic(Vb, Fbc, np.concatenate([iL, iR]), np.concatenate([np.ones(len(iL)), np.zeros(len(iR))]), what, "harmonic u")
    # physical size from the Dirichlet energies: for a cylinder of circumference C and
    # length L, ∫|∇u|² = A / C² and ∫|∇v|² = A / L² (exact there, a mean elsewhere)
    area = face_areas(V, Fa[body]).sum()
    lap = igl.cotmatrix(Vb, Fbc)
    e_u = max(float(-u_al @ (lap @ u_al)), 1e-300)
    e_v = max(float(-v_al @ (lap @ v_al)), 1e-300)
    if not (np.isfinite(e_u) and np.isfinite(e_v)):
        raise ComputationError(f"{what}: the Dirichlet energies of the tube map are not finite (degenerate triangles?)")
    circ = float(np.sqrt(area / e_u))
    length = float(np.sqrt(area / e_v))
    uvb = np.stack([u_al * circ, v_al * length], axis=1)
    if signed_uv_area(uvb, Fbc).sum() < 0:
        uvb[:, 0] = circ - uvb[:, 0]
    uv = np.zeros((nc, 2))
    uv[used_b] = uvb
    uvf = new_faces.copy()
    if closed:
        if caps == "none":
            uvf[label != 1] = -1
        else:
            gap = 0.03 * max(circ, length)
            x0 = circ + gap
            placed = []
            for k, lp in ((0, loop_a), (2, loop_b)):
                sel = np.flatnonzero(label == k)
                ct = require_topology(Fa[sel], n, f"{what}: cap {k // 2}")
                if ct["n_components"] != 1 or ct["n_boundary_loops"] != 1 or ct["euler"] != 1:
                    raise InputError(f"{what}: cap {k // 2} is not a disk; try another cap_size or ends")
                used_c, Fcc = compact_faces(new_faces[sel], nc)
                uvc = disk_param(Vc[used_c], Fcc, "harmonic", "circle", 0, what)
                uvc = fix_mirror(uvc, Fcc)
                r = _loop_length(V, lp) / (2 * np.pi)
                placed.append((used_c, uvc, r))
            (ua, uva, ra), (ub, uvbb, rb) = placed
            if 2 * ra + gap + 2 * rb <= length:  # stack the caps beside the rectangle
                ca = (x0 + ra, ra)
                cb = (x0 + rb, length - rb)
            else:
                ca = (x0 + ra, ra)
                cb = (x0 + 2 * ra + gap + rb, rb)
            uv[ua] = uva + np.asarray(ca)
            uv[ub] = uvbb + np.asarray(cb)
    used = np.unique(uvf[uvf >= 0])
    remap = np.full(nc, -1, np.int64)
    remap[used] = np.arange(len(used))
    uvf = np.where(uvf >= 0, remap[np.maximum(uvf, 0)], -1)
    return with_uv(mesh, normalize(uv[used], margin), uvf)
