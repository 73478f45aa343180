"""Seams: snapping picked points to vertices, pole-to-pole and geodesic edge paths, cutting a
surface open along a path, and the disk map of the cut (:func:`uv_from_seam`)."""

from __future__ import annotations

import numpy as np

from .._geometry import edge_keys, unique_edges
from ..errors import InputError
from ..types import Mesh
from ._common import (
    as_vertex_indices,
    check_real,
    check_uv_mesh,
    cut_topology,
    edge_graph,
    fix_mirror,
    normalize,
    principal_frame,
    require_area,
    require_topology,
    with_uv,
)
from ._disk import check_disk_args, disk_param
def closest_vertices(mesh: Mesh, points, max_distance: float | None = None) -> np.ndarray:
    """Snap 3D points (µm, Z, Y, X) to mesh vertices.

    Each point goes to the nearest corner of its closest surface triangle.

    Parameters
    ----------
    mesh : Mesh
    points : (N, 3) or (3,) array_like
        µm, (Z, Y, X), e.g. points picked in napari on the Surface layer.
    max_distance : float, optional
        µm; a point farther from the surface is an error. Default 5 % of the diagonal of the
        mesh's bounding box.

    Returns
    -------
    (N,) int64 vertex indices
    """
    import igl

    mesh = check_uv_mesh(mesh, "closest_vertices: mesh")
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"closest_vertices: points must be finite (N, 3) µm (Z, Y, X), got {points!r}") from None
    if p.ndim == 1:
        p = p[None]
    if p.ndim != 2 or p.shape[1] != 3 or not np.all(np.isfinite(p)):
        raise InputError(f"closest_vertices: points must be finite (N, 3) µm (Z, Y, X), got shape {p.shape}")
    if max_distance is None:
        used = np.unique(mesh.faces)
        max_distance = 0.05 * float(np.linalg.norm(np.ptp(mesh.vertices[used], axis=0)))
    elif check_real(max_distance, "max_distance", "closest_vertices") < 0:
        raise InputError(f"closest_vertices: max_distance must be >= 0 µm, got {max_distance!r}")
    d2, fi, cp = igl.point_mesh_squared_distance(p, mesh.vertices, mesh.faces)
    d = np.sqrt(d2)
    far = d > max_distance
    if far.any():
        k = int(np.argmax(far))
        raise InputError(
            f"closest_vertices: point {k} {p[k].tolist()} is {d[k]:.3g} µm from the surface "
            f"(max_distance {max_distance:.3g} µm); pick points on the mesh (µm, Z, Y, X)"
        )
    corners = mesh.faces[fi]  # (N, 3)
    dc = np.linalg.norm(mesh.vertices[corners] - cp[:, None, :], axis=2)
    return corners[np.arange(len(p)), np.argmin(dc, axis=1)].astype(np.int64)


def principal_poles(mesh: Mesh) -> np.ndarray:
    """The two extreme vertices along the surface's principal (longest) axis.

    The natural ends of a pole-to-pole seam on an elongated embryo
    (``uv_from_seam(mesh, geodesic_path(mesh, principal_poles(mesh)))``) or of a closed tube.
    The axis is that of the area-weighted covariance, its sign fixed so that its largest
    component is positive; the first pole is at the low end.

    Returns
    -------
    (2,) int64 vertex indices
    """
    mesh = check_uv_mesh(mesh, "principal_poles: mesh")
    require_area(mesh.vertices, mesh.faces, "principal_poles: mesh")
    c, ax = principal_frame(mesh.vertices, mesh.faces)
    used = np.unique(mesh.faces)
    h = (mesh.vertices[used] - c) @ ax[:, 0]
    return np.array([used[np.argmin(h)], used[np.argmax(h)]], dtype=np.int64)


