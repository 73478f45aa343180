"""Isotropic remeshing: the builtin vectorised Botsch-Kobbelt remesher and the optional
pymeshlab / gpytoolbox back-ends."""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp

from .._geometry import compact_faces, face_areas, vertex_normals
from .._validate import as_finite_real, as_int
from ..errors import ComputationError, InputError
from ..mesh import signed_volume
from ..types import Mesh
from ._cleanup import _boundary_vertex_mask
from ._decimate import _decimate

# Fewest faces a remeshed surface may have: below this the target edge is comparable to the
# whole mesh (a sphere with an edge as long as its diameter becomes 2 faces).
MIN_FACES = 20
MAX_ITERATIONS = 100


def _edge_structure(f: np.ndarray, nv: int):
    """Half-edges (corner order), unique-edge keys, counts, and interior edge pairs."""
    he0 = f.reshape(-1)
    he1 = f[:, [1, 2, 0]].reshape(-1)
    opp = f[:, [2, 0, 1]].reshape(-1)
    key = np.minimum(he0, he1) * nv + np.maximum(he0, he1)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    first = np.flatnonzero(np.concatenate([[True], ks[1:] != ks[:-1]]))
    uk = ks[first]
    cnt = np.diff(np.append(first, len(ks)))
    return he0, he1, opp, order, uk, first, cnt


