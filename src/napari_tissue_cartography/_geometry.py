"""Array-only geometry primitives: the bottom floor every stage builds on.

Functions here take and return plain arrays (vertices ``(V, 3)`` float µm in (Z, Y, X) order,
faces ``(F, 3)`` int, UVs ``(T, 2)`` in the unit square; see ``docs/conventions.md``). They
import nothing from the package but :mod:`.errors`, so any module may use them without an
import circle, and they do not validate beyond what their own arithmetic needs: the public
functions that call them check their arguments first.

This module is the one home of

* edge keys, unique edges, boundary edges and loops, vertex adjacency, the uniform Laplacian;
* face normals and areas, vertex normals and areas, face -> vertex averaging;
* the topology report (Euler characteristic, boundary loops, components, manifoldness,
  consistent winding, genus);
* per-face Jacobians of a map between triangles, their singular values, the signed UV area,
  and **the** definition of distortion and of a flipped triangle (:func:`map_distortion`,
  :func:`orientation_flips`) that ``uv_quality``, ``mesh_distortion``, the transfer QC and the
  GUI all report.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "triangle_corners",
    "face_normals",
    "face_areas",
    "vertex_normals",
    "vertex_areas",
    "face_to_vertex_mean",
    "edge_keys",
    "unique_edges",
    "boundary_edges",
    "chain_loops",
    "boundary_loops",
    "vertex_adjacency",
    "uniform_laplacian",
    "face_components",
    "compact_faces",
    "topology",
    "signed_uv_area",
    "local_frames",
    "face_jacobians",
    "singular_values_2x2",
    "orientation_flips",
    "map_distortion",
]


# ----------------------------------------------------------------------------------------------
# normals and areas
# ----------------------------------------------------------------------------------------------
def triangle_corners(vertices, faces):
    """The three corner arrays ``(F, 3)`` each of the triangles."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    return v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]


def face_normals(vertices, faces, normalize: bool = True) -> np.ndarray:
    """(F, 3) face normals (right-hand rule in the stored order); unnormalised, their length is
    twice the face area. Degenerate faces get a zero normal."""
    a, b, c = triangle_corners(vertices, faces)
    n = np.cross(b - a, c - a)
    if normalize:
        ln = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)
    return n


def face_areas(vertices, faces) -> np.ndarray:
    """(F,) triangle areas (µm² for µm vertices)."""
    return 0.5 * np.linalg.norm(face_normals(vertices, faces, normalize=False), axis=1)


