"""The public entry points of one transfer: :func:`transfer_uv` and :func:`transfer_with_report`."""

from __future__ import annotations

import dataclasses
import time
import warnings

import numpy as np

from .._geometry import face_areas, uniform_laplacian
from ..errors import ComputationError, InputError
from ..types import Mesh
from ._affine import _affine_align, check_landmark_weight, check_landmarks, landmark_affine
from ._conformal import _conformal
from ._rigid import _check_overlap, _rigid_align
from ._shrinkwrap import _inverted_faces, _repair_inversions, _shrinkwrap
from ._target import _check_count, _check_mesh, _check_real, _Surface

METHODS = ("rigid", "shrinkwrap", "conformal", "affine")

_PARAMETERS_DOC = """
    reference : Mesh
        The mesh that carries the UV map (µm, Z, Y, X). Its faces, UVs and UV faces are kept.
    target : Mesh
        The surface to move onto (any triangulation, any vertex count; winding irrelevant).
    method : {"shrinkwrap", "rigid", "conformal", "affine"}
        See the package docstring. ``"rigid"`` with ``scale=True`` is the similarity;
        ``"affine"`` adds anisotropic scale and shear (affine ICP) before the shrink-wrap.
    scale : bool
        Allow a uniform scale in the rigid step (growth between frames).
    max_rigid_distance : float, optional
        µm; after rigid alignment a larger mean surface distance means the frames do not
        overlap and the transfer is refused (default: 15 % of the target's radius of gyration).
    n_iter, n_smooth, lamb : int, int, float
        Shrink-wrap: relaxation rounds (each followed by a projection onto the target: the
        tangent plane of the face found before, and an exact closest-point query in the last
        round), Laplacian steps of the displacement per round and their step size (0 < lamb ≤ 1).
    repair : bool
        Repair inverted and degenerate triangles (shrink-wrap and conformal) by local
        relaxation on the target; what cannot be repaired is reported (``inverted_remaining``)
        and warned about, and fails the QC.
    seed : int
        Seed of the ICP / correspondence sampling (results are deterministic).
    icp_samples : int
        Vertices sampled per surface in each ICP iteration (≥ 3).
    landmarks : (ref_points (K, 3), target_points (K, 3)), optional
        Pairs of corresponding points, µm (Z, Y, X), matched by order, K ≥ 3 and not
        collinear: their Procrustes fit replaces the inertia-frame pre-alignment, and they take
        part in every ICP step (rigid and affine) as weighted point-to-point pairs; with
        ``method="affine"`` and ≥ 4 pairs off one plane their least-squares affine fit is a
        second starting point. The points need not be vertices.
    landmark_weight : float
        Weight of all landmark pairs together relative to all surface pairs (> 0)."""


def _check_options(method, scale, max_rigid_distance, n_iter, n_smooth, lamb, repair, seed, icp_samples,
                   landmarks=None, landmark_weight=1.0) -> dict:
    """Every parameter checked, named in the InputError, before anything is allocated."""
    if method not in METHODS:
        raise InputError(f"method: expected one of {METHODS}, got {method!r}")
    for name, val in (("scale", scale), ("repair", repair)):
        if not isinstance(val, (bool, np.bool_)):
            raise InputError(f"{name}: expected True or False, got {val!r}")
    lamb = _check_real(lamb, "lamb", positive=True)
    if lamb > 1:
        raise InputError(f"lamb: expected a step size in (0, 1], got {lamb!r}")
    return dict(
        method=method,
        scale=bool(scale),
        max_rigid_distance=_check_real(max_rigid_distance, "max_rigid_distance", positive=True, allow_none=True),
        n_iter=_check_count(n_iter, "n_iter", 0),
        n_smooth=_check_count(n_smooth, "n_smooth", 0),
        lamb=lamb,
        repair=bool(repair),
        seed=_check_count(seed, "seed", 0),
        icp_samples=_check_count(icp_samples, "icp_samples", 3),
        landmarks=check_landmarks(landmarks),
        landmark_weight=check_landmark_weight(landmark_weight),
    )


