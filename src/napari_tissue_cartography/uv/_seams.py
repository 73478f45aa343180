"""Several seams: polylines picked on the surface turned into edge paths
(:func:`seam_paths`), the cut along all of them (:func:`cut_along_paths`) and the disk map of
that cut (:func:`uv_from_seams`), Blender-style UV design on a closed surface.

One seam is the case of :mod:`._seam` (whose helpers these generalise): a genus-0 surface cut
along one open path is a disk. With several seams the cut is a disk when the seams together
form a *tree* (connected, no closed loop) on a closed genus-0 surface; on a surface with
boundary, each group of connected seams must touch the boundary once; a genus-g surface
needs 2g loops through one point. Anything else is an :class:`InputError` that says what the
cut gave (pieces, boundary loops, Euler characteristic, the surface's genus) and why.
"""

from __future__ import annotations

import numpy as np

from .._geometry import edge_keys
from ..errors import InputError
from ._common import as_vertex_indices, check_uv_mesh, edge_graph, fix_mirror, normalize, with_uv
from ._disk import check_disk_args, disk_param
from ._seam import _cut_keys, _is_disk, _path_keys, _require_one_piece, closest_vertices, geodesic_path


def _as_seam_list(seams, what: str, name: str) -> list:
    if seams is None or isinstance(seams, (str, bytes)) or not hasattr(seams, "__len__") or (
            isinstance(seams, np.ndarray) and seams.ndim == 0):
        raise InputError(f"{what}: {name} must be a list of seams, got {seams!r}")
    out = list(seams)
    if not out:
        raise InputError(f"{what}: {name} is empty; give at least one seam")
    return out


def seam_paths(mesh, seams, *, join: bool = True, max_distance: float | None = None) -> list[np.ndarray]:
    """Edge paths of several seams picked as points on the surface.

    Each seam's points are snapped to vertices (:func:`closest_vertices`) and joined, in
    order, by shortest edge paths (:func:`geodesic_path`, Dijkstra on the edges, µm).

    Parameters
    ----------
    mesh : Mesh
    seams : sequence of (K_i, 3) array_like
        µm, (Z, Y, X); each seam at least 2 points, in order along it.
    join : bool
        A seam that meets neither an earlier seam nor the surface's boundary is extended, from
        its end nearer to them, by the shortest edge path onto them, so that the seams form one
        tree (a seam through the tip of a protrusion can then be picked from the tip to
        anywhere near the first seam). With ``join=False`` such a seam stays apart and
        :func:`cut_along_paths` reports the cut that is not a disk.
    max_distance : float, optional
        µm; a point farther from the surface is an error (default as in
        :func:`closest_vertices`).

    Returns
    -------
    list of (N_i,) int64 vertex paths, one per seam (consecutive entries share an edge).

    Raises
    ------
    InputError
        Not a list of seams, a seam with fewer than 2 points or with points off the surface
        (the error names the seam and the point).
    """
    what = "seam_paths"
    mesh = check_uv_mesh(mesh, f"{what}: mesh")
    seams = _as_seam_list(seams, what, "seams")
    paths = []
    for i, pts in enumerate(seams):
        try:
            p = np.asarray(pts, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"{what}: seams[{i}] must be (K, 3) µm points (Z, Y, X), got {pts!r}") from None
        if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2:
            raise InputError(
                f"{what}: seams[{i}] needs at least 2 points (K, 3) µm (Z, Y, X) picked on the surface, got shape {p.shape}"
            )
        try:
            idx = closest_vertices(mesh, p, max_distance)
        except InputError as e:
            raise InputError(f"{what}: seams[{i}]: {e}") from None
        idx = idx[np.r_[True, idx[1:] != idx[:-1]]]  # two clicks on one vertex
        if len(idx) < 2:
            raise InputError(f"{what}: seams[{i}]: its points all snap to vertex {int(idx[0])}; pick points farther apart")
        paths.append(geodesic_path(mesh, idx))
    if join and len(paths) > 1:
        paths = _join(mesh, paths)
    return paths