def vertex_normals(vertices, faces, raw_face_normals=None) -> np.ndarray:
    """(V, 3) area-weighted unit vertex normals (zero for unreferenced vertices).

    ``raw_face_normals``: the unnormalised face normals if the caller has them already.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    # length = 2 * area: area weighting for free
    fn = face_normals(v, f, normalize=False) if raw_face_normals is None else raw_face_normals
    # bincount is much faster than np.add.at for scatter-adds
    n = np.stack(
        [np.bincount(f.ravel(), weights=np.repeat(fn[:, d], 3), minlength=len(v)) for d in range(3)],
        axis=1,
    )
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)


def vertex_areas(vertices, faces) -> np.ndarray:
    """(V,) barycentric vertex areas: a third of the area of each face around the vertex
    (the diagonal of libigl's barycentric mass matrix; unreferenced vertices get 0)."""
    f = np.asarray(faces, dtype=np.int64)
    a = face_areas(vertices, f) / 3.0
    return np.bincount(f.ravel(), weights=np.repeat(a, 3), minlength=len(vertices))


def face_to_vertex_mean(n_vertices: int, faces, values, weights=None) -> np.ndarray:
    """Per-vertex weighted mean of per-face ``values`` (F,) or (F, k) over the faces around each
    vertex; non-finite values are left out, vertices without any finite value get NaN."""
    f = np.asarray(faces, dtype=np.int64)
    x = np.asarray(values, dtype=np.float64)
    w = np.ones(len(f)) if weights is None else np.asarray(weights, dtype=np.float64)
    flat = x.reshape(len(f), -1)
    out = np.full((n_vertices, flat.shape[1]), np.nan)
    for k in range(flat.shape[1]):
        ok = np.isfinite(flat[:, k]) & np.isfinite(w)
        idx = f[ok].ravel()
        ww = np.repeat(w[ok], 3)
        num = np.bincount(idx, weights=ww * np.repeat(flat[ok, k], 3), minlength=n_vertices)
        den = np.bincount(idx, weights=ww, minlength=n_vertices)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[:, k] = np.where(den > 0, num / den, np.nan)
    return out.reshape((n_vertices,) + x.shape[1:])


# ----------------------------------------------------------------------------------------------
# connectivity
# ----------------------------------------------------------------------------------------------
def edge_keys(a, b, n_vertices: int) -> np.ndarray:
    """One int64 key per undirected edge (a, b): ``min * n + max``.

    A 1D key makes ``np.unique`` over edges several times faster than ``unique(axis=0)``.
    """
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    return np.minimum(a, b) * n_vertices + np.maximum(a, b)


def _half_edges(faces):
    f = np.asarray(faces, dtype=np.int64)
    return f.ravel(), f[:, [1, 2, 0]].ravel()


def unique_edges(faces, n_vertices: int | None = None) -> np.ndarray:
    """(E, 2) undirected edges (smaller index first), sorted."""
    f = np.asarray(faces, dtype=np.int64)
    if f.size == 0:
        return np.zeros((0, 2), np.int64)
    n = int(f.max()) + 1 if n_vertices is None else int(n_vertices)
    a, b = _half_edges(f)
    k = np.unique(edge_keys(a, b, n))
    return np.stack([k // n, k % n], axis=1)


def boundary_edges(faces, return_faces: bool = False):
    """Directed boundary edges (used by exactly one face), oriented as in their face.

    Returns
    -------
    edges : (E, 2) int64
        In face order (face 0's edges 01, 12, 20 first, then face 1's, ...).
    faces_of_edges : (E,) int64
        The face of each edge, with ``return_faces=True``.
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    a, b = _half_edges(f)
    n = int(f.max()) + 1 if f.size else 1
    _, inv, cnt = np.unique(edge_keys(a, b, n), return_inverse=True, return_counts=True)
    once = cnt[inv.ravel()] == 1
    edges = np.stack([a[once], b[once]], axis=1)
    if return_faces:
        return edges, np.repeat(np.arange(len(f)), 3)[once]
    return edges


def chain_loops(directed_edges, n_vertices: int) -> list[np.ndarray]:
    """Chain directed edges (a -> b) into loops, longest first."""
    be = np.asarray(directed_edges, dtype=np.int64).reshape(-1, 2)
    if len(be) == 0:
        return []
    nxt = np.full(n_vertices, -1, np.int64)
    nxt[be[:, 0]] = be[:, 1]
    seen = np.zeros(n_vertices, bool)
    loops = []
    for start in be[:, 0].tolist():
        if seen[start]:
            continue
        loop = [start]
        seen[start] = True
        cur = int(nxt[start])
        while cur != start and cur >= 0 and not seen[cur]:
            loop.append(cur)
            seen[cur] = True
            cur = int(nxt[cur])
        loops.append(np.asarray(loop, dtype=np.int64))
    loops.sort(key=len, reverse=True)
    return loops


def boundary_loops(faces, n_vertices: int | None = None) -> list[np.ndarray]:
    """Boundary loops as vertex index arrays in face winding order (the surface lies to their
    left), longest first."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    be = boundary_edges(f)
    if len(be) == 0:
        return []
    n = int(f.max()) + 1 if n_vertices is None else int(n_vertices)
    return chain_loops(be, n)


def vertex_adjacency(n_vertices: int, faces):
    """Symmetric (V, V) 0/1 sparse matrix of the mesh edges (CSR)."""
    import scipy.sparse as sp

    e = unique_edges(faces, n_vertices)
    i = np.concatenate([e[:, 0], e[:, 1]])
    j = np.concatenate([e[:, 1], e[:, 0]])
    return sp.csr_matrix((np.ones(len(i)), (i, j)), shape=(n_vertices, n_vertices))


def uniform_laplacian(n_vertices: int, faces):
    """Row-normalised graph Laplacian ``L x = mean(neighbours) - x`` (uniform weights, CSR).

    Isolated vertices get a zero row.
    """
    import scipy.sparse as sp

    A = vertex_adjacency(n_vertices, faces)
    deg = np.asarray(A.sum(1)).ravel()
    inv = np.divide(1.0, deg, out=np.zeros_like(deg), where=deg > 0)
    eye = sp.diags((deg > 0).astype(np.float64))
    return (sp.diags(inv) @ A - eye).tocsr()


def face_components(faces, n_vertices: int) -> tuple[int, np.ndarray]:
    """Connected components of faces sharing a vertex: (count, (F,) label 0..count-1,
    numbered by decreasing face count)."""
    from scipy.sparse.csgraph import connected_components

    import scipy.sparse as sp

    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(f) == 0:
        return 0, np.zeros(0, np.int64)
    # two edges per face connect its corners; duplicates are harmless and skipping the
    # unique-edge pass of vertex_adjacency halves the time
    i = np.concatenate([f[:, 0], f[:, 1]])
    j = np.concatenate([f[:, 1], f[:, 2]])
    g = sp.coo_matrix((np.ones(len(i), np.int8), (i, j)), shape=(n_vertices, n_vertices))
    _, vlab = connected_components(g, directed=False)
    uniq, inv, counts = np.unique(vlab[f[:, 0]], return_inverse=True, return_counts=True)
    order = np.argsort(-counts, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return len(uniq), rank[inv.ravel()].astype(np.int64)


def compact_faces(faces, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """The vertices ``faces`` use and the faces renumbered onto them.

    Returns
    -------
    used : (U,) int64
        Old indices of the used vertices, ascending.
    new_faces : (F, 3) int64
        ``faces`` with ``used[new_faces] == faces``.
    """
    f = np.asarray(faces, dtype=np.int64)
    mask = np.zeros(n_vertices, dtype=bool)
    mask[f.ravel()] = True
    used = np.flatnonzero(mask)
    remap = np.full(n_vertices, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return used, remap[f]


def _non_manifold_vertices(faces, n_vertices: int) -> np.ndarray:
    """(V,) bool: vertices whose faces form more than one fan (libigl; needs an edge-manifold
    mesh). Unreferenced vertices are not flagged."""
    import igl

    f = np.asarray(faces, dtype=np.int64)
    vm = np.asarray(igl.is_vertex_manifold(f), bool).ravel()
    out = np.zeros(n_vertices, bool)
    used = np.unique(f)
    out[used] = ~vm[used]
    return out


def topology(faces, n_vertices: int | None = None) -> dict:
    """The topology report of a triangle mesh: every count that decides which algorithm
    applies. Raises nothing; callers decide what they refuse.

    Parameters
    ----------
    faces : (F, 3) int
    n_vertices : int, optional
        Defaults to ``faces.max() + 1``. Unreferenced vertices are not counted.

    Returns
    -------
    dict
        ``n_vertices`` (referenced), ``n_edges``, ``n_faces``, ``euler`` (χ = V - E + F),
        ``boundary_loops`` (list of vertex arrays, longest first; empty when any edge is
        non-manifold), ``n_boundary_loops``, ``n_components``, ``degenerate_faces`` (faces
        repeating a vertex), ``non_manifold_edges`` ((K, 2) edges shared by more than two
        faces), ``non_manifold_vertices`` (indices), ``edge_manifold``, ``vertex_manifold``,
        ``manifold``, ``consistent`` (every interior edge used once in each direction),
        ``closed`` (manifold without boundary), ``genus`` (``(2 - χ - loops) / 2`` summed over
        components as ``2 C - χ - loops``, halved; None unless manifold and consistent).
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    F = len(f)
    n = (int(f.max()) + 1 if F else 0) if n_vertices is None else int(n_vertices)
    if F == 0:
        return dict(n_vertices=0, n_edges=0, n_faces=0, euler=0, boundary_loops=[], n_boundary_loops=0,
                    n_components=0, degenerate_faces=np.zeros(0, np.int64), non_manifold_edges=np.zeros((0, 2), np.int64),
                    non_manifold_vertices=np.zeros(0, np.int64), edge_manifold=True, vertex_manifold=True,
                    manifold=True, consistent=True, closed=False, genus=None)
    a, b = _half_edges(f)
    degenerate = np.flatnonzero((f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0]))
    key = edge_keys(a, b, n)
    uk, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    nm = uk[cnt > 2]
    non_manifold_edges = np.stack([nm // n, nm % n], axis=1)
    edge_manifold = len(nm) == 0 and len(degenerate) == 0
    two = cnt[inv] == 2
    fwd = np.bincount(inv[two], weights=(a[two] < b[two]).astype(float), minlength=len(uk))
    consistent = bool(np.all(fwd[cnt == 2] == 1))
    used = np.unique(f)
    if edge_manifold:
        nmv = np.flatnonzero(_non_manifold_vertices(f, n))
    else:
        nmv = np.zeros(0, np.int64)
    vertex_manifold = len(nmv) == 0
    n_comp, _ = face_components(f, n)
    one = cnt[inv] == 1
    loops = chain_loops(np.stack([a[one], b[one]], axis=1), n) if edge_manifold else []
    chi = int(len(used) - len(uk) + F)
    manifold = bool(edge_manifold and vertex_manifold)
    genus = None
    if manifold and consistent:
        g2 = 2 * n_comp - chi - len(loops)
        genus = int(g2 // 2) if g2 % 2 == 0 else g2 / 2
    return dict(
        n_vertices=int(len(used)), n_edges=int(len(uk)), n_faces=int(F), euler=chi,
        boundary_loops=loops, n_boundary_loops=len(loops), n_components=int(n_comp),
        degenerate_faces=degenerate, non_manifold_edges=non_manifold_edges,
        non_manifold_vertices=nmv, edge_manifold=bool(edge_manifold), vertex_manifold=bool(vertex_manifold),
        manifold=manifold, consistent=consistent, closed=bool(manifold and not loops), genus=genus,
    )


# ----------------------------------------------------------------------------------------------
# maps between triangles: Jacobians, singular values, orientation -- the one definition
# ----------------------------------------------------------------------------------------------
def signed_uv_area(uv, uv_faces) -> np.ndarray:
    """(F,) signed UV area, positive for counter-clockwise corners (u right, v up)."""
    uv = np.asarray(uv, dtype=np.float64)
    t = np.asarray(uv_faces, dtype=np.int64)
    a, b, c = uv[t[:, 0]], uv[t[:, 1]], uv[t[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def local_frames(vertices, faces) -> np.ndarray:
    """Per-face 2D coordinates of the corners in the triangle's own plane:
    (F, 2, 2) upper-triangular ``[[|e1|, e2·t], [0, h]]`` whose columns are the edges
    ``p1 - p0`` and ``p2 - p0`` (``t`` the unit first edge, ``h`` the height over it, ≥ 0).
    Degenerate faces get zero columns where undefined."""
    p0, p1, p2 = triangle_corners(vertices, faces)
    e1 = p1 - p0
    e2 = p2 - p0
    a = np.linalg.norm(e1, axis=1)
    ex = np.divide(e1, a[:, None], out=np.zeros_like(e1), where=a[:, None] > 0)
    x2 = np.einsum("fi,fi->f", e2, ex)
    h = np.linalg.norm(np.cross(e1, e2), axis=1)
    h = np.divide(h, a, out=np.zeros_like(h), where=a > 0)
    T = np.zeros((len(p0), 2, 2))
    T[:, 0, 0] = a
    T[:, 0, 1] = x2
    T[:, 1, 1] = h
    return T


def _edge_matrix_2d(points, faces) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(faces, dtype=np.int64)
    q0 = p[t[:, 0]]
    return np.stack([p[t[:, 1]] - q0, p[t[:, 2]] - q0], axis=2)  # (F, 2, 2), columns = edges


def face_jacobians(src_vertices, src_faces, dst, dst_faces=None) -> np.ndarray:
    """(F, 2, 2) Jacobian of the affine map from each source triangle (in its own plane) to
    the destination triangle.

    ``dst`` is either 2D points (UVs, ``(T, 2)``, with ``dst_faces`` the UV faces) or 3D
    points (``(V', 3)``, each destination triangle in its own plane). The source frame is
    :func:`local_frames`; for 2D destinations the Jacobian keeps the UV orientation (negative
    determinant for a clockwise UV triangle); 3D destinations are always positively oriented
    in their own frame. Degenerate source triangles give NaN.
    """
    T = local_frames(src_vertices, src_faces)
    dst = np.asarray(dst, dtype=np.float64)
    dfaces = src_faces if dst_faces is None else dst_faces
    D = _edge_matrix_2d(dst, dfaces) if dst.shape[1] == 2 else local_frames(dst, dfaces)
    det = T[:, 0, 0] * T[:, 1, 1]
    ok = det > 0
    inv = np.full_like(T, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        inv[ok, 0, 0] = 1.0 / T[ok, 0, 0]
        inv[ok, 1, 1] = 1.0 / T[ok, 1, 1]
        inv[ok, 0, 1] = -T[ok, 0, 1] / det[ok]
        inv[ok, 1, 0] = 0.0
    return D @ inv


def singular_values_2x2(J) -> tuple[np.ndarray, np.ndarray]:
    """Singular values ``σ1 >= σ2 >= 0`` of a stack of 2x2 matrices (closed form)."""
    J = np.asarray(J, dtype=np.float64)
    j00, j01, j10, j11 = J[..., 0, 0], J[..., 0, 1], J[..., 1, 0], J[..., 1, 1]
    s_plus = 0.5 * np.hypot(j00 + j11, j10 - j01)
    s_minus = 0.5 * np.hypot(j00 - j11, j10 + j01)
    return s_plus + s_minus, np.abs(s_plus - s_minus)


def orientation_flips(signed, weights) -> dict:
    """The one definition of a flipped (inverted) triangle.

    A face is *flipped* when the sign of its orientation measure (the signed UV area of a UV
    map; the dot of a face normal with the normal of the surface it lies on, for a mesh
    carried onto another surface) disagrees with the majority orientation, the majority taken
    by ``weights`` (the faces' 3D areas). A consistently mirrored map therefore has no flipped
    faces. Faces whose measure is exactly 0 are *degenerate*, not flipped; faces whose
    measure or weight is not finite are neither.

    Returns
    -------
    dict
        ``flipped`` (F,) bool, ``degenerate`` (F,) bool, ``mirrored`` (majority negative).
    """
    s = np.asarray(signed, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    ok = np.isfinite(s) & np.isfinite(w)
    pos = w[ok & (s > 0)].sum()
    neg = w[ok & (s < 0)].sum()
    mirrored = bool(neg > pos)
    flipped = ok & ((s > 0) if mirrored else (s < 0))
    return dict(flipped=flipped, degenerate=ok & (s == 0), mirrored=mirrored)


def map_distortion(src_vertices, src_faces, dst, dst_faces=None, signed=None) -> dict:
    """Per-face distortion of a piecewise-linear map from a 3D triangle mesh: the one
    definition used everywhere in the package.

    Parameters
    ----------
    src_vertices, src_faces
        The source surface (µm).
    dst, dst_faces
        The image of each face: UVs ``(T, 2)`` with UV faces, or 3D points ``(V', 3)`` (the
        same mesh moved; ``dst_faces`` defaults to ``src_faces``).
    signed : (F,) array, optional
        The orientation measure for :func:`orientation_flips`; defaults to the signed UV
        area for 2D destinations and to +1 (nothing flipped) for 3D ones, whose orientation
        needs the normal of the surface they lie on (the caller's).

    Returns
    -------
    dict of (F,) arrays
        ``sigma1``, ``sigma2`` (singular values of the Jacobian source -> destination);
        ``conformal`` (σ1/σ2 ≥ 1; 1 for a conformal face, ``inf`` for a collapsed one, NaN for
        a degenerate source face); ``area_src``, ``area_dst`` (unsigned);
        ``area_ratio`` (``(A_dst / ΣA_dst) / (A_src / ΣA_src)``, the face's share of the image
        over its share of the source, so that a global scale does not count);
        ``flipped``, ``degenerate`` (bool, :func:`orientation_flips` weighted by the source
        area); and the scalar ``mirrored``.
    """
    src_faces = np.asarray(src_faces, dtype=np.int64)
    dst = np.asarray(dst, dtype=np.float64)
    dfaces = src_faces if dst_faces is None else np.asarray(dst_faces, dtype=np.int64)
    J = face_jacobians(src_vertices, src_faces, dst, dfaces)
    s1, s2 = singular_values_2x2(J)
    a_src = face_areas(src_vertices, src_faces)
    if dst.shape[1] == 2:
        sa = signed_uv_area(dst, dfaces)
        a_dst = np.abs(sa)
        if signed is None:
            signed = sa
    else:
        a_dst = face_areas(dst, dfaces)
        if signed is None:
            signed = np.ones(len(src_faces))
    src_ok = a_src > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        conformal = np.where(s2 > 0, s1 / s2, np.inf)
        # a collapsed image (area exactly 0) is inf even where rounding leaves s2 a hair above 0
        conformal = np.where(a_dst > 0, conformal, np.inf)
        conformal = np.where(src_ok & np.isfinite(s1), conformal, np.nan)
        tot_src = a_src[src_ok].sum()
        tot_dst = a_dst[src_ok].sum()
        ratio = np.where(src_ok, (a_dst / tot_dst) / (a_src / tot_src), np.nan)
    o = orientation_flips(np.where(src_ok, signed, np.nan), a_src)
    return dict(
        sigma1=np.where(src_ok, s1, np.nan), sigma2=np.where(src_ok, s2, np.nan), conformal=conformal,
        area_src=a_src, area_dst=a_dst, area_ratio=ratio, flipped=o["flipped"], degenerate=o["degenerate"],
        mirrored=o["mirrored"],
    )