def _fold_free(x, I, faces, tgt: _Surface, weights, L, repair: bool, max_attempts: int = 3):
    """Detect inverted / degenerate faces after the final projection and repair them.

    ``x`` lie on the target, ``I`` are target faces they lie on (from the final closest-point
    query; a second query of the same points costs 20 % of a shrink-wrap frame and can only
    pick the neighbouring face of an edge the point lies on). After each repair the positions
    are queried again. Returns the positions and the counts ``(found, inverted left,
    degenerate left)``.
    """
    fl = _inverted_faces(x, faces, tgt, I, weights)
    n0 = int((fl["flipped"] | fl["degenerate"]).sum())
    for _ in range(max_attempts if repair else 0):
        if not (fl["flipped"] | fl["degenerate"]).any():
            break
        x, I, _, _ = _repair_inversions(x, faces, tgt, I, weights, L)
        _, I, _ = tgt.closest(x)
        fl = _inverted_faces(x, faces, tgt, I, weights)
    return x, n0, int(fl["flipped"].sum()), int(fl["degenerate"].sum())


def _check_finite(x, method):
    if not np.isfinite(x).all():
        raise ComputationError(f"transfer_uv: the {method} transfer produced non-finite vertex positions")


def _prealign_affine(reference: Mesh, tgt: _Surface, rig, opts: dict) -> dict:
    """The affine ICP of ``method="affine"`` from the similarity ``rig`` and, with ≥ 4 landmarks
    off one plane, from their affine fit too; the better fit (mean surface distance) wins."""
    lm = opts.get("landmarks")
    kw = dict(landmarks=lm, landmark_weight=opts.get("landmark_weight", 1.0), seed=opts["seed"],
              n_samples=opts["icp_samples"])
    fits = [_affine_align(reference.vertices, reference.faces, tgt, rig.scale * rig.rotation, rig.translation, **kw)]
    start = landmark_affine(lm)
    if start is not None:
        fits.append(_affine_align(reference.vertices, reference.faces, tgt, start[0], start[1], **kw))
    return min(fits, key=lambda f: f["mean_distance"])


def _transfer(reference: Mesh, target: Mesh, opts: dict) -> tuple[Mesh, dict]:
    """The one implementation behind :func:`transfer_uv` and :func:`transfer_with_report`."""
    t0 = time.perf_counter()
    method = opts["method"]
    tgt = _Surface(target.vertices, target.faces)
    lm = opts.get("landmarks")
    lw = opts.get("landmark_weight", 1.0)
    rig = _rigid_align(reference, tgt, scale=opts["scale"], seed=opts["seed"], n_samples=opts["icp_samples"],
                       landmarks=lm, landmark_weight=lw)
    aff = None
    if method == "affine":
        # the overlap is judged after the affine fit: a target of other proportions (the very
        # case of this method) can be farther than the limit from its best similarity
        aff = _prealign_affine(reference, tgt, rig, opts)
        _check_overlap(dataclasses.replace(rig, mean_distance=min(rig.mean_distance, aff["mean_distance"])),
                       opts["max_rigid_distance"], after="affine")
    else:
        _check_overlap(rig, opts["max_rigid_distance"])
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
        "degenerate_remaining": 0,
        "landmarks": len(lm[0]) if lm is not None else 0,
    }
    faces = reference.faces
    x0 = rig.vertices
    if method == "affine":
        x0 = aff["vertices"]
        report.update(affine_matrix=aff["matrix"], affine_condition=aff["condition"], affine_det=aff["det"],
                      affine_mean_distance=aff["mean_distance"], affine_iterations=aff["iterations"],
                      affine_clipped=aff["clipped"])
    report["prealigned_vertices"] = x0
    if opts.get("predict"):
        # the affine prediction the QC's sliding check compares with, from this rigid step
        # (the one predict_positions would compute again)
        report["predicted_vertices"] = x0 if method == "affine" else _prealign_affine(reference, tgt, rig, opts)["vertices"]
    if method == "rigid":
        x = rig.vertices
    else:
        L = uniform_laplacian(len(rig.vertices), faces)
        if method in ("shrinkwrap", "affine"):
            x, I = _shrinkwrap(x0, faces, tgt, n_iter=opts["n_iter"], n_smooth=opts["n_smooth"],
                               lamb=opts["lamb"], L=L)
        else:
            x = _conformal(rig.vertices, faces, tgt, seed=opts["seed"])
            _, I, x = tgt.closest(x)
        _check_finite(x, method)  # before any further AABB query
        weights = face_areas(reference.vertices, faces)
        x, n0, n1, n_deg = _fold_free(x, I, faces, tgt, weights, L, opts["repair"])
        report["inverted_found"] = n0
        report["inverted_remaining"] = n1
        report["degenerate_remaining"] = n_deg
        if n1:
            warnings.warn(
                f"transfer_uv: {n1} inverted triangle(s) remain after repair (of {n0} found); "
                f"the QC reports them and fails the frame",
                RuntimeWarning,
                stacklevel=3,
            )
    _check_finite(x, method)
    out = reference.copy(vertices=x)
    report["seconds"] = time.perf_counter() - t0
    return out, report