def geodesic_path(mesh: Mesh, vertex_indices, closed: bool = False) -> np.ndarray:
    """Shortest edge path through the given vertices, in order.

    Dijkstra on the mesh's edge graph (edge weights = 3D lengths, µm); the result follows
    mesh edges, so it can serve as a seam for :func:`cut_along_path`. It is a discrete
    geodesic: longer than the exact one by a few percent on irregular meshes.

    Parameters
    ----------
    mesh : Mesh
    vertex_indices : sequence of int
        At least two vertices (e.g. from :func:`closest_vertices`).
    closed : bool
        Also join the last vertex back to the first.

    Returns
    -------
    (N,) int64 vertex path; consecutive entries share an edge.
    """
    mesh = check_uv_mesh(mesh, "geodesic_path: mesh")
    from scipy.sparse.csgraph import dijkstra

    idx = as_vertex_indices(vertex_indices, "vertex_indices", "geodesic_path", mesh.n_vertices)
    if len(idx) < 2:
        raise InputError(f"geodesic_path: vertex_indices needs at least 2 vertices, got {len(idx)}")
    g = edge_graph(mesh.vertices, mesh.faces)
    stops = list(idx) + ([idx[0]] if closed else [])
    src = np.unique(stops[:-1])
    _, pred = dijkstra(g, directed=False, indices=src, return_predecessors=True)
    row = {int(s): k for k, s in enumerate(src)}
    path = [int(stops[0])]
    for s, t in zip(stops[:-1], stops[1:]):
        if s == t:
            continue
        pr = pred[row[int(s)]]
        seg = [int(t)]
        while seg[-1] != s:
            nxt = pr[seg[-1]]
            if nxt < 0:
                raise InputError(f"geodesic_path: vertices {int(s)} and {int(t)} are not connected on the mesh")
            seg.append(int(nxt))
        path.extend(seg[::-1][1:])
    return np.asarray(path, dtype=np.int64)


