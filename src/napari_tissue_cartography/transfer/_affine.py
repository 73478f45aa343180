"""Landmarks (checked pairs of corresponding points) and the affine ICP of ``method="affine"``.

A reference mapped onto a sample of other proportions (an atlas, an "idealised embryo") needs
an anisotropic scale and shear that a similarity cannot give; closest-point projection after a
similarity then slides the map tangentially. :func:`_affine_align` fits a full affine map
``x' = A x + b`` by ICP with a least-squares affine update, started from the similarity, with
a guard against collapse (``det A > 0``, condition number bounded).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ComputationError, InputError
from ._target import _check_real, _referenced, _Surface

#: largest condition number (σmax / σmin) of the affine part: beyond it the fit is taken to
#: be collapsing (a flat surface fits anything) and its singular values are clipped
MAX_CONDITION = 6.0


def _collinear(P) -> bool:
    """Whether points (K, 3) are (numerically) on one line (or one point)."""
    s = np.linalg.svd(P - P.mean(0), compute_uv=False)
    return not (s[0] > 0 and s[1] > 1e-6 * s[0])


def _coplanar(P) -> bool:
    s = np.linalg.svd(P - P.mean(0), compute_uv=False)
    return not (s[0] > 0 and s[2] > 1e-3 * s[0])


def check_landmarks(landmarks, name: str = "landmarks"):
    """``(reference points (K, 3), target points (K, 3))`` in µm (Z, Y, X), checked.

    Returns ``None`` for ``None``, else two float64 (K, 3) arrays. Refused (InputError naming
    ``landmarks``): anything but two arrays of the same shape (K, 3), fewer than 3 pairs,
    NaN or infinite coordinates, collinear (or coincident) points on either side.
    """
    if landmarks is None:
        return None
    if isinstance(landmarks, np.ndarray) and landmarks.ndim == 3 and landmarks.shape[0] == 2:
        landmarks = (landmarks[0], landmarks[1])
    if not isinstance(landmarks, (tuple, list)) or len(landmarks) != 2:
        raise InputError(
            f"{name}: expected a pair (reference points (K, 3), target points (K, 3)) in µm (Z, Y, X), "
            f"got {type(landmarks).__name__}"
            + (f" of length {len(landmarks)}" if isinstance(landmarks, (tuple, list)) else "")
        )
    out = []
    for side, pts in zip(("reference", "target"), landmarks):
        try:
            a = np.asarray(pts, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"{name}: the {side} points are not numbers ({type(pts).__name__})") from None
        if a.ndim != 2 or a.shape[1] != 3:
            raise InputError(f"{name}: the {side} points must be (K, 3) µm (Z, Y, X), got shape {a.shape}")
        if not np.isfinite(a).all():
            raise InputError(f"{name}: the {side} points contain NaN or infinite coordinates")
        out.append(a)
    if len(out[0]) != len(out[1]):
        raise InputError(
            f"{name}: {len(out[0])} reference points but {len(out[1])} target points; the pairs are matched "
            f"by order, so both sides need the same number"
        )
    if len(out[0]) < 3:
        raise InputError(f"{name}: expected at least 3 pairs of corresponding points, got {len(out[0])}")
    for side, a in zip(("reference", "target"), out):
        if _collinear(a):
            raise InputError(
                f"{name}: the {side} points are collinear (or coincide); 3 or more points off one line are needed "
                f"to fix a rotation"
            )
    return out[0], out[1]


def check_landmarks_near(landmarks, ref_vertices, tgt_vertices, name: str = "landmarks") -> None:
    """Refuse landmark points far outside their mesh (beyond one bounding-box diagonal of it):
    points in another frame or unit, which would pull the alignment to overflow."""
    if landmarks is None:
        return
    for side, pts, v in (("reference", landmarks[0], ref_vertices), ("target", landmarks[1], tgt_vertices)):
        lo, hi = v.min(0), v.max(0)
        diag = float(np.linalg.norm(hi - lo))
        far = np.any((pts < lo - diag) | (pts > hi + diag), axis=1)
        if far.any():
            i = int(np.argmax(far))
            raise InputError(
                f"{name}: {side} point {i} {np.round(pts[i], 3).tolist()} µm lies far outside the {side} mesh "
                f"({np.round(lo, 2).tolist()}..{np.round(hi, 2).tolist()} µm); landmarks are points on the "
                f"surfaces, in µm (Z, Y, X), each in its own mesh's frame"
            )


def _affine_lstsq(P, Q, w):
    """Weighted least-squares affine ``Q ≈ P Aᵀ + b``: returns ``(A, b)``."""
    sw = np.sqrt(w / w.sum())[:, None]
    H = np.concatenate([P, np.ones((len(P), 1))], 1) * sw
    M, *_ = np.linalg.lstsq(H, Q * sw, rcond=None)
    return M[:3].T, M[3]


def _guard(A, max_condition=MAX_CONDITION):
    """``A`` with its singular values clipped to a condition number ≤ ``max_condition``;
    ``None`` when ``det A ≤ 0`` (a reflection or a collapse: never returned)."""
    if not np.isfinite(A).all():
        return None
    U, s, Vt = np.linalg.svd(A)
    if np.linalg.det(A) <= 0 or not s[0] > 0:
        return None
    s = np.maximum(s, s[0] / max_condition)
    return U @ np.diag(s) @ Vt


def landmark_affine(landmarks):
    """The least-squares affine map reference → target landmarks (≥ 4 points off one plane),
    guarded; ``None`` when the landmarks cannot fix an affine map or it is improper."""
    if landmarks is None or len(landmarks[0]) < 4 or _coplanar(landmarks[0]) or _coplanar(landmarks[1]):
        return None
    A, b = _affine_lstsq(landmarks[0], landmarks[1], np.ones(len(landmarks[0])))
    G = _guard(A)
    if G is None:
        return None
    return G, landmarks[1].mean(0) - landmarks[0].mean(0) @ G.T


def _affine_align(
    ref_vertices,
    ref_faces,
    tgt: _Surface,
    A0,
    b0,
    *,
    landmarks=None,
    landmark_weight: float = 1.0,
    max_iterations: int = 60,
    n_samples: int = 2000,
    tolerance: float = 1e-4,
    seed: int = 0,
    max_condition: float = MAX_CONDITION,
) -> dict:
    """Affine ICP reference → target started from ``x' = A0 x + b0``.

    Each iteration pairs reference samples with their closest points on the target surface
    and target samples with the nearest (moved) reference vertex, rejects pairs farther than
    3 × the median, adds the landmark pairs (together weighing ``landmark_weight`` × the
    surface pairs), and solves the weighted least-squares affine map of all pairs; the update
    is guarded (det > 0, condition ≤ ``max_condition``). Stops when the samples move less than
    ``tolerance`` × the target's radius of gyration.

    Returns
    -------
    dict
        ``A`` (3, 3), ``b`` (3,), ``matrix`` (4, 4), ``vertices`` (the moved reference
        vertices, µm), ``mean_distance`` (µm, symmetric, as the rigid step), ``condition``,
        ``det``, ``iterations``, ``clipped`` (the guard acted in some iteration).
    """
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    V = np.asarray(ref_vertices, dtype=np.float64)
    ur = _referenced(ref_faces, len(V))
    ut = _referenced(tgt.F, len(tgt.V))
    sr = rng.choice(ur, min(n_samples, len(ur)), replace=False)
    st = rng.choice(ut, min(n_samples, len(ut)), replace=False)
    P = V[sr]
    Pt = tgt.V[st]
    Vu = V[ur]
    c = tgt.V[ut].mean(0)
    radius = math.sqrt(max(((tgt.V[ut] - c) ** 2).sum(1).mean(), 1e-300))
    A = _guard(np.asarray(A0, dtype=np.float64), max_condition)
    if A is None:
        raise ComputationError("affine alignment: the initial transform is improper (det <= 0)")
    b = np.asarray(b0, dtype=np.float64)
    lm = landmarks
    # target samples are paired with the nearest reference vertex in reference coordinates
    # (through the inverse map): one tree for all iterations instead of one per iteration
    kr = cKDTree(Vu, balanced_tree=False, compact_nodes=False)

    def nearest_ref(A, b):
        return kr.query((Pt - b) @ np.linalg.inv(A).T)[1]

    def cost(A, b):
        da = np.sqrt(tgt.closest(P @ A.T + b)[0]).mean()
        db = np.linalg.norm(Vu[nearest_ref(A, b)] @ A.T + b - Pt, axis=1)
        return float(0.5 * (da + db.mean()))

    clipped = False
    it = 0
    for it in range(1, max_iterations + 1):
        X = P @ A.T + b
        _, _, C = tgt.closest(X)
        ib = nearest_ref(A, b)
        src = np.concatenate([P, Vu[ib]])
        dst = np.concatenate([C, Pt])
        e = np.linalg.norm(np.concatenate([X - C, Vu[ib] @ A.T + b - Pt]), axis=1)
        w = (e <= 3.0 * max(np.median(e), 1e-12)).astype(float)
        if lm is not None:
            wl = np.full(len(lm[0]), landmark_weight * w.sum() / len(lm[0]))
            src = np.concatenate([src, lm[0]])
            dst = np.concatenate([dst, lm[1]])
            w = np.concatenate([w, wl])
        A_new, _ = _affine_lstsq(src, dst, w)
        G = _guard(A_new, max_condition)
        if G is None:  # the update would reflect or collapse the surface: keep the last good fit
            clipped = True
            break
        clipped |= not np.allclose(G, A_new)
        # with A fixed (clipped), b is the weighted mean offset
        ww = w / w.sum()
        b_new = ww @ dst - (ww @ src) @ G.T
        move = np.linalg.norm(P @ G.T + b_new - X, axis=1).max()
        A, b = G, b_new
        if move < tolerance * radius:
            break
    if not (np.isfinite(A).all() and np.isfinite(b).all()):
        raise ComputationError("affine alignment: ICP produced a non-finite transform")
    M = np.eye(4)
    M[:3, :3] = A
    M[:3, 3] = b
    s = np.linalg.svd(A, compute_uv=False)
    return dict(
        A=A, b=b, matrix=M, vertices=V @ A.T + b, mean_distance=cost(A, b), condition=float(s[0] / s[2]),
        det=float(np.linalg.det(A)), iterations=it, clipped=bool(clipped),
    )


def check_landmark_weight(value) -> float:
    return _check_real(value, "landmark_weight", positive=True)