def transfer_with_report(
    reference: Mesh,
    target: Mesh,
    *,
    method: str = "shrinkwrap",
    scale: bool = True,
    max_rigid_distance: float | None = None,
    n_iter: int = 6,
    n_smooth: int = 5,
    lamb: float = 0.5,
    repair: bool = True,
    seed: int = 0,
    icp_samples: int = 2000,
    landmarks=None,
    landmark_weight: float = 1.0,
) -> tuple[Mesh, dict]:
    """:func:`transfer_uv`, also returning what happened.

    Parameters
    ----------
    {params}

    Returns
    -------
    mesh : Mesh
        As :func:`transfer_uv`.
    report : dict
        ``method``; the rigid step: ``rigid_matrix`` ((4, 4) µm), ``rigid_scale``,
        ``rigid_mean_distance`` (µm), ``rigid_det`` (always +1), ``mirror_suspected``,
        ``icp_iterations``; ``landmarks`` (pairs used); ``prealigned_vertices`` ((V, 3) µm,
        the reference after the pre-alignment, before the shrink-wrap); with
        ``method="affine"``: ``affine_matrix`` ((4, 4) µm), ``affine_condition``,
        ``affine_det`` (> 0), ``affine_mean_distance`` (µm), ``affine_iterations``,
        ``affine_clipped`` (the condition guard acted); the inversion repair: ``inverted_found`` (inverted + degenerate
        faces after the final projection), ``inverted_remaining``, ``degenerate_remaining``
        (after repair; 0 for ``method="rigid"``, which is not checked); ``seconds``.

    Raises
    ------
    InputError
        Empty or malformed meshes, a reference without a UV map, a bad parameter (named), frames that do not overlap after
        rigid alignment, a target that is the mirror image of the reference, a topology the
        conformal method cannot map.
    ComputationError
        A solver failed or the result is not finite.
    """
    opts = _check_options(method, scale, max_rigid_distance, n_iter, n_smooth, lamb, repair, seed, icp_samples,
                          landmarks, landmark_weight)
    _check_mesh(reference, "reference")
    _check_mesh(target, "target")
    if opts["method"] == "conformal":
        # a topology the conformal map cannot take is the more basic problem: name it first
        from ._conformal import _genus0_loops

        _genus0_loops(reference.faces, reference.n_vertices, "reference")
    if reference.uv is None:
        # the result would be a deformed mesh without the map it exists to carry
        raise InputError(
            "reference: the mesh has no UV map; transfer_uv carries the reference's UV map onto the target "
            "(make one first, e.g. with uv_disk, uv_from_seam or uv_spherical)"
        )
    return _transfer(reference, target, opts)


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
    icp_samples: int = 2000,
    landmarks=None,
    landmark_weight: float = 1.0,
) -> Mesh:
    """Deform the reference mesh (with its UV map) onto the target surface.

    Parameters
    ----------
    {params}

    Returns
    -------
    Mesh
        The reference mesh with its vertices on the target surface (same faces, ``uv``,
        ``uv_faces``). :func:`transfer_with_report` also returns the rigid transform and the
        inversion counts.

    Raises
    ------
    InputError
        Empty or malformed meshes, a reference without a UV map, a bad parameter (named), frames that do not overlap after
        rigid alignment, a target that is the mirror image of the reference, a topology the
        conformal method cannot map.
    ComputationError
        A solver failed or the result is not finite.
    """
    return transfer_with_report(
        reference, target, method=method, scale=scale, max_rigid_distance=max_rigid_distance, n_iter=n_iter,
        n_smooth=n_smooth, lamb=lamb, repair=repair, seed=seed, icp_samples=icp_samples, landmarks=landmarks,
        landmark_weight=landmark_weight,
    )[0]


for _f in (transfer_with_report, transfer_uv):
    if _f.__doc__:  # None under python -OO
        _f.__doc__ = _f.__doc__.replace("    {params}", _PARAMETERS_DOC.strip("\n"))
del _f
