"""Rigid (similarity) alignment: inertia-frame pre-alignment and symmetric ICP."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from .._geometry import face_normals, vertex_normals
from ..errors import ComputationError, InputError
from ..types import Mesh
from ._target import _check_count, _check_mesh, _check_real, _referenced, _Surface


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


def _rotvec(r) -> np.ndarray:
    """(3, 3) rotation matrix of the rotation vector ``r`` (axis × angle in radians)."""
    return Rotation.from_rotvec(np.asarray(r, dtype=np.float64)).as_matrix()


def _similarity(P, Q, w=None, scale=True):
    """Weighted least-squares proper similarity P → Q (Umeyama), never a reflection.

    Returns ``(R, s, t)`` with ``Q ≈ s R P + t``. The rotation is scipy's weighted Kabsch
    solution (``Rotation.align_vectors``, which always returns a proper rotation); the scale
    is Umeyama's ``Σ w yᵀ R x / Σ w |x|²`` of the centred points.
    """
    w = np.ones(len(P)) if w is None else np.asarray(w, dtype=np.float64)
    w = w / w.sum()
    mp = w @ P
    mq = w @ Q
    X = P - mp
    Y = Q - mq
    R = Rotation.align_vectors(Y, X, weights=w)[0].as_matrix()
    var = float(w @ (X**2).sum(1))
    s = float(w @ np.einsum("pi,pi->p", Y, X @ R.T) / var) if (scale and var > 0) else 1.0
    t = mq - s * R @ mp
    return R, s, t


def _angle(R) -> float:
    """Rotation angle (radians) of a proper rotation matrix."""
    return float(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)))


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
    try:
        sol = np.linalg.solve(M + 1e-12 * np.eye(M.shape[0]), rhs)
    except np.linalg.LinAlgError as e:
        raise ComputationError(f"rigid alignment: the ICP step is singular ({e})") from e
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
    _check_mesh(reference, "reference")
    _check_mesh(target, "target")
    opts = _check_rigid_options(max_iterations=max_iterations, n_samples=n_samples, tolerance=tolerance)
    return _rigid_align(
        reference, _Surface(target.vertices, target.faces), scale=scale, icp=icp, seed=seed, **opts
    )


def _check_rigid_options(*, max_iterations, n_samples, tolerance) -> dict:
    """The ICP parameters, checked (InputError naming the parameter) before any allocation."""
    return dict(
        max_iterations=_check_count(max_iterations, "max_iterations", 0),
        n_samples=_check_count(n_samples, "n_samples", 3),
        tolerance=_check_real(tolerance, "tolerance", positive=True),
    )


def _rigid_align(
    reference: Mesh,
    tgt: _Surface,
    *,
    scale: bool = True,
    icp: bool = True,
    max_iterations: int = 40,
    n_samples: int = 2000,
    tolerance: float = 1e-4,
    seed: int = 0,
    landmarks=None,
    landmark_weight: float = 1.0,
) -> RigidResult:
    """:func:`rigid_align` on checked input, with the target's query structure built already.

    ``landmarks`` (checked pairs, :func:`._affine.check_landmarks`) replace the inertia-frame
    candidates by their Procrustes fit and take part in every ICP step as point-to-point pairs
    weighing together ``landmark_weight`` × the surface pairs.
    """
    from scipy.spatial import cKDTree

    from ._affine import check_landmarks_near

    rng = np.random.default_rng(seed)
    Vr, Fr = reference.vertices, reference.faces
    check_landmarks_near(landmarks, Vr[_referenced(Fr, len(Vr))], tgt.V[_referenced(tgt.F, len(tgt.V))])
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
            c = 0.5 * (da.mean() + s * db.mean())
            if landmarks is not None:
                c += landmark_weight * np.linalg.norm(landmarks[0] @ (s * R).T + t - landmarks[1], axis=1).mean()
            return float(c)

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
            if landmarks is not None:
                # a landmark pair is point-to-point: three planes through the target point
                K = len(landmarks[0])
                xl = np.repeat(landmarks[0] @ (s * R).T + t, 3, axis=0)
                ql = np.repeat(landmarks[1], 3, axis=0)
                nl = np.tile(np.eye(3), (K, 1))
                wl = np.full(3 * K, landmark_weight * w.sum() / K)
                x, q, n, w = (np.concatenate([x, xl]), np.concatenate([q, ql]), np.concatenate([n, nl]),
                              np.concatenate([w, wl]))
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
    # a shape with symmetries (an ellipsoid) ties several candidates: the one nearest the
    # identity is tried first and wins a near-tie below (frames of a movie share coordinates;
    # a 180° turn between two frames would flip the map while every distance looks perfect)
    close = [c for c in proper if c[1] <= 1.25 * proper[0][1] + 1e-3 * radius]
    close = [min(close, key=lambda c: _angle(c[2]))] + close
    tries = []
    for c in close:
        if all(np.abs(c[2] - o[2]).max() > 0.2 for o in tries):
            tries.append(c)
    tries = tries[:3]
    if landmarks is not None:
        # the landmarks decide the orientation (Procrustes fit); the inertia frames are kept
        # only for the mirror test below
        Rl, sl, tl = _similarity(landmarks[0], landmarks[1], scale=scale)
        if scale and not s_lo <= sl <= s_hi:
            sl = min(max(sl, s_lo), s_hi)
            tl = landmarks[1].mean(0) - sl * Rl @ landmarks[0].mean(0)
        tries = [(True, 0.0, Rl, tl if scale else landmarks[1].mean(0) - Rl @ landmarks[0].mean(0))]
        s0 = sl if scale else 1.0
    fits = [run_icp(c[2], s0, c[3], Vr, nr, kr) for c in tries]
    best = min(f[4] for f in fits)
    R, s, t, it, _ = min((f for f in fits if f[4] <= 1.02 * best + 1e-3 * radius), key=lambda f: _angle(f[0]))
    Pr = Vr[sr]
    # with landmarks the orientation is the user's (a mirrored landmark set fits badly and
    # fails the overlap check); without, the inertia frames decide whether to test a mirror
    mirror_suspected = landmarks is None and improper[0][1] < proper[0][1]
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
    if not (np.isfinite(R).all() and np.isfinite(t).all() and math.isfinite(s) and s > 0 and math.isfinite(cost)):
        raise ComputationError(
            f"rigid alignment: ICP produced a non-finite transform (scale {s!r}, mean distance {cost!r})"
        )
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


def _check_overlap(rig: RigidResult, max_rigid_distance, after: str = "rigid"):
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
            f"target: the frames do not overlap: after {after} alignment the mean surface distance is "
            f"{rig.mean_distance:.3g} µm, above the limit {limit:.3g} µm "
            f"(max_rigid_distance; default 15% of the target's radius of gyration {radius:.3g} µm)"
        )