def _join(mesh, paths: list[np.ndarray]) -> list[np.ndarray]:
    from scipy.sparse.csgraph import dijkstra

    from .._geometry import boundary_loops

    bnd = boundary_loops(mesh.faces, mesh.n_vertices)
    anchor = np.zeros(mesh.n_vertices, bool)
    for loop in bnd:
        anchor[loop] = True
    anchor[paths[0]] = True
    g = None
    out = [paths[0]]
    for path in paths[1:]:
        if not anchor[path].any():
            g = edge_graph(mesh.vertices, mesh.faces) if g is None else g
            ends = np.array([path[0], path[-1]])
            dist, pred = dijkstra(g, directed=False, indices=ends, return_predecessors=True)
            targets = np.flatnonzero(anchor)
            k, j = np.unravel_index(np.argmin(dist[:, targets]), (2, len(targets)))
            if np.isfinite(dist[k, targets[j]]):
                link = [int(targets[j])]
                while link[-1] != ends[k]:
                    link.append(int(pred[k, link[-1]]))
                link = np.asarray(link, np.int64)  # anchor ... end
                path = np.concatenate([link, path[1:]]) if k == 0 else np.concatenate([path, link[::-1][1:]])
        anchor[path] = True
        out.append(path)
    return out


def _seam_graph(keys: np.ndarray, n: int) -> tuple[int, int]:
    """(groups, independent closed loops) of the graph of the seam edges ``keys``."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    a, b = keys // n, keys % n
    nodes, inv = np.unique(np.concatenate([a, b]), return_inverse=True)
    ia, ib = inv[: len(a)], inv[len(a):]
    g = sp.coo_matrix((np.ones(len(a)), (ia, ib)), shape=(len(nodes), len(nodes)))
    nc = connected_components(g, directed=False)[0]
    return int(nc), int(len(keys) - len(nodes) + nc)


def cut_along_paths(mesh, paths) -> tuple:
    """Cut a surface open along several vertex paths (seams) so that it becomes a disk.

    The generalisation of :func:`cut_along_path`: the cut is the union of the paths' edges
    (paths may share vertices and edges: a seam may start on another, cross it or run along
    it). Vertices on the cut are duplicated, one copy per side.

    Parameters
    ----------
    mesh : Mesh
        Edge- and vertex-manifold, connected, consistently wound.
    paths : sequence of sequences of int
        Each a chain of mesh edges (consecutive vertices share an edge), e.g. from
        :func:`seam_paths` or :func:`geodesic_path`.

    Returns
    -------
    cut : Mesh
        The disk (vertices ``mesh.vertices[new_to_old]``, same face order, no UV).
    new_to_old : (V_cut,) int64

    Raises
    ------
    InputError
        A path that is not a chain of edges, or a cut that is not a disk: the message gives
        the cut's pieces, boundary loops and Euler characteristic, the surface's genus and
        boundary loops, the seams' groups and closed loops, and what to change.
    """
    what = "cut_along_paths"
    mesh = check_uv_mesh(mesh, f"{what}: mesh")
    paths = _as_seam_list(paths, what, "paths")
    keys = []
    for i, pv in enumerate(paths):
        p = as_vertex_indices(pv, f"paths[{i}]", what, mesh.n_vertices)
        if len(p) < 2:
            raise InputError(f"{what}: paths[{i}] needs at least 2 vertices (one edge), got {len(p)}")
        keys.append(_path_keys(mesh, p, what, f"paths[{i}]"))
    top = _require_one_piece(mesh, what)
    keys = np.unique(np.concatenate(keys))
    cut, new_to_old, ct = _cut_keys(mesh, keys)
    if not _is_disk(ct):
        nb = top["n_boundary_loops"]
        genus = (2 - top["euler"] - nb) // 2
        groups, loops = _seam_graph(keys, mesh.n_vertices)
        if ct["n_components"] > 1:
            why = (f"the seams contain {loops} closed loop(s), which cut the surface into {ct['n_components']} pieces; "
                   "remove a seam (or a point) so that no seam closes a loop")
        elif genus > 0 and loops < 2 * genus:
            why = (f"the surface has genus {genus} (handles): a disk needs {2 * genus} seam loops through one point "
                   "(one around and one along each handle)")
        elif groups > 1 or (nb and ct["n_boundary_loops"] > 1):
            why = (f"the seams form {groups} separate group(s) (not joined to each other{' or to the boundary' if nb else ''}); "
                   "start each seam on an earlier one, or let them be joined (seam_paths with join on; in the UV "
                   "widget: 'join seams into one cut')")
        else:
            why = "the seams and the surface's boundary do not leave a single disk"
        raise InputError(
            f"{what}: cutting along the {len(paths)} seam(s) does not give a disk: {ct['n_components']} piece(s), "
            f"{ct['n_boundary_loops']} boundary loop(s), Euler characteristic {ct['euler']} (a disk has 1, 1, 1). "
            f"The surface: genus {genus}, {nb} boundary loop(s), Euler characteristic {top['euler']}. {why[0].upper() + why[1:]}"
        )
    return cut, new_to_old


def uv_from_seams(mesh, paths, method: str = "harmonic", boundary: str | None = None, n_iter: int = 20,
                  margin: float = 0.0):
    """Cut a surface open along several seams and map the resulting disk.

    :func:`cut_along_paths` then the disk map of :func:`uv_disk` (``method`` harmonic, LSCM,
    ARAP or SLIM; ``boundary`` free, circle or square). The seams are on the map's boundary,
    each seam vertex with one UV copy per side (a vertex where seams meet, one per wedge).

    Parameters
    ----------
    mesh : Mesh
    paths : sequence of sequences of int
        The seams as vertex paths (:func:`seam_paths` from picked points).
    method, boundary, n_iter, margin
        As in :func:`uv_disk`; default harmonic on a circle. For low angle distortion on a
        surface with protrusions use ``"lscm"`` or ``"slim"`` with a free boundary.

    Returns
    -------
    Mesh
        ``vertices`` and ``faces`` of ``mesh``; ``uv_faces`` index the seam copies.
    """
    what = "uv_from_seams"
    mesh = check_uv_mesh(mesh, f"{what}: mesh")
    method, boundary, n_iter, margin = check_disk_args(method, boundary, n_iter, margin, what)
    cut, _ = cut_along_paths(mesh, paths)
    uv = disk_param(cut.vertices, cut.faces, method, boundary, n_iter, what)
    uv = fix_mirror(uv, cut.faces)
    return with_uv(mesh, normalize(uv, margin), cut.faces)


def seam_uv_edges(mesh, paths) -> list[np.ndarray]:
    """The UV segments of each seam on a map made by :func:`uv_from_seams`: for seam ``i`` an
    (E_i, 2, 2) array of (u, v) segment ends, both sides of the cut (for drawing the seams on
    the map)."""
    mesh = check_uv_mesh(mesh, "seam_uv_edges: mesh")
    if mesh.uv is None:
        raise InputError("seam_uv_edges: mesh has no UV map")
    n = mesh.n_vertices
    f, t = mesh.faces, mesh.uv_faces
    nxt = [1, 2, 0]
    okey = edge_keys(f.ravel(), f[:, nxt].ravel(), n)
    ua, ub = t.ravel(), t[:, nxt].ravel()
    out = []
    for pv in _as_seam_list(paths, "seam_uv_edges", "paths"):
        p = as_vertex_indices(pv, "paths", "seam_uv_edges", n)
        on = np.isin(okey, edge_keys(p[:-1], p[1:], n)) & (ua >= 0) & (ub >= 0)
        out.append(np.stack([mesh.uv[ua[on]], mesh.uv[ub[on]]], axis=1))
    return out