def corner_copies(faces: np.ndarray, n_vertices: int, cut_keys: np.ndarray):
    """Split the corners around each vertex into wedges separated by cut (or boundary) edges.

    Returns ``(new_faces, new_to_old)``: corner ``(f, k)`` uses copy ``new_faces[f, k]`` of
    vertex ``new_to_old[new_faces[f, k]]``; copies are sorted by original vertex.
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    f = np.asarray(faces, np.int64)
    nf = len(f)
    ka = np.array([0, 1, 2])
    kb = np.array([1, 2, 0])
    # half-edge (face, k): from corner k to corner k+1
    hf = np.repeat(np.arange(nf), 3)
    hk = np.tile(ka, nf)
    va = f[hf, hk]
    vb = f[hf, kb[hk]]
    key = edge_keys(va, vb, n_vertices)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    same = ks[1:] == ks[:-1]
    h1, h2 = order[:-1][same], order[1:][same]
    keep = ~np.isin(ks[:-1][same], cut_keys)
    h1, h2 = h1[keep], h2[keep]
    # corner ids: 3 f + k. join the corners at va and at vb of the two faces on the edge
    c1a = 3 * hf[h1] + hk[h1]
    c1b = 3 * hf[h1] + kb[hk[h1]]
    # in face 2 find the corner holding va of half-edge 1 (works for either winding)
    f2 = hf[h2]
    k2a = np.argmax(f[f2] == va[h1][:, None], axis=1)
    k2b = np.argmax(f[f2] == vb[h1][:, None], axis=1)
    c2a = 3 * f2 + k2a
    c2b = 3 * f2 + k2b
    i = np.concatenate([c1a, c1b])
    j = np.concatenate([c2a, c2b])
    g = sp.coo_matrix((np.ones(len(i), np.int8), (i, j)), shape=(3 * nf, 3 * nf))
    _, lab = connected_components(g, directed=False)
    vert_of_corner = f.ravel()
    # renumber copies sorted by (original vertex, label)
    pair = vert_of_corner.astype(np.int64) * (lab.max() + 1) + lab
    uniq, inv = np.unique(pair, return_inverse=True)
    new_to_old = uniq // (lab.max() + 1)
    return inv.reshape(nf, 3).astype(np.int64), new_to_old.astype(np.int64)


def _require_one_piece(mesh: Mesh, what: str) -> dict:
    top = require_topology(mesh.faces, mesh.n_vertices, f"{what}: mesh")
    if top["n_components"] != 1:
        raise InputError(f"{what}: the mesh has {top['n_components']} connected components; cut one (ntc.largest_component)")
    return top


def _cut_keys(mesh: Mesh, keys: np.ndarray):
    """The mesh cut along the edges ``keys`` (:func:`edge_keys`): ``(cut, new_to_old, topology)``."""
    new_faces, new_to_old = corner_copies(mesh.faces, mesh.n_vertices, keys)
    cut = Mesh(mesh.vertices[new_to_old], new_faces, name=mesh.name)
    return cut, new_to_old, cut_topology(new_faces, len(new_to_old))


def _is_disk(ct: dict) -> bool:
    return ct["n_components"] == 1 and ct["n_boundary_loops"] == 1 and ct["euler"] == 1


def _path_keys(mesh: Mesh, path: np.ndarray, what: str, name: str = "path_vertices") -> np.ndarray:
    n = mesh.n_vertices
    f = mesh.faces
    e = unique_edges(f, n)
    ekeys = e[:, 0] * n + e[:, 1]  # edge_keys of the unique edges, sorted
    pk = edge_keys(path[:-1], path[1:], n)
    missing = ~np.isin(pk, ekeys)
    if missing.any():
        k = int(np.argmax(missing))
        raise InputError(
            f"{what}: {name} {int(path[k])} -> {int(path[k + 1])} (entries {k}, {k + 1}) "
            "is not an edge of the mesh; a seam must follow edges (use geodesic_path)"
        )
    return pk


def cut_along_path(mesh: Mesh, path_vertices) -> tuple[Mesh, np.ndarray]:
    """Cut a surface open along a vertex path so that it becomes a disk.

    The typical case is a closed genus-0 surface (an embryo) cut along a seam from pole to
    pole; a tube cut along a path from one boundary loop to the other, or a disk slit from
    its boundary, work too. Vertices on the seam are duplicated (one copy per side).

    Parameters
    ----------
    mesh : Mesh
        Edge- and vertex-manifold, connected.
    path_vertices : sequence of int
        A simple chain of mesh edges (consecutive vertices share an edge, no vertex twice),
        e.g. from :func:`geodesic_path`.

    Returns
    -------
    cut : Mesh
        The disk: vertices ``mesh.vertices[new_to_old]`` and faces indexing them (same face
        order as ``mesh``); no UV. Its faces are the ``uv_faces`` of a UV map of the cut.
    new_to_old : (V_cut,) int64
        Original vertex of each vertex of ``cut`` (sorted).

    Raises
    ------
    InputError
        The path is not a chain of edges, visits a vertex twice, is closed (it would cut the
        surface in two), or the cut surface is not a disk (e.g. a torus, or a tube path that
        does not join its two ends).
    """
    what = "cut_along_path"
    mesh = check_uv_mesh(mesh, f"{what}: mesh")
    path = as_vertex_indices(path_vertices, "path_vertices", what, mesh.n_vertices)
    if len(path) < 2:
        raise InputError(f"{what}: path_vertices needs at least 2 vertices (one edge), got {len(path)}")
    if path[0] == path[-1]:
        raise InputError(f"{what}: path_vertices is closed (starts and ends at vertex {int(path[0])}); a closed seam cuts the surface into two pieces, not into a disk")
    u, cnt = np.unique(path, return_counts=True)
    if np.any(cnt > 1):
        raise InputError(
            f"{what}: path_vertices visits vertex {int(u[np.argmax(cnt > 1)])} {int(cnt.max())} times; a seam must "
            "be a simple path (with geodesic_path: pick the points in order along the seam, so that the "
            "segments between them do not cross or retrace each other)"
        )
    top = _require_one_piece(mesh, what)
    pk = _path_keys(mesh, path, what)
    cut, new_to_old, ct = _cut_keys(mesh, pk)
    if not _is_disk(ct):
        raise InputError(
            f"{what}: cutting along the path does not give a disk (Euler characteristic "
            f"{ct['euler']}, {ct['n_boundary_loops']} boundary loops, {ct['n_components']} pieces; a disk has 1, 1, 1). "
            f"The mesh has Euler characteristic {top['euler']} and {top['n_boundary_loops']} boundary loops: on a closed "
            "genus-0 surface any open simple path works; on a tube the path must run from one boundary loop to the other"
        )
    return cut, new_to_old


def uv_from_seam(mesh: Mesh, path_vertices, method: str = "harmonic", boundary: str | None = None, n_iter: int = 20, margin: float = 0.0) -> Mesh:
    """Cut a closed surface open along a seam and map the resulting disk.

    ``cut_along_path`` then ``uv_disk``. For a sphere-like embryo, a seam from pole to pole
    (``geodesic_path(mesh, closest_vertices(mesh, [pole_a, pole_b]))``) gives a map with the
    seam on its boundary (each seam vertex has one UV copy per side).

    Parameters
    ----------
    mesh : Mesh
    path_vertices : sequence of int
        The seam (a simple chain of edges).
    method, boundary, n_iter, margin
        As in :func:`uv_disk`. The default, harmonic with the boundary on a circle, has no
        flipped triangles on well-shaped meshes; ``"slim"`` reduces the area distortion
        near the seam ends.

    Returns
    -------
    Mesh
        ``vertices`` and ``faces`` of ``mesh``; ``uv_faces`` index the seam copies.
    """
    what = "uv_from_seam"
    mesh = check_uv_mesh(mesh, f"{what}: mesh")
    method, boundary, n_iter, margin = check_disk_args(method, boundary, n_iter, margin, what)
    cut, _ = cut_along_path(mesh, path_vertices)
    uv = disk_param(cut.vertices, cut.faces, method, boundary, n_iter, what)
    uv = fix_mirror(uv, cut.faces)
    return with_uv(mesh, normalize(uv, margin), cut.faces)