def _flip_pass(v: np.ndarray, f: np.ndarray, rng, criterion="valence") -> tuple[np.ndarray, int]:
    """One vectorised pass of edge flips on a vertex-disjoint set of improving edges.

    ``criterion="valence"``: Botsch-Kobbelt's rule (flip when it brings the valences of the
    four vertices closer to 6, 4 on the boundary); ``"delaunay"``: flip when the two opposite
    angles sum to more than pi. Flips never create an existing edge, a vertex of valence < 3,
    or a fold (the new triangles must face the same side as the old pair).
    """
    nv = len(v)
    he0, he1, opp, order, uk, start, cnt = _edge_structure(f, nv)
    val = np.bincount(np.concatenate([uk // nv, uk % nv]), minlength=nv)
    bnd = np.zeros(nv, dtype=bool)
    bk = uk[cnt == 1]
    bnd[bk // nv] = True
    bnd[bk % nv] = True
    sel = cnt == 2
    h1 = order[start[sel]]
    h2 = order[start[sel] + 1]
    ok = he0[h1] == he1[h2]  # consistently oriented pair
    h1, h2 = h1[ok], h2[ok]
    a, b, c, d = he0[h1], he1[h1], opp[h1], opp[h2]
    if criterion == "valence":
        tgt = np.where(bnd, 4, 6)

        def dev(x, t):
            return np.abs(x - t)

        gain = (
            dev(val[a], tgt[a]) + dev(val[b], tgt[b]) + dev(val[c], tgt[c]) + dev(val[d], tgt[d])
            - dev(val[a] - 1, tgt[a]) - dev(val[b] - 1, tgt[b]) - dev(val[c] + 1, tgt[c]) - dev(val[d] + 1, tgt[d])
        ).astype(np.float64)
    else:

        def ang(o, p, q):
            x = v[p] - v[o]
            y = v[q] - v[o]
            cs = np.einsum("ij,ij->i", x, y) / (np.linalg.norm(x, axis=1) * np.linalg.norm(y, axis=1) + 1e-300)
            return np.arccos(np.clip(cs, -1.0, 1.0))

        gain = ang(c, a, b) + ang(d, a, b) - np.pi
    cand = (gain > 1e-9) & (c != d) & (val[a] > 3) & (val[b] > 3)
    nk = np.minimum(c, d) * nv + np.maximum(c, d)
    pos = np.minimum(np.searchsorted(uk, nk), len(uk) - 1)
    cand &= uk[pos] != nk  # the new edge must not exist already
    idx = np.flatnonzero(cand)
    if len(idx) == 0:
        return f, 0
    a_, b_, c_, d_ = a[idx], b[idx], c[idx], d[idx]
    n0 = np.cross(v[b_] - v[a_], v[c_] - v[a_]) + np.cross(v[a_] - v[b_], v[d_] - v[b_])
    na = np.cross(v[d_] - v[a_], v[c_] - v[a_])
    nb = np.cross(v[b_] - v[d_], v[c_] - v[d_])
    geo = (np.einsum("ij,ij->i", na, n0) > 0) & (np.einsum("ij,ij->i", nb, n0) > 0)
    idx = idx[geo]
    if len(idx) == 0:
        return f, 0
    pr = gain[idx] + rng.random(len(idx)) * 1e-3
    best = np.full(nv, -np.inf)
    for x in (a, b, c, d):
        np.maximum.at(best, x[idx], pr)
    keep = np.ones(len(idx), dtype=bool)
    for x in (a, b, c, d):
        keep &= best[x[idx]] == pr
    s = idx[keep]
    f = f.copy()
    f1, f2 = h1[s] // 3, h2[s] // 3
    f[f1] = np.stack([a[s], d[s], c[s]], axis=1)
    f[f2] = np.stack([d[s], b[s], c[s]], axis=1)
    return f, len(s)


def _tangential_relax(v: np.ndarray, f: np.ndarray, fixed: np.ndarray, step: float = 1.0) -> np.ndarray:
    """Move each vertex toward the area-weighted centroid of its one-ring, in its tangent plane."""
    nv = len(v)
    fa = face_areas(v, f)
    cen = v[f].mean(axis=1)
    # one-ring centroid weighted by the incident faces' areas (Botsch-Kobbelt use vertex areas)
    w = np.bincount(f.ravel(), weights=np.repeat(fa, 3), minlength=nv)
    g = np.stack(
        [np.bincount(f.ravel(), weights=np.repeat(fa * cen[:, k], 3), minlength=nv) for k in range(3)], axis=1
    )
    g = np.divide(g, w[:, None], out=v.copy(), where=w[:, None] > 0)
    n = vertex_normals(v, f)
    d = g - v
    d -= n * np.einsum("ij,ij->i", d, n)[:, None]
    d[fixed] = 0.0
    return v + step * d


def _split_long(v: np.ndarray, f: np.ndarray, max_len: float):
    """Split, at their midpoints, interior edges longer than ``max_len`` (one split per face)."""
    nv = len(v)
    he0, he1, opp, order, uk, first, cnt = _edge_structure(f, nv)
    sel = cnt == 2
    h1 = order[first[sel]]
    h2 = order[first[sel] + 1]
    ok = he0[h1] == he1[h2]
    h1, h2 = h1[ok], h2[ok]
    a, b = he0[h1], he1[h1]
    ln = np.linalg.norm(v[a] - v[b], axis=1)
    idx = np.flatnonzero(ln > max_len)
    if len(idx) == 0:
        return v, f, 0
    pr = ln[idx] + 1e-9 * max_len * np.arange(len(idx)) / len(idx)
    f1, f2 = h1[idx] // 3, h2[idx] // 3
    best = np.full(len(f), -np.inf)
    np.maximum.at(best, f1, pr)
    np.maximum.at(best, f2, pr)
    s_ = idx[(best[f1] == pr) & (best[f2] == pr)]
    a, b = he0[h1[s_]], he1[h1[s_]]
    c, d = opp[h1[s_]], opp[h2[s_]]
    f1, f2 = h1[s_] // 3, h2[s_] // 3
    m = nv + np.arange(len(s_))
    v = np.concatenate([v, 0.5 * (v[a] + v[b])])
    f = f.copy()
    f[f1] = np.stack([a, m, c], axis=1)
    f[f2] = np.stack([b, m, d], axis=1)
    extra = np.concatenate([np.stack([m, b, c], axis=1), np.stack([m, a, d], axis=1)])
    return v, np.concatenate([f, extra]), len(s_)


def _adjacency(nv: int, f: np.ndarray) -> sp.csr_matrix:
    """(V, V) 0/1 edge matrix, CSR: libigl's (2-3x faster than building it in scipy, same entries).

    libigl returns CSC; the matrix is symmetric, so its arrays are also its CSR form.
    """
    import igl

    a = igl.adjacency_matrix(np.asarray(f, dtype=np.int64))
    indptr = a.indptr
    if a.shape[0] < nv:  # trailing unreferenced vertices: empty rows
        indptr = np.concatenate([indptr, np.full(nv - a.shape[0], indptr[-1], dtype=indptr.dtype)])
    return sp.csr_matrix((a.data, a.indices, indptr), shape=(nv, nv))


def _ring_max(adj: sp.csr_matrix, x: np.ndarray) -> np.ndarray:
    """Per vertex, the max of ``x`` over the vertex and its one-ring."""
    vals = x[adj.indices]
    out = x.copy()
    rows = np.flatnonzero(np.diff(adj.indptr) > 0)
    out[rows] = np.maximum(out[rows], np.maximum.reduceat(vals, adj.indptr[rows]))
    return out


def _collapse_short(v: np.ndarray, f: np.ndarray, min_len: float, fixed: np.ndarray, max_new=None):
    """Collapse, to their midpoints, edges shorter than ``min_len``, a well-separated set at a time.

    Winners are the shortest candidate within the one-rings of both ends, so two collapses
    never share a face or a neighbour's link; each obeys the link condition (exactly two common
    neighbours) and must not fold a surrounding face.
    """
    nv = len(v)
    _, _, _, _, uk, _, cnt = _edge_structure(f, nv)
    a = uk // nv
    b = uk % nv
    ln = np.linalg.norm(v[a] - v[b], axis=1)
    idx = np.flatnonzero((ln < min_len) & (cnt == 2) & ~fixed[a] & ~fixed[b])
    if len(idx) == 0:
        return v, f, 0
    adj = _adjacency(nv, f)
    common = np.asarray(adj[a[idx]].multiply(adj[b[idx]]).sum(axis=1)).ravel()
    idx = idx[common == 2]
    if len(idx) == 0:
        return v, f, 0
    pr = -ln[idx] + 1e-9 * np.arange(len(idx)) / len(idx) * min_len  # unique priorities
    best = np.full(nv, -np.inf)
    np.maximum.at(best, a[idx], pr)
    np.maximum.at(best, b[idx], pr)
    nb = _ring_max(adj, best)
    idx = idx[(np.maximum(nb[a[idx]], nb[b[idx]]) == pr)]
    if len(idx) == 0:
        return v, f, 0
    aa, bb = a[idx], b[idx]
    mid = 0.5 * (v[aa] + v[bb])
    if max_new is not None:
        # Botsch-Kobbelt: no collapse may create an edge longer than the split threshold
        far = np.zeros(len(idx))
        for ends in (aa, bb):
            ring = adj[ends].tocoo()
            dd = np.linalg.norm(v[ring.col] - mid[ring.row], axis=1)
            np.maximum.at(far, ring.row, dd)
        okl = far <= max_new
        aa, bb, idx, mid = aa[okl], bb[okl], idx[okl], mid[okl]
        if len(idx) == 0:
            return v, f, 0
    remap = np.arange(nv)
    remap[bb] = aa
    owner = np.full(nv, -1, dtype=np.int64)
    owner[aa] = np.arange(len(idx))
    owner[bb] = np.arange(len(idx))
    v2 = v.copy()
    v2[aa] = mid
    f2 = remap[f]
    touched = (owner[f] >= 0).any(axis=1)
    keepf = (f2[:, 0] != f2[:, 1]) & (f2[:, 1] != f2[:, 2]) & (f2[:, 2] != f2[:, 0])
    chk = np.flatnonzero(touched & keepf)
    n_old = np.cross(v[f[chk, 1]] - v[f[chk, 0]], v[f[chk, 2]] - v[f[chk, 0]])
    n_new = np.cross(v2[f2[chk, 1]] - v2[f2[chk, 0]], v2[f2[chk, 2]] - v2[f2[chk, 0]])
    cosang = np.einsum("ij,ij->i", n_old, n_new) / (
        np.linalg.norm(n_old, axis=1) * np.linalg.norm(n_new, axis=1) + 1e-300
    )
    bad_face = cosang < 0.5
    if bad_face.any():
        own = owner[f[chk[bad_face]]].max(axis=1)
        reject = np.zeros(len(idx), dtype=bool)
        reject[own] = True
        if reject.all():
            return v, f, 0
        return _apply_collapses(v, f, aa[~reject], bb[~reject])
    return v2, f2[keepf], len(idx)


def _apply_collapses(v, f, aa, bb):
    v = v.copy()
    v[aa] = 0.5 * (v[aa] + v[bb])
    remap = np.arange(len(v))
    remap[bb] = aa
    f = remap[f]
    good = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    return v, f[good], len(aa)


def _compact(v, f):
    used, f = compact_faces(f, len(v))
    return v[used], f


def remesh_isotropic(
    mesh: Mesh,
    target_edge_length: float,
    iterations: int = 6,
    *,
    method="builtin",
    project: bool = True,
    seed: int = 0,
    decimator="igl",
) -> Mesh:
    """Isotropic remeshing to a target edge length: near-equilateral triangles, valence 6.

    Parameters
    ----------
    mesh : Mesh
        Manifold triangle mesh (closed or with boundary). UVs are dropped.
    target_edge_length : float
        µm.
    iterations : int
        Improvement rounds.
    method : {"builtin", "pymeshlab", "gpytoolbox"}
        ``"builtin"`` (no extra dependency): Botsch-Kobbelt style, built from vectorised
        steps: midpoint subdivision until edges are short enough, edge-collapse decimation to
        the face count of an equilateral tiling (``area / (sqrt(3)/4 L^2)``), then per round
        valence-driven edge flips, collapse of edges shorter than ``0.5 L``, tangential
        relaxation toward the area-weighted one-ring centroid and projection back onto the
        input surface, and a final Delaunay flip pass. Boundary vertices stay on the input
        boundary. ``"pymeshlab"``: MeshLab's isotropic explicit remeshing (optional extra;
        ``featuredeg=180`` so that no edge is treated as a crease). ``"gpytoolbox"``:
        ``remesh_botsch`` (optional extra).
    project : bool
        Project relaxed vertices back onto the input surface (builtin).
    seed : int
        Tie-breaking of simultaneous flips (builtin); the result is deterministic for a seed.
    decimator : str
        The :func:`decimate` method of the builtin route's coarsening step. ``"igl"``
        (shortest-edge collapse) leaves the most regular triangles; ``"fast_simplification"``
        is quicker but its quadric collapses leave uneven edges that the rounds only partly
        even out.

    Returns
    -------
    Mesh
        Oriented like the input (an inward-wound file mesh stays inward; see
        :func:`~napari_tissue_cartography.orient_outward`).

    Raises
    ------
    InputError
        A target that is not a positive finite µm value; one so short that the mesh would
        exceed 2e7 faces, or so long that it would keep fewer than 20 faces (the message gives
        the mesh's area, extent and the longest usable edge); ``iterations`` outside 0..100;
        (builtin) a non-edge-manifold mesh or a face folded back flat onto its neighbour.
    ComputationError
        The builtin remesher grows past four times the expected face count (it stops rather
        than run out of memory), or a back-end returns non-finite vertices.
    """
    L = as_finite_real(target_edge_length, "target_edge_length", "a positive µm value", lo=0.0, lo_open=True)
    iterations = as_int(iterations, "iterations", lo=0, hi=MAX_ITERATIONS)
    if method not in ("builtin", "pymeshlab", "gpytoolbox"):
        raise InputError(f"method: expected 'builtin', 'pymeshlab' or 'gpytoolbox', got {method!r}")
    if mesh.n_faces == 0:
        raise InputError("mesh: no faces to remesh")
    if mesh.uv is not None:
        warnings.warn("remesh_isotropic: the UV map is dropped (remeshing changes the triangulation)", stacklevel=2)
    area = float(face_areas(mesh.vertices, mesh.faces).sum())
    n_target = area / (np.sqrt(3) / 4 * L * L)
    if n_target > 2e7:
        raise InputError(
            f"target_edge_length: {L} µm would give about {n_target:.3g} faces for {area:.4g} µm²; "
            "pick a longer edge"
        )
    if n_target < MIN_FACES:
        ext = np.ptp(mesh.vertices[np.unique(mesh.faces)], axis=0)
        l_max = np.sqrt(area / (MIN_FACES * np.sqrt(3) / 4))
        raise InputError(
            f"target_edge_length: {L:.4g} µm is too long for this mesh (area {area:.4g} µm², extent "
            f"{' x '.join(f'{e:.4g}' for e in ext)} µm (Z, Y, X)): it would leave about {n_target:.2g} faces; "
            f"pick at most {l_max:.3g} µm ({MIN_FACES} faces)"
        )
    if method == "builtin":
        from ._decimate import _check_collapsible

        _check_collapsible(mesh.vertices, mesh.faces)  # the coarsening step is libigl's
    closed = not _boundary_vertex_mask(mesh.n_vertices, mesh.faces).any()
    sv_in = signed_volume(mesh.vertices, mesh.faces)
    if method == "pymeshlab":
        out = _remesh_pymeshlab(mesh, L, iterations)
    elif method == "gpytoolbox":
        out = _remesh_gpytoolbox(mesh, L, iterations)
    else:
        out = _remesh_builtin(mesh, L, iterations, project, seed, decimator)
    if not np.all(np.isfinite(out.vertices)):
        raise ComputationError(f"remesh_isotropic: the {method} remesher returned non-finite vertices")
    if closed and sv_in * signed_volume(out.vertices, out.faces) < 0:
        out = Mesh(out.vertices, out.faces[:, ::-1], name=mesh.name)
    return out


def _remesh_builtin(mesh: Mesh, L: float, iterations: int, project: bool, seed: int, decimator="igl") -> Mesh:
    import igl

    v0 = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    f0 = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    rng = np.random.default_rng(seed)
    area = float(face_areas(v0, f0).sum())
    target_faces = max(int(round(area / (np.sqrt(3) / 4 * L * L))), 8)
    v, f = v0, f0
    mean_edge = float(igl.avg_edge_length(v, f))  # the mean over half-edges
    # refine: midpoint subdivision keeps the geometry, each step halves the edges
    while mean_edge > 1.25 * L or len(f) < target_faces:
        v, f = igl.upsample(v, f, 1)
        mean_edge /= 2.0
    if len(f) > 1.02 * target_faces:
        m = _decimate(Mesh(v, f), target_faces, method=decimator, checked=True)  # upsampling keeps manifoldness
        v, f = m.vertices, m.faces
    tree = None
    if project:
        tree = igl.AABB()
        tree.init(v0, f0)
    # Each round splits at most one edge per face, so it can at most double the faces; a
    # surface that keeps growing past the equilateral count is not converging (e.g. folded
    # geometry that every split reproduces): stop with an error rather than exhaust memory.
    max_faces = 4 * max(target_faces, len(f0)) + 1000
    for _ in range(iterations):
        v, f, n_split = _split_long(v, f, 4.0 / 3.0 * L)
        fixed = _boundary_vertex_mask(len(v), f)
        v, f, n_coll = _collapse_short(v, f, 0.8 * L, fixed, max_new=4.0 / 3.0 * L)
        fixed = np.concatenate([fixed, np.zeros(len(v) - len(fixed), dtype=bool)])
        n_flip = 0
        for _k in range(2):
            f, _n = _flip_pass(v, f, rng, "valence")
            n_flip += _n
        v_before = v
        v = _tangential_relax(v, f, fixed)
        if tree is not None:
            _, _, v = tree.squared_distance(v0, f0, v)
        if len(f) > max_faces:
            raise ComputationError(
                f"remesh_isotropic: the mesh grew to {len(f)} faces (about {target_faces} expected for "
                f"target_edge_length={L:.4g} µm); the remesher does not converge on this mesh"
            )
        if n_split == 0 and n_coll == 0 and n_flip == 0 and np.array_equal(v, v_before):
            break  # converged: further rounds change nothing
    for _k in range(2):
        f, _n = _flip_pass(v, f, rng, "delaunay")
    v, f = _compact(v, f)
    return Mesh(v, f, name=mesh.name)


def _remesh_pymeshlab(mesh: Mesh, L: float, iterations: int) -> Mesh:
    try:
        import pymeshlab
    except ImportError as e:
        raise InputError("method='pymeshlab' needs the optional package pymeshlab (pip install pymeshlab)") from e
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=mesh.vertices, face_matrix=mesh.faces.astype(np.int32)))
    ms.meshing_isotropic_explicit_remeshing(
        iterations=int(iterations),
        targetlen=pymeshlab.PureValue(L) if hasattr(pymeshlab, "PureValue") else pymeshlab.AbsoluteValue(L),
        featuredeg=180,
        adaptive=False,
    )
    out = ms.current_mesh()
    return Mesh(out.vertex_matrix(), out.face_matrix(), name=mesh.name)


def _remesh_gpytoolbox(mesh: Mesh, L: float, iterations: int) -> Mesh:
    try:
        import gpytoolbox
    except ImportError as e:
        raise InputError("method='gpytoolbox' needs the optional package gpytoolbox (pip install gpytoolbox)") from e
    v, f = gpytoolbox.remesh_botsch(
        mesh.vertices.astype(np.float64), mesh.faces.astype(np.int32), i=int(iterations), h=L, project=True
    )
    return Mesh(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64), name=mesh.name)
