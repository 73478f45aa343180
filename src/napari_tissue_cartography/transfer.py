"""Carry a UV map from one surface to another: rigid, shrink-wrap and conformal transfer.

A time-lapse is meshed frame by frame, each frame with its own triangulation. The user draws
one UV map on a key frame; :func:`transfer_uv` deforms that *reference* mesh (same faces, same
UV map) onto another frame's surface, and :func:`propagate_uv` chains it through a movie
(k → k±1 → ...), so that the projected movie has a layout that never moves.

Methods
-------
``"rigid"``
    Centroid + inertia frame pre-alignment (the four proper sign choices of the principal
    axes and the identity are tried; a mirror image is detected and refused, never
    returned), then symmetric ICP (point-to-plane with a point-to-point term, outlier
    rejection, the close candidates each refined), optionally with a uniform scale.
``"shrinkwrap"``
    Rigid, then closest-point projection onto the target surface alternated with a Laplacian
    relaxation of the displacement field (tangent-plane projections in between, one exact
    closest-point query at the end, so the vertices lie on the target); inverted triangles
    are detected against the target normals, repaired by local relaxation and reported.
``"conformal"``
    Both surfaces are mapped conformally to a common domain according to their topology
    (one boundary loop: the unit disk; closed or several loops: the sphere, the holes being
    capped first, conformalized mean-curvature flow), aligned by the best Möbius
    transformation (correspondences from the rigid pre-alignment), and each reference vertex
    is carried to the target triangle that covers its image.

Quality control: :func:`transfer_qc` (one frame), :func:`qc_table`, :func:`plot_qc`.

All coordinates are µm in (Z, Y, X) order, as everywhere in the package.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import igl
import numpy as np
import scipy.sparse as sp
from scipy.optimize import least_squares

from .mesh import boundary_loops, face_areas, face_normals, vertex_normals
from .errors import InputError
from .types import Mesh

__all__ = [
    "transfer_uv",
    "rigid_align",
    "RigidResult",
    "transfer_qc",
    "qc_table",
    "plot_qc",
    "propagate_uv",
    "QC_THRESHOLDS",
    "METHODS",
]

METHODS = ("rigid", "shrinkwrap", "conformal")

#: Default pass/fail thresholds of :func:`transfer_qc`. Distances are in units of the target's
#: mean edge length ``h`` unless given in µm by the caller (``max_mean_distance_um`` etc.).
QC_THRESHOLDS = {
    "max_mean_distance": 0.1,  # × h, transferred → target, mean
    "max_hausdorff": 1.0,  # × h, max over both directions
    "max_inverted": 0,  # triangles
    "max_conformal_p99": 10.0,  # σ1/σ2 of the reference → transferred map, 99th percentile
}


# ----------------------------------------------------------------------------------------
# small geometry helpers
# ----------------------------------------------------------------------------------------
def _check_mesh(mesh, name: str) -> Mesh:
    if not isinstance(mesh, Mesh):
        raise InputError(f"{name}: expected a napari_tissue_cartography.Mesh, got {type(mesh).__name__}")
    if mesh.n_faces == 0 or mesh.n_vertices < 3:
        raise InputError(f"{name}: the mesh is empty ({mesh.n_vertices} vertices, {mesh.n_faces} faces)")
    if not np.ptp(mesh.vertices, axis=0).max() > 0:
        raise InputError(f"{name}: the mesh has zero extent (all vertices at one point)")
    return mesh


def _vertex_areas(v, f):
    a = face_areas(v, f) / 3.0
    return np.bincount(f.ravel(), weights=np.repeat(a, 3), minlength=len(v))


def _moments(v, f, raw_normals=None, name="mesh"):
    """Area, centroid and second-moment tensor (about the centroid) of a triangle surface."""
    if raw_normals is None:
        raw_normals = face_normals(v, f, normalize=False)
    a = 0.5 * np.linalg.norm(raw_normals, axis=1)
    A = a.sum()
    if not A > 0:
        raise InputError(f"{name}: the mesh has zero area")
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    s = p0 + p1 + p2
    c = (a[:, None] * s).sum(0) / (3 * A)
    # exact ∫ x xᵀ dA over each triangle: A/12 (Σ p_i p_iᵀ + s sᵀ)
    M = (a[:, None] * s).T @ s
    for p in (p0, p1, p2):
        M += (a[:, None] * p).T @ p
    M = M / (12 * A) - np.outer(c, c)
    return A, c, M


def _referenced(f, n) -> np.ndarray:
    """Indices of the vertices that some face uses (OBJ files may hold loose vertices)."""
    used = np.zeros(n, bool)
    used[f.ravel()] = True
    return np.flatnonzero(used)


def _mean_edge(v, f) -> float:
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    return float(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1).mean())


def _uniform_laplacian(n, f) -> sp.csr_matrix:
    """Row-normalised graph Laplacian ``mean(neighbours) - x`` (uniform weights)."""
    i = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    j = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    A = sp.csr_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    A.data[:] = 1.0  # duplicates summed -> set to 1
    deg = np.asarray(A.sum(1)).ravel()
    deg[deg == 0] = 1
    return (sp.diags(1.0 / deg) @ A - sp.eye(n)).tocsr()


class _Surface:
    """A target surface with a closest-point query structure (libigl AABB, 3D only)."""

    def __init__(self, vertices, faces):
        self.V = np.ascontiguousarray(vertices, dtype=np.float64)
        self.F = np.ascontiguousarray(faces, dtype=np.int64)
        self.tree = igl.AABB()
        self.tree.init(self.V, self.F)
        self._fn = None
        self._raw = None

    @property
    def raw_normals(self):
        """(F, 3) face normals of length twice the face area."""
        if self._raw is None:
            self._raw = face_normals(self.V, self.F, normalize=False)
        return self._raw

    @property
    def face_normals(self):
        if self._fn is None:
            n = self.raw_normals
            ln = np.linalg.norm(n, axis=1, keepdims=True)
            self._fn = np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)
        return self._fn

    def closest(self, P):
        """Squared distances, face indices and closest points of ``P`` (N, 3)."""
        P = np.ascontiguousarray(P, dtype=np.float64)
        d2, I, C = self.tree.squared_distance(self.V, self.F, P)
        return d2, I, C

    def barycentric(self, C, I):
        F = self.F[I]
        return igl.barycentric_coordinates(
            np.ascontiguousarray(C), self.V[F[:, 0]], self.V[F[:, 1]], self.V[F[:, 2]]
        )


# ----------------------------------------------------------------------------------------
# rigid
# ----------------------------------------------------------------------------------------
@dataclass
class RigidResult:
    """Result of :func:`rigid_align`.

    Attributes
    ----------
    matrix : (4, 4) float
        Homogeneous similarity transform reference → target (µm), ``x' = s R x + t``.
    rotation : (3, 3) float
        Proper rotation (det +1, always).
    scale : float
    translation : (3,) float, µm
    vertices : (V, 3) float
        The transformed reference vertices, µm.
    mean_distance : float
        Mean symmetric closest-point distance after alignment, µm.
    prealign_distances : dict
        Mean closest-point distance of each inertia-frame candidate ("proper k" /
        "mirror k"), µm, before ICP.
    mirror_suspected : bool
        A reflection would fit much better than any rotation.
    iterations : int
    """

    matrix: np.ndarray
    rotation: np.ndarray
    scale: float
    translation: np.ndarray
    vertices: np.ndarray
    mean_distance: float
    prealign_distances: dict = field(default_factory=dict)
    mirror_suspected: bool = False
    mirror_distance: float | None = None
    iterations: int = 0
    target_radius: float = 0.0


def _similarity(P, Q, w=None, scale=True):
    """Weighted least-squares proper similarity P → Q (Umeyama), never a reflection."""
    if w is None:
        w = np.ones(len(P))
    w = w / w.sum()
    mp = w @ P
    mq = w @ Q
    X = P - mp
    Y = Q - mq
    H = (X * w[:, None]).T @ Y
    U, S, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
    D = np.diag([1.0, 1.0, d])
    R = Vt.T @ D @ U.T
    var = float(w @ (X**2).sum(1))
    s = float(np.trace(np.diag(S) @ D) / var) if (scale and var > 0) else 1.0
    t = mq - s * R @ mp
    return R, s, t


def _matrix(R, s, t):
    M = np.eye(4)
    M[:3, :3] = s * R
    M[:3, 3] = t
    return M


def _point_to_plane_step(x, q, n, w, scale, point_weight=0.3):
    """One linearised ICP similarity step: returns (R, s, t) acting on ``x``.

    Minimises Σ w [((x' - q)·n)² + λ² |x' - q|²] with ``x' = x + ω×x_c + σ x_c + t`` over the
    rotation vector ω, the scale increment σ and the translation t (``x_c`` centred for
    conditioning). The point-to-point part (λ = ``point_weight``) keeps directions that the
    planes do not constrain (sliding along a tube) from drifting.
    """
    c = (w[:, None] * x).sum(0) / w.sum()
    xc = x - c
    r = np.einsum("pi,pi->p", x - q, n)
    cols = [np.cross(xc, n), n]
    if scale:
        cols.append(np.einsum("pi,pi->p", xc, n)[:, None])
    A = np.concatenate(cols, 1)
    Aw = A * w[:, None]
    M = Aw.T @ A
    rhs = -(Aw.T @ r)
    if point_weight > 0:
        z = np.zeros(len(x))
        lam2 = point_weight**2
        rot_rows = [
            np.stack([z, xc[:, 2], -xc[:, 1]], 1),
            np.stack([-xc[:, 2], z, xc[:, 0]], 1),
            np.stack([xc[:, 1], -xc[:, 0], z], 1),
        ]
        for k in range(3):
            e = np.zeros((len(x), 3))
            e[:, k] = 1.0
            Ak = [rot_rows[k], e]
            if scale:
                Ak.append(xc[:, k : k + 1])
            Ak = np.concatenate(Ak, 1)
            Akw = Ak * (lam2 * w)[:, None]
            M += Akw.T @ Ak
            rhs -= Akw.T @ (x[:, k] - q[:, k])
    # normal equations of a 7-unknown problem: cheaper than a threaded lstsq on a busy machine
    sol = np.linalg.solve(M + 1e-12 * np.eye(M.shape[0]), rhs)
    R = _rotvec(sol[:3])
    s = 1.0 + (sol[6] if scale else 0.0)
    # x' = s R (x - c) + c + t
    t = c + sol[3:6] - s * R @ c
    return R, s, t


def rigid_align(
    reference: Mesh,
    target: Mesh,
    *,
    scale: bool = True,
    icp: bool = True,
    max_iterations: int = 40,
    n_samples: int = 2000,
    tolerance: float = 1e-4,
    seed: int = 0,
    _target_surface: _Surface | None = None,
    _checked: bool = False,
) -> RigidResult:
    """Similarity transform (rotation, translation, optional uniform scale) reference → target.

    Pre-alignment matches the area-weighted centroids and principal axes of inertia of the
    two surfaces (triangulation independent). The principal axes have a sign ambiguity: the
    four sign choices that make a proper rotation are tried, with the identity (frames of a
    movie usually share coordinates), scored by the mean nearest-vertex distance. The four
    improper choices (mirror images) are scored too, only to detect a target that is the
    mirror image of the reference: when one beats every rotation, the mirrored reference is
    fitted as well and ``mirror_suspected`` is set if it fits the target twice as well as
    the best rotation (exact surface distances, both directions); a reflection is never
    returned. ICP (point-to-plane with a point-to-point term, symmetric: reference samples →
    target vertices and target samples → reference vertices, pairs farther than 3 × the
    median rejected, scale kept within 1.5× of the area-based estimate) refines every
    candidate within 25 % of the best score and keeps the best fit.

    Parameters
    ----------
    reference, target : Mesh
        Vertices in µm (Z, Y, X).
    scale : bool
        Allow a uniform scale (tissue growth between frames).
    icp : bool
        Refine the inertia-frame alignment by ICP.
    max_iterations, tolerance : int, float
        ICP stops when the update moves the samples by less than ``tolerance`` × the
        target's radius of gyration.
    n_samples : int
        Vertices sampled from each surface for ICP.
    seed : int
        Seed of the vertex sampling (results are deterministic).

    Returns
    -------
    RigidResult
    """
    from scipy.spatial import cKDTree

    if not _checked:
        _check_mesh(reference, "reference")
        _check_mesh(target, "target")
    rng = np.random.default_rng(seed)
    tgt = _target_surface or _Surface(target.vertices, target.faces)
    Vr, Fr = reference.vertices, reference.faces
    raw_r = face_normals(Vr, Fr, normalize=False)
    Ar, cr, Mr = _moments(Vr, Fr, raw_r, "reference")
    At, ct, Mt = _moments(tgt.V, tgt.F, tgt.raw_normals, "target")
    radius = math.sqrt(max(np.trace(Mt), 1e-300))
    er, Er = np.linalg.eigh(Mr)
    et, Et = np.linalg.eigh(Mt)
    # candidates are scored at matched size even without scaling (a size mismatch would
    # otherwise decide the orientation), then ICP starts from the allowed scale
    s_fit = math.sqrt(At / Ar)
    s0 = s_fit if scale else 1.0
    # only vertices on the surface take part: a loose vertex (Blender leaves them in OBJ
    # files) far from the surface would otherwise dominate the distances and the scores
    ur = _referenced(Fr, len(Vr))
    ut = _referenced(tgt.F, len(tgt.V))
    sr = rng.choice(ur, min(n_samples, len(ur)), replace=False)
    st = rng.choice(ut, min(n_samples, len(ut)), replace=False)
    Pr = Vr[sr]
    Pt = tgt.V[st]
    Vt_used = tgt.V[ut]
    kt = cKDTree(Vt_used, balanced_tree=False, compact_nodes=False)

    cands = []
    for signs in np.array(np.meshgrid([1, -1], [1, -1], [1, -1])).T.reshape(-1, 3):
        cands.append(Et @ np.diag(signs) @ Er.T)
    # frames of a movie usually share coordinates: the identity is a candidate too (it wins
    # when the inertia axes are nearly degenerate and their eigenvectors arbitrary)
    cands.append(np.eye(3))
    scored = []
    for R in cands:
        t = ct - s_fit * R @ cr
        d, _ = kt.query(Pr[:1000] @ (s_fit * R).T + t)
        scored.append((np.linalg.det(R) > 0, float(d.mean()), R, ct - s0 * R @ cr))
    proper = sorted([c for c in scored if c[0]], key=lambda c: c[1])
    improper = sorted([c for c in scored if not c[0]], key=lambda c: c[1])
    pre = {f"proper {k}": c[1] for k, c in enumerate(proper)}
    pre.update({f"mirror {k}": c[1] for k, c in enumerate(improper)})
    kr = cKDTree(Vr[ur], balanced_tree=False, compact_nodes=False)
    nt = vertex_normals(tgt.V, tgt.F, tgt.raw_normals)[ut] if icp else None
    nr = vertex_normals(Vr, Fr, raw_r)[ur] if icp else None

    s_lo, s_hi = s_fit / 1.5, s_fit * 1.5

    def run_icp(R, s, t, src_V, src_normals, src_tree):
        # src_normals and src_tree cover the referenced vertices src_V[ur]
        P = src_V[sr]
        src_used = src_V[ur]

        def cost_of(R, s, t):
            da, _ = kt.query(P @ (s * R).T + t)
            db, _ = src_tree.query(((Pt - t) @ R) / s)
            return float(0.5 * (da.mean() + s * db.mean()))

        best = (cost_of(R, s, t), R, s, t)
        it = 0
        for it in range(1, max_iterations + 1 if icp else 1):
            X = P @ (s * R).T + t  # reference samples, moving
            _, ia = kt.query(X)
            # target samples -> nearest reference vertex (query in reference coordinates)
            _, ib = src_tree.query(((Pt - t) @ R) / s)
            Y = src_used[ib] @ (s * R).T + t
            x = np.concatenate([X, Y])
            q = np.concatenate([Vt_used[ia], Pt])
            n = np.concatenate([nt[ia], src_normals[ib] @ R.T])
            e = np.linalg.norm(x - q, axis=1)
            w = (e <= 3.0 * max(np.median(e), 1e-12)).astype(float)
            dR, ds, dt = _point_to_plane_step(x, q, n, w, scale)
            R, s, t = dR @ R, ds * s, ds * dR @ t + dt
            if scale and not s_lo <= s <= s_hi:
                # a collapsing (or exploding) scale fits any surface with a single point
                s_new = min(max(s, s_lo), s_hi)
                t = t + (s - s_new) * R @ P.mean(0)
                s = s_new
            move = np.linalg.norm(P @ (s * R).T + t - X, axis=1).max()
            if move < tolerance * radius:
                break
        c = cost_of(R, s, t)
        if c > best[0]:  # never return something worse than the start
            c, R, s, t = best
        return R, s, t, it, c

    # the inertia frame leaves near-ties between sign choices for shapes with weak features:
    # refine every close candidate and keep the best fit
    tries = []
    for c in proper:
        if c[1] <= 1.25 * proper[0][1] and all(np.abs(c[2] - o[2]).max() > 0.2 for o in tries):
            tries.append(c)
    tries = tries[:3]
    fits = [run_icp(c[2], s0, c[3], Vr, nr, kr) for c in tries]
    R, s, t, it, _ = min(fits, key=lambda f: f[4])
    Pr = Vr[sr]
    mirror_suspected = improper[0][1] < proper[0][1]
    mirror_distance = None
    if mirror_suspected and icp:
        # a reflection fits the inertia frames better than any rotation: fit the mirrored
        # reference too, only to decide whether the target is a mirror image (it is never
        # returned); both fits are scored by exact distances to the target surface
        Mx = np.diag([1.0, 1.0, -1.0])
        Vm = Vr @ Mx
        km = cKDTree(Vm[ur], balanced_tree=False, compact_nodes=False)
        Rm0 = improper[0][2] @ Mx  # proper rotation acting on the mirrored coordinates
        Rm, sm, tm, *_ = run_icp(Rm0, s0, improper[0][3], Vm, nr @ Mx, km)
        mirror_surface = _Surface(Vm, Fr)

        def surface_cost(V, surf, R_, s_, t_):
            da = np.sqrt(tgt.closest(V[sr] @ (s_ * R_).T + t_)[0]).mean()
            db = np.sqrt(surf.closest(((Pt - t_) @ R_) / s_)[0]).mean() * s_
            return float(0.5 * (da + db))

        mirror_distance = surface_cost(Vm, mirror_surface, Rm, sm, tm)
        proper_surface_distance = surface_cost(Vr, _Surface(Vr, Fr), R, s, t)
    # symmetric mean distance: reference samples to the target surface, target samples to
    # the nearest reference vertex (a bound within an edge length; no second AABB needed)
    d2a, _, _ = tgt.closest(Pr @ (s * R).T + t)
    db, _ = kr.query(((Pt - t) @ R) / s)
    cost = float(0.5 * (np.sqrt(d2a).mean() + s * db.mean()))
    if mirror_distance is not None:
        mirror_suspected = mirror_distance < 0.5 * proper_surface_distance
    return RigidResult(
        matrix=_matrix(R, s, t),
        rotation=R,
        scale=float(s),
        translation=t,
        vertices=Vr @ (s * R).T + t,
        mean_distance=cost,
        prealign_distances=pre,
        mirror_suspected=bool(mirror_suspected),
        mirror_distance=mirror_distance,
        iterations=it,
        target_radius=radius,
    )


def _check_overlap(rig: RigidResult, target: Mesh, tgt: _Surface, max_rigid_distance):
    """Refuse frames that rigid alignment cannot bring onto each other."""
    radius = rig.target_radius
    if max_rigid_distance is None:
        limit = 0.15 * radius
    else:
        limit = float(max_rigid_distance)
    if rig.mirror_suspected and rig.mirror_distance is not None:
        raise InputError(
            f"target: the surface looks like a mirror image of the reference (a reflection fits with a mean "
            f"distance of {rig.mirror_distance:.3g} µm, the best rotation {rig.mean_distance:.3g} µm); mirror "
            f"solutions are refused -- check the axis order / handedness of the frame"
        )
    if rig.mean_distance > limit:
        raise InputError(
            f"target: the frames do not overlap: after rigid alignment the mean surface distance is "
            f"{rig.mean_distance:.3g} µm, above the limit {limit:.3g} µm "
            f"(max_rigid_distance; default 15% of the target's radius of gyration {radius:.3g} µm)"
        )


# ----------------------------------------------------------------------------------------
# inversion check and repair
# ----------------------------------------------------------------------------------------
def _inverted_faces(x, faces, tgt: _Surface, vertex_faces, orientation: float | None = None):
    """Faces of ``(x, faces)`` whose normal opposes the target's normal under them.

    ``vertex_faces`` (V,) is the target face closest to each vertex of ``x``; the target
    normal of a face is the sum of its three vertices' target face normals. ``orientation``
    (+1/-1) is the winding relation between the two meshes (the midgut files wind inward);
    estimated by an area-weighted vote when omitted. Degenerate faces count as inverted.
    """
    n = face_normals(x, faces, normalize=False)
    area2 = np.linalg.norm(n, axis=1)
    tn = tgt.face_normals[vertex_faces][faces].sum(1)
    dots = np.einsum("fi,fi->f", n, tn)
    if orientation is None:
        orientation = 1.0 if dots.sum() >= 0 else -1.0
    scale = np.median(area2) if len(area2) else 1.0
    bad = (orientation * dots <= 0) | (area2 <= 1e-12 * max(scale, 1e-300))
    return bad, orientation


def _repair_inversions(x, faces, tgt: _Surface, I, L, orientation, max_rounds=30, lamb=0.5):
    """Untangle inverted triangles by local Laplacian relaxation and re-projection.

    Returns the new positions, their closest target faces, the number of inverted faces
    found first and the number left.
    """
    bad, _ = _inverted_faces(x, faces, tgt, I, orientation)
    n0 = int(bad.sum())
    if n0 == 0:
        return x, I, 0, 0
    x = x.copy()
    I = I.copy()
    adj = (L != 0).astype(np.int8)
    nv = len(x)
    ring = 1
    for _ in range(max_rounds):
        sel = np.zeros(nv, bool)
        sel[faces[bad].ravel()] = True
        for _ in range(ring):  # grow the neighbourhood that is relaxed
            sel = ((adj @ sel.astype(np.int8)) > 0) | sel
        idx = np.flatnonzero(sel)
        Ls = L[idx]
        for _ in range(5):
            x[idx] += lamb * (Ls @ x)
        _, I[idx], x[idx] = tgt.closest(x[idx])
        bad, _ = _inverted_faces(x, faces, tgt, I, orientation)
        if not bad.any():
            break
        ring = min(ring + 1, 6)
    return x, I, n0, int(bad.sum())


# ----------------------------------------------------------------------------------------
# shrink-wrap
# ----------------------------------------------------------------------------------------
def _shrinkwrap(x0, faces, tgt: _Surface, n_iter=6, n_smooth=5, lamb=0.5, L=None):
    """Closest-point projection alternated with a Laplacian relaxation of the displacement.

    Relaxing the displacement ``x - x0`` (not the positions) keeps the reference's own
    triangle shapes: the mesh slides on the target as a whole instead of drifting towards
    uniform triangles, so the UV correspondence is preserved as well as the target allows.
    Returns the positions (on the target) and their closest target faces.
    """
    if L is None:
        L = _uniform_laplacian(len(x0), faces)
    _, I, x = tgt.closest(x0)
    for k in range(n_iter):
        d = x - x0
        for _ in range(n_smooth):
            d = d + lamb * (L @ d)
        y = x0 + d
        if k < n_iter - 1:
            # intermediate rounds: project onto the tangent plane of the face found last
            # time (the relaxation moves vertices by a fraction of an edge); the last round
            # is an exact closest-point query, so the result lies on the target
            n = tgt.face_normals[I]
            p = tgt.V[tgt.F[I, 0]]
            x = y - np.einsum("pi,pi->p", y - p, n)[:, None] * n
        else:
            _, I, x = tgt.closest(y)
    return x, I


# ----------------------------------------------------------------------------------------
# conformal
# ----------------------------------------------------------------------------------------
def _topology(v, f, name):
    nv = len(np.unique(f))
    e = igl.edges(f)
    chi = nv - len(e) + len(f)
    loops = boundary_loops(f)
    genus2 = 2 - chi - len(loops)
    if genus2 != 0:
        raise InputError(
            f"{name}: conformal transfer needs a genus-0 surface (a disk, a tube or a closed sphere-like "
            f"surface); this one has Euler characteristic {chi} and {len(loops)} boundary loops "
            f"(genus {genus2 / 2:g}); use method='shrinkwrap'"
        )
    return loops


def _cap_holes(v, f, loops):
    """Close each boundary loop with a fan around its centroid; returns new v, f and #real faces."""
    v = [v]
    f = [f]
    n = len(v[0])
    for loop in loops:
        c = v[0][loop].mean(0)
        v.append(c[None])
        a = loop
        b = np.roll(loop, -1)
        # boundary edge a->b belongs to an existing face; the cap uses it as b->a
        f.append(np.stack([b, a, np.full(len(a), n)], 1))
        n += 1
    return np.concatenate(v), np.concatenate(f)


def _sphere_map(v, f, max_iter=40, dt=0.5, roundness=0.02):
    """Conformal map of a closed genus-0 mesh to the unit sphere.

    Conformalized mean curvature flow (Kazhdan, Solomon & Ben-Chen 2012): implicit steps
    ``(M - dt L₀) x' = M x`` with the cotangent Laplacian ``L₀`` of the *input* frozen, area
    renormalised to 4π, until the surface is round (relative spread of the radii below
    ``roundness``), then radial projection. Mean angle error about 0.6° on an ellipsoid.
    """
    from scipy.sparse.linalg import splu

    a = _vertex_areas(v, f)
    A = a.sum()
    x = (v - (a @ v) / A) * math.sqrt(4 * math.pi / A)
    L = igl.cotmatrix(x, f)
    for _ in range(max_iter):
        M = igl.massmatrix(x, f, igl.MASSMATRIX_TYPE_BARYCENTRIC)
        x = splu((M - dt * L).tocsc()).solve(M @ x)
        a = _vertex_areas(x, f)
        A = a.sum()
        x = (x - (a @ x) / A) * math.sqrt(4 * math.pi / A)
        r = np.linalg.norm(x, axis=1)
        if r.std() < roundness * r.mean():
            break
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def _mobius_ball(x, c):
    """Hyperbolic translation of the unit sphere moving the point ``c`` of the ball to 0."""
    c = np.asarray(c, float)
    cc = c @ c
    d = x - c
    return (1 - cc) * d / (d * d).sum(1, keepdims=True) - c


def _mobius_center(s, w, n_iter=200, tol=1e-8):
    """Möbius-normalise a spherical map so that the weighted centroid is the origin.

    The weights are the 3D vertex areas, so the result is canonical up to a rotation (the
    push-forward of the surface's area measure is centred), whatever the triangulation.
    """
    w = w / w.sum()
    for _ in range(n_iter):
        mu = w @ s
        nm = np.linalg.norm(mu)
        if nm < tol:
            break
        c = mu * min(0.5, 0.5 / max(nm, 1e-12))  # damped step, stays inside the ball
        s = _mobius_ball(s, c)
        s /= np.linalg.norm(s, axis=1, keepdims=True)
    return s


def _rotvec(r):
    th = np.linalg.norm(r)
    if th < 1e-15:
        return np.eye(3)
    k = r / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


def _fit_sphere_mobius(sr, st, w):
    """Best Möbius transform x ↦ R φ_c(x) of the sphere taking ``sr`` onto ``st`` (weighted)."""
    R0, _, _ = _similarity(sr, st, w, scale=False)
    sw = np.sqrt(w / w.sum())

    def apply(p, pts):
        c = np.tanh(np.linalg.norm(p[3:])) * p[3:] / max(np.linalg.norm(p[3:]), 1e-15)
        y = _mobius_ball(pts, c) if np.linalg.norm(c) > 0 else pts
        y /= np.linalg.norm(y, axis=1, keepdims=True)
        return y @ (_rotvec(p[:3]) @ R0).T

    def res(p):
        return ((apply(p, sr) - st) * sw[:, None]).ravel()

    sol = least_squares(res, np.zeros(6), method="lm", max_nfev=200)
    return lambda pts: apply(sol.x, pts)


def _fit_disk_mobius(zr, zt, w):
    """Best disk automorphism z ↦ e^{iθ} (z - a) / (1 - ā z) taking ``zr`` onto ``zt``."""
    sw = np.sqrt(w / w.sum())
    th0 = np.angle(np.sum(w * zt * np.conj(zr)))

    def apply(p, z):
        a = p[1] + 1j * p[2]
        r = abs(a)
        if r > 0:
            a = a / r * math.tanh(r)
        return np.exp(1j * p[0]) * (z - a) / (1 - np.conj(a) * z)

    def res(p):
        d = (apply(p, zr) - zt) * sw
        return np.concatenate([d.real, d.imag])

    sol = least_squares(res, np.array([th0, 0.0, 0.0]), method="lm", max_nfev=200)
    return lambda z: apply(sol.x, z)


def _conformal(x0, ref_faces, target: Mesh, tgt: _Surface, n_corr=4000, seed=0):
    """Carry the (rigidly aligned) reference ``x0`` onto the target through a conformal map."""
    # the conformal maps need every vertex in a face (libigl's mass matrix drops trailing
    # loose vertices): map the used vertices, put loose ones at their closest target point
    ur = _referenced(ref_faces, len(x0))
    if len(ur) < len(x0):
        remap = np.full(len(x0), -1, dtype=np.int64)
        remap[ur] = np.arange(len(ur))
        x = tgt.closest(x0)[2]
        x[ur] = _conformal(x0[ur], remap[ref_faces], target, tgt, n_corr=n_corr, seed=seed)
        return x
    ut = _referenced(tgt.F, len(tgt.V))
    if len(ut) < len(tgt.V):
        remap = np.full(len(tgt.V), -1, dtype=np.int64)
        remap[ut] = np.arange(len(ut))
        tgt = _Surface(tgt.V[ut], remap[tgt.F])
    rng = np.random.default_rng(seed)
    loops_r = _topology(x0, ref_faces, "reference")
    loops_t = _topology(tgt.V, tgt.F, "target")
    if len(loops_r) != len(loops_t):
        raise InputError(
            f"target: conformal transfer needs the same topology on both surfaces; the reference has "
            f"{len(loops_r)} boundary loops, the target {len(loops_t)}"
        )
    # correspondences from the rigid alignment: reference vertex -> closest target point
    nr = len(x0)
    idx = rng.choice(nr, min(n_corr, nr), replace=False)
    _, I, C = tgt.closest(x0[idx])
    B = tgt.barycentric(C, I)
    w = _vertex_areas(x0, ref_faces)[idx]
    if len(loops_r) == 1:
        # disk: harmonic map onto the unit disk, aligned by a disk automorphism
        def disk(v, f, loop):
            bnd = igl.map_vertices_to_circle(v, loop)
            z = igl.harmonic(v, f, loop, bnd, 1)
            return z[:, 0] + 1j * z[:, 1]

        zr = disk(x0, ref_faces, loops_r[0])
        zt = disk(tgt.V, tgt.F, loops_t[0])
        zt_c = np.einsum("pk,pk->p", B, zt[tgt.F[I]])
        m = _fit_disk_mobius(zr[idx], zt_c, w)
        zm = m(zr)
        zm = np.where(np.abs(zm) > 1, zm / np.abs(zm), zm)
        dom_t = np.stack([zt.real, zt.imag, np.zeros(len(zt))], 1)  # 3D for the AABB
        q = np.stack([zm.real, zm.imag, np.zeros(len(zm))], 1)
        dom_f = tgt.F
        n_real = len(tgt.F)
    else:
        vr, fr = _cap_holes(x0, ref_faces, loops_r)
        vt, ft = _cap_holes(tgt.V, tgt.F, loops_t)
        wr = _vertex_areas(vr, fr)
        wr[nr:] = 0.0  # the caps are not tissue
        wt = _vertex_areas(vt, ft)
        wt[len(tgt.V):] = 0.0
        sr = _mobius_center(_sphere_map(vr, fr), wr)
        st = _mobius_center(_sphere_map(vt, ft), wt)
        st_c = np.einsum("pk,pki->pi", B, st[tgt.F[I]])
        st_c /= np.linalg.norm(st_c, axis=1, keepdims=True)
        m = _fit_sphere_mobius(sr[idx], st_c, w)
        q = m(sr[:nr])
        dom_t, dom_f = st, ft
        n_real = len(tgt.F)
    dom = _Surface(dom_t, dom_f)
    _, J, Cd = dom.closest(q)
    Bd = dom.barycentric(Cd, J)
    # 3D positions of the domain's vertices: the target's, plus the cap centres (loop centroids)
    Vt_all = _cap_holes(tgt.V, tgt.F, loops_t)[0] if len(dom_t) > len(tgt.V) else tgt.V
    x = np.einsum("pk,pki->pi", Bd, Vt_all[dom_f[J]])
    in_cap = J >= n_real
    if in_cap.any():  # landed on an artificial cap: snap to the real surface
        _, _, x[in_cap] = tgt.closest(x[in_cap])
    return x


# ----------------------------------------------------------------------------------------
# public entry point
# ----------------------------------------------------------------------------------------
def transfer_uv(
    reference: Mesh,
    target: Mesh,
    method: str = "shrinkwrap",
    *,
    scale: bool = True,
    max_rigid_distance: float | None = None,
    n_iter: int = 6,
    n_smooth: int = 5,
    lamb: float = 0.5,
    repair: bool = True,
    seed: int = 0,
    return_report: bool = False,
    icp_samples: int = 2000,
):
    """Deform the reference mesh (with its UV map) onto the target surface.

    Parameters
    ----------
    reference : Mesh
        The mesh that carries the UV map (µm, Z, Y, X). Its faces, UVs and UV faces are kept.
    target : Mesh
        The surface to move onto (any triangulation, any vertex count; winding irrelevant).
    method : {"shrinkwrap", "rigid", "conformal"}
        See the module docstring.
    scale : bool
        Allow a uniform scale in the rigid step (growth between frames).
    max_rigid_distance : float, optional
        µm; after rigid alignment a larger mean surface distance means the frames do not
        overlap and the transfer is refused (default: 15 % of the target's radius of gyration).
    n_iter, n_smooth, lamb : int, int, float
        Shrink-wrap: relaxation rounds (each followed by a projection onto the target: the
        tangent plane of the face found before, and an exact closest-point query in the last
        round), Laplacian steps of the displacement per round and their step size.
    repair : bool
        Repair inverted triangles (shrink-wrap and conformal) by local relaxation on the target.
    seed : int
        Seed of the ICP / correspondence sampling (results are deterministic).
    return_report : bool
        Also return a dict with the rigid transform, the inversion counts and timings.
    icp_samples : int
        Vertices sampled per surface in each ICP iteration.

    Returns
    -------
    Mesh
        The reference mesh with its vertices on the target surface (same faces, ``uv``,
        ``uv_faces``); with ``return_report=True`` a tuple ``(mesh, report)``.

    Raises
    ------
    InputError
        Empty meshes, an unknown method, frames that do not overlap after rigid alignment, a
        target that is the mirror image of the reference, a topology the conformal method
        cannot map.
    """
    import time

    t0 = time.perf_counter()
    if method not in METHODS:
        raise InputError(f"method: expected one of {METHODS}, got {method!r}")
    _check_mesh(reference, "reference")
    _check_mesh(target, "target")
    tgt = _Surface(target.vertices, target.faces)
    rig = rigid_align(
        reference, target, scale=scale, seed=seed, n_samples=icp_samples, _target_surface=tgt, _checked=True
    )
    _check_overlap(rig, target, tgt, max_rigid_distance)
    report = {
        "method": method,
        "rigid_matrix": rig.matrix,
        "rigid_scale": rig.scale,
        "rigid_mean_distance": rig.mean_distance,
        "rigid_det": float(np.linalg.det(rig.rotation)),
        "mirror_suspected": rig.mirror_suspected,
        "icp_iterations": rig.iterations,
        "inverted_found": 0,
        "inverted_remaining": 0,
    }
    faces = reference.faces
    if method == "rigid":
        x = rig.vertices
    else:
        L = _uniform_laplacian(len(rig.vertices), faces)
        if method == "shrinkwrap":
            x, I = _shrinkwrap(rig.vertices, faces, tgt, n_iter=n_iter, n_smooth=n_smooth, lamb=lamb, L=L)
        else:
            x = _conformal(rig.vertices, faces, target, tgt, seed=seed)
            _, I, x = tgt.closest(x)
        # the winding relation between the two meshes: an area-weighted vote over all faces
        bad, orient = _inverted_faces(x, faces, tgt, I)
        if repair and bad.any():
            x, I, n0, n1 = _repair_inversions(x, faces, tgt, I, L, orient)
        else:
            n0 = n1 = int(bad.sum())
        report["inverted_found"] = n0
        report["inverted_remaining"] = n1
        if n1:
            warnings.warn(
                f"transfer_uv: {n1} inverted triangle(s) remain after repair (of {n0} found)",
                RuntimeWarning,
                stacklevel=2,
            )
    out = reference.copy(vertices=x)
    report["seconds"] = time.perf_counter() - t0
    if return_report:
        return out, report
    return out


# ----------------------------------------------------------------------------------------
# quality control
# ----------------------------------------------------------------------------------------
def _local_frames(v, f):
    """Per-face 2D coordinates of the corners: (F, 2, 2) upper-triangular [[a, b], [0, c]]."""
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    e1 = p1 - p0
    e2 = p2 - p0
    a = np.linalg.norm(e1, axis=1)
    ex = e1 / np.maximum(a, 1e-300)[:, None]
    n = np.cross(e1, e2)
    nn = np.linalg.norm(n, axis=1)
    ey = np.cross(n / np.maximum(nn, 1e-300)[:, None], ex)
    T = np.zeros((len(f), 2, 2))
    T[:, 0, 0] = a
    T[:, 0, 1] = np.einsum("fi,fi->f", e2, ex)
    T[:, 1, 1] = np.einsum("fi,fi->f", e2, ey)
    return T


def _corner_angles(v, f):
    p = v[f]
    out = np.empty((len(f), 3))
    for k in range(3):
        u = p[:, (k + 1) % 3] - p[:, k]
        w = p[:, (k + 2) % 3] - p[:, k]
        c = np.einsum("fi,fi->f", u, w) / np.maximum(
            np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1), 1e-300
        )
        out[:, k] = np.arccos(np.clip(c, -1, 1))
    return out


def _distortion(ref_v, v, f):
    """Per-face conformal distortion σ1/σ2 and normalised area ratio reference → ``v``."""
    Tr = _local_frames(ref_v, f)
    Tt = _local_frames(v, f)
    det_r = Tr[:, 0, 0] * Tr[:, 1, 1]
    ok = np.abs(det_r) > 1e-300
    inv = np.zeros_like(Tr)
    inv[ok, 0, 0] = 1 / Tr[ok, 0, 0]
    inv[ok, 1, 1] = 1 / Tr[ok, 1, 1]
    inv[ok, 0, 1] = -Tr[ok, 0, 1] / det_r[ok]
    J = Tt @ inv
    fro2 = (J**2).sum((1, 2))
    det = np.abs(np.linalg.det(J))
    disc = np.sqrt(np.maximum(fro2**2 - 4 * det**2, 0))
    s1 = np.sqrt((fro2 + disc) / 2)
    s2 = np.sqrt(np.maximum((fro2 - disc) / 2, 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        K = np.where(s2 > 0, s1 / s2, np.inf)
    ar = face_areas(ref_v, f)
    at = face_areas(v, f)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = (at / at.sum()) / (ar / ar.sum())
    return K, ratio


def transfer_qc(
    transferred: Mesh,
    target: Mesh,
    reference: Mesh,
    *,
    thresholds: dict | None = None,
) -> dict:
    """Quality of a transfer: distances to the target, inversions, distortion, mirror flips.

    Parameters
    ----------
    transferred : Mesh
        The result of :func:`transfer_uv` (the reference's faces, on the target surface).
    target : Mesh
        The surface it should lie on.
    reference : Mesh
        The mesh it was transferred from (same faces), for the distortion statistics.
    thresholds : dict, optional
        Overrides of :data:`QC_THRESHOLDS`; ``max_mean_distance_um`` / ``max_hausdorff_um``
        give the distance limits in µm instead of target edge lengths.

    Returns
    -------
    dict
        ``mean_distance``, ``max_distance`` (µm, transferred vertices → target surface),
        ``mean_distance_back``, ``max_distance_back`` (target vertices → transferred
        surface), ``hausdorff`` (max of both), ``edge_length`` (target mean, µm),
        ``inverted`` (faces whose normal opposes the target's), ``mirror`` (the best
        orthogonal map reference → transferred is a reflection), ``area_ratio_p01``,
        ``area_ratio_p99``, ``area_ratio_min``, ``area_log_std`` (per-face area ratio
        normalised by the total), ``conformal_mean``, ``conformal_p99``, ``conformal_max``
        (σ1/σ2 of the per-face linear map, 1 = angle preserving), ``angle_error_deg``
        (mean absolute change of the corner angles), ``ok`` and ``reason``.
    """
    _check_mesh(transferred, "transferred")
    _check_mesh(target, "target")
    _check_mesh(reference, "reference")
    if transferred.n_vertices != reference.n_vertices or not np.array_equal(transferred.faces, reference.faces):
        raise InputError(
            "transferred: expected the reference's faces and vertex count (a mesh made by transfer_uv), "
            f"got {transferred.n_vertices} vertices / {transferred.n_faces} faces for a reference with "
            f"{reference.n_vertices} / {reference.n_faces}"
        )
    thr = dict(QC_THRESHOLDS)
    thr.update(thresholds or {})
    tgt = _Surface(target.vertices, target.faces)
    x = transferred.vertices
    f = transferred.faces
    d2, I, _ = tgt.closest(x)
    # distances between the surfaces: loose vertices (in no face) are not part of either
    d = np.sqrt(d2[_referenced(f, len(x))])
    back = _Surface(x, f)
    db = np.sqrt(back.closest(target.vertices[_referenced(target.faces, target.n_vertices)])[0])
    h = _mean_edge(target.vertices, target.faces)
    bad, _ = _inverted_faces(x, f, tgt, I)
    K, ratio = _distortion(reference.vertices, x, f)
    fin = np.isfinite(ratio) & (ratio > 0)
    ang = np.degrees(np.abs(_corner_angles(x, f) - _corner_angles(reference.vertices, f)))
    # mirror: the best orthogonal map between corresponding vertices is a reflection
    used = _referenced(f, len(x))
    X = reference.vertices[used] - reference.vertices[used].mean(0)
    Y = x[used] - x[used].mean(0)
    U, _, Vt = np.linalg.svd(X.T @ Y)
    mirror = bool(np.linalg.det(U @ Vt) < 0)
    Kf = K[np.isfinite(K)]
    row = {
        "n_vertices_target": int(target.n_vertices),
        "mean_distance": float(d.mean()),
        "max_distance": float(d.max()),
        "mean_distance_back": float(db.mean()),
        "max_distance_back": float(db.max()),
        "hausdorff": float(max(d.max(), db.max())),
        "edge_length": h,
        "inverted": int(bad.sum()),
        "mirror": mirror,
        "area_ratio_min": float(ratio[fin].min()) if fin.any() else float("nan"),
        "area_ratio_p01": float(np.percentile(ratio[fin], 1)) if fin.any() else float("nan"),
        "area_ratio_p99": float(np.percentile(ratio[fin], 99)) if fin.any() else float("nan"),
        "area_log_std": float(np.log(ratio[fin]).std()) if fin.any() else float("nan"),
        "conformal_mean": float(Kf.mean()) if len(Kf) else float("inf"),
        "conformal_p99": float(np.percentile(Kf, 99)) if len(Kf) else float("inf"),
        "conformal_max": float(Kf.max()) if len(Kf) else float("inf"),
        "angle_error_deg": float(ang.mean()),
    }
    lim_mean = thr.get("max_mean_distance_um", thr["max_mean_distance"] * h)
    lim_h = thr.get("max_hausdorff_um", thr["max_hausdorff"] * h)
    reasons = []
    if row["mean_distance"] > lim_mean:
        reasons.append(f"mean distance {row['mean_distance']:.3g} µm > {lim_mean:.3g} µm")
    if row["hausdorff"] > lim_h:
        reasons.append(f"Hausdorff distance {row['hausdorff']:.3g} µm > {lim_h:.3g} µm")
    if row["inverted"] > thr["max_inverted"]:
        reasons.append(f"{row['inverted']} inverted triangle(s)")
    if mirror:
        reasons.append("mirror flip")
    if not row["conformal_p99"] <= thr["max_conformal_p99"]:
        reasons.append(f"conformal distortion p99 {row['conformal_p99']:.3g} > {thr['max_conformal_p99']:.3g}")
    row["ok"] = not reasons
    row["reason"] = "; ".join(reasons)
    return row


_QC_COLUMNS = [
    "frame",
    "ok",
    "reason",
    "source_frame",
    "method",
    "mean_distance",
    "max_distance",
    "mean_distance_back",
    "max_distance_back",
    "hausdorff",
    "edge_length",
    "inverted",
    "inverted_repaired",
    "mirror",
    "area_ratio_min",
    "area_ratio_p01",
    "area_ratio_p99",
    "area_log_std",
    "conformal_mean",
    "conformal_p99",
    "conformal_max",
    "angle_error_deg",
    "rigid_scale",
    "rigid_mean_distance",
    "seconds",
    "n_vertices_target",
]


def qc_table(rows: Sequence[dict]):
    """A pandas DataFrame of per-frame QC rows (from :func:`transfer_qc` / :func:`propagate_uv`).

    Known columns come first in a fixed order (``frame``, ``ok``, ``reason``, distances in µm,
    ``inverted``, distortion statistics, ...), sorted by ``frame`` when present.
    """
    import pandas as pd

    df = pd.DataFrame(list(rows))
    cols = [c for c in _QC_COLUMNS if c in df.columns] + [c for c in df.columns if c not in _QC_COLUMNS]
    df = df[cols]
    if "frame" in df.columns and len(df):
        df = df.sort_values("frame", kind="stable").reset_index(drop=True)
    return df


def _svg_panel(x0, y0, w, h, xs, series, title, fails, ylabel):
    out = [f'<g transform="translate({x0},{y0})">']
    out.append(f'<rect x="0" y="0" width="{w}" height="{h}" fill="white" stroke="#888"/>')
    out.append(f'<text x="{w / 2}" y="-8" font-size="13" text-anchor="middle">{title}</text>')
    out.append(
        f'<text x="-38" y="{h / 2}" font-size="11" text-anchor="middle" '
        f'transform="rotate(-90 -38 {h / 2})">{ylabel}</text>'
    )
    vals = np.concatenate([np.asarray(v, float) for _, v, _ in series]) if series else np.zeros(1)
    vals = vals[np.isfinite(vals)]
    ymax = float(vals.max()) if len(vals) else 1.0
    ymax = ymax * 1.1 if ymax > 0 else 1.0
    xmin, xmax = (min(xs), max(xs)) if len(xs) else (0, 1)
    span = max(xmax - xmin, 1)

    def X(t):
        return 10 + (t - xmin) / span * (w - 20)

    def Y(val):
        return h - 5 - val / ymax * (h - 15)

    for k in range(5):
        yv = ymax * k / 4
        out.append(f'<text x="-4" y="{Y(yv) + 4:.1f}" font-size="10" text-anchor="end">{yv:.3g}</text>')
    for t, fail in zip(xs, fails):
        if fail:
            out.append(
                f'<rect x="{X(t) - 4:.1f}" y="0" width="8" height="{h}" fill="#f4b6b6" opacity="0.7"/>'
            )
    for name, v, color in series:
        v = np.asarray(v, float)
        pts = " ".join(f"{X(t):.1f},{Y(val):.1f}" for t, val in zip(xs, v) if np.isfinite(val))
        out.append(f'<polyline points="{pts}" fill="none" stroke="{color}" stroke-width="1.5"/>')
        for t, val in zip(xs, v):
            if np.isfinite(val):
                out.append(f'<circle cx="{X(t):.1f}" cy="{Y(val):.1f}" r="2.5" fill="{color}"/>')
    for i, (name, _, color) in enumerate(series):
        out.append(f'<text x="{w - 8}" y="{14 + 13 * i}" font-size="10" text-anchor="end" fill="{color}">{name}</text>')
    for t in xs:
        out.append(f'<text x="{X(t):.1f}" y="{h + 13}" font-size="10" text-anchor="middle">{t}</text>')
    out.append("</g>")
    return out


def plot_qc(table, path) -> Path:
    """Plot a QC table (distances, inverted triangles, distortion per frame) to a file.

    Failing frames are shaded red. ``.svg`` is written directly (no dependency);
    ``.png``/``.pdf`` need matplotlib.

    Parameters
    ----------
    table : pandas.DataFrame or sequence of dict
        From :func:`qc_table` / :func:`propagate_uv`.
    path : str or Path
        Output file (``.svg``, or ``.png``/``.pdf`` with matplotlib installed).

    Returns
    -------
    Path
    """
    df = table if hasattr(table, "columns") else qc_table(table)
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"path: folder {path.parent} does not exist")
    frames = [int(t) for t in df["frame"]] if "frame" in df.columns else list(range(len(df)))
    fails = [not bool(o) for o in df["ok"]] if "ok" in df.columns else [False] * len(df)

    def col(c):
        return df[c].to_numpy(float) if c in df.columns else np.full(len(df), np.nan)

    panels = [
        (
            "distance to target (µm)",
            "µm",
            [
                ("mean", col("mean_distance"), "#1f77b4"),
                ("max", col("max_distance"), "#ff7f0e"),
                ("Hausdorff", col("hausdorff"), "#2ca02c"),
            ],
        ),
        ("inverted triangles", "count", [("inverted", col("inverted"), "#d62728")]),
        (
            "distortion vs reference",
            "ratio",
            [
                ("conformal p99", col("conformal_p99"), "#9467bd"),
                ("area p99", col("area_ratio_p99"), "#8c564b"),
            ],
        ),
    ]
    suffix = path.suffix.lower()
    if suffix == ".svg":
        w, h, gap = 520, 150, 55
        H = len(panels) * (h + gap) + 30
        out = [
            f'<svg xmlns="http://www.w3.org/2000/svg" width="{w + 80}" height="{H}" font-family="sans-serif">',
            f'<rect width="{w + 80}" height="{H}" fill="white"/>',
        ]
        for i, (title, ylab, series) in enumerate(panels):
            out += _svg_panel(60, 30 + i * (h + gap), w, h, frames, series, title, fails, ylab)
        out.append(f'<text x="{60 + w / 2}" y="{H - 4}" font-size="11" text-anchor="middle">frame</text>')
        out.append("</svg>")
        path.write_text("\n".join(out), encoding="utf-8")
        return path
    try:
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
    except ImportError as e:
        raise InputError(
            f"path: writing {suffix} needs matplotlib (not installed); use a .svg path instead"
        ) from e
    fig, axes = plt.subplots(len(panels), 1, figsize=(6, 7), sharex=True)
    for ax, (title, ylab, series) in zip(axes, panels):
        for t, fail in zip(frames, fails):
            if fail:
                ax.axvspan(t - 0.4, t + 0.4, color="#f4b6b6", alpha=0.7)
        for name, v, color in series:
            ax.plot(frames, v, "o-", color=color, label=name, ms=3)
        ax.set_title(title, fontsize=10)
        ax.set_ylabel(ylab)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("frame")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------------------
# propagation through a movie
# ----------------------------------------------------------------------------------------
def _cancelled(cancel) -> bool:
    if cancel is None:
        return False
    if hasattr(cancel, "is_set"):
        return bool(cancel.is_set())
    return bool(cancel())


def propagate_uv(
    reference: Mesh,
    key_frame_index: int,
    frames: Sequence[Mesh],
    method: str = "shrinkwrap",
    *,
    direction: str = "both",
    qc_thresholds: dict | None = None,
    progress: Callable[[int, int, dict], None] | None = None,
    cancel=None,
    **options,
):
    """Carry the reference UV map through a movie, frame k → k±1 → ….

    Each frame is reached from its neighbour nearer the key frame (the last frame that passed
    QC, so one bad frame does not poison the rest of the chain). Every frame gets a QC row;
    a frame whose transfer raised (no overlap, mirror image, bad topology) gets ``ok=False``
    with the reason and ``None`` in the mesh list, never a silent pass.

    Parameters
    ----------
    reference : Mesh
        The mesh with the UV map, lying on ``frames[key_frame_index]``.
    key_frame_index : int
        Frame of the reference (negative indices count from the end).
    frames : sequence of Mesh
        The surfaces of all frames, each meshed independently (any vertex count/topology).
    method : {"shrinkwrap", "rigid", "conformal"}
    direction : {"both", "forward", "backward"}
        Frames after the key frame, before it, or both. Frames not visited get ``None`` and
        a row with ``ok=False``, ``reason="not computed (direction=...)"``.
    qc_thresholds : dict, optional
        Passed to :func:`transfer_qc`.
    progress : callable, optional
        ``progress(done, total, row)`` after each frame.
    cancel : threading.Event or callable, optional
        Checked before each frame; when set, the remaining frames get ``reason="cancelled"``.
    **options
        Passed to :func:`transfer_uv` (``scale``, ``max_rigid_distance``, ``n_iter``, ...).

    Returns
    -------
    meshes : list of Mesh or None
        One per frame; ``meshes[key_frame_index]`` is the reference itself.
    table : pandas.DataFrame
        One QC row per frame (:func:`qc_table`), with ``frame``, ``source_frame``, ``ok``,
        ``reason`` and the :func:`transfer_qc` columns.
    """
    import time

    _check_mesh(reference, "reference")
    frames = list(frames)
    n = len(frames)
    if n == 0:
        raise InputError("frames: the list of frame meshes is empty")
    if method not in METHODS:
        raise InputError(f"method: expected one of {METHODS}, got {method!r}")
    if direction not in ("both", "forward", "backward"):
        raise InputError(f"direction: expected 'both', 'forward' or 'backward', got {direction!r}")
    k = int(key_frame_index)
    if k < 0:
        k += n
    if not 0 <= k < n:
        raise InputError(f"key_frame_index: {key_frame_index} is out of range for {n} frames")
    for i, fr in enumerate(frames):
        if not isinstance(fr, Mesh):
            raise InputError(f"frames[{i}]: expected a Mesh, got {type(fr).__name__}")

    meshes: list[Mesh | None] = [None] * n
    rows: dict[int, dict] = {}
    order = [k]
    if direction in ("both", "forward"):
        order += list(range(k + 1, n))
    if direction in ("both", "backward"):
        order += list(range(k - 1, -1, -1))
    total = len(order)

    def fail_row(i, src, reason):
        return {"frame": i, "source_frame": src, "method": method, "ok": False, "reason": reason}

    last_ok = {+1: k, -1: k}
    done = 0
    for i in order:
        if _cancelled(cancel):
            rows[i] = fail_row(i, None, "cancelled")
            continue
        t0 = time.perf_counter()
        side = 0 if i == k else (1 if i > k else -1)
        if side == 0:
            src = k
            try:
                _check_mesh(frames[k], f"frames[{k}]")
                row = transfer_qc(reference, frames[k], reference, thresholds=qc_thresholds)
                row.update(frame=k, source_frame=k, method="reference", inverted_repaired=0)
                meshes[k] = reference
            except Exception as e:  # noqa: BLE001 -- reported as a failed frame
                row = fail_row(k, k, f"{type(e).__name__}: {e}")
                meshes[k] = reference
        else:
            src = last_ok[side]
            source_mesh = meshes[src]
            try:
                _check_mesh(frames[i], f"frames[{i}]")
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    out, rep = transfer_uv(source_mesh, frames[i], method, return_report=True, **options)
                row = transfer_qc(out, frames[i], reference, thresholds=qc_thresholds)
                row.update(
                    frame=i,
                    source_frame=src,
                    method=method,
                    inverted_repaired=rep["inverted_found"] - rep["inverted_remaining"],
                    rigid_scale=rep["rigid_scale"],
                    rigid_mean_distance=rep["rigid_mean_distance"],
                )
                meshes[i] = out
                if row["ok"]:
                    last_ok[side] = i
            except Exception as e:  # noqa: BLE001 -- reported as a failed frame
                row = fail_row(i, src, f"{type(e).__name__}: {e}")
        row["seconds"] = time.perf_counter() - t0
        if not row["ok"]:
            warnings.warn(f"propagate_uv: frame {i} failed QC: {row['reason']}", RuntimeWarning, stacklevel=2)
        rows[i] = row
        done += 1
        if progress is not None:
            progress(done, total, row)
    for i in range(n):
        if i not in rows:
            rows[i] = fail_row(i, None, f"not computed (direction={direction!r})")
    return meshes, qc_table([rows[i] for i in range(n)])
