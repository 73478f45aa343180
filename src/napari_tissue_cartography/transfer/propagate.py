"""Carry a UV map through a movie, frame k → k±1 → …, with a QC row per frame."""

from __future__ import annotations

import inspect
import logging
import time
import warnings
from typing import Callable, Sequence

from ..errors import EXPECTED_ERRORS, Cancelled, InputError
from ..types import Mesh
from ._api import METHODS, _check_options, _transfer, transfer_with_report
from ._target import _check_mesh
from ._affine import check_landmarks
from .qc import _thresholds, qc_table, transfer_qc

__all__ = ["propagate_uv", "transfer_to_each"]

_log = logging.getLogger(__name__)

# the keyword options of transfer_uv that propagate_uv passes on, with their defaults
_TRANSFER_DEFAULTS = {
    k: p.default
    for k, p in inspect.signature(transfer_with_report).parameters.items()
    if p.kind is p.KEYWORD_ONLY and k not in ("method", "landmarks")
}
_TRANSFER_OPTIONS = tuple(_TRANSFER_DEFAULTS)


def _cancelled(cancel) -> bool:
    """Whether ``cancel`` (None, a threading.Event or a callable returning bool) is set."""
    if cancel is None:
        return False
    if hasattr(cancel, "is_set"):
        return bool(cancel.is_set())
    return bool(cancel())


def _check_frame_landmarks(landmarks, n: int) -> list:
    """Per-frame landmark arrays (or None), checked: one entry per frame, (K, 3) finite, the
    same K in every frame that has them."""
    import numpy as np

    if landmarks is None:
        return [None] * n
    try:
        lms = list(landmarks)
    except TypeError:
        raise InputError(f"landmarks: expected one (K, 3) array (or None) per frame, got {type(landmarks).__name__}") from None
    if len(lms) != n:
        raise InputError(f"landmarks: expected one entry per frame ({n}), got {len(lms)}")
    out, ks = [], set()
    for i, a in enumerate(lms):
        if a is None:
            out.append(None)
            continue
        try:
            a = np.asarray(a, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"landmarks[{i}]: expected (K, 3) numbers, got {type(a).__name__}") from None
        if a.ndim != 2 or a.shape[1] != 3:
            raise InputError(f"landmarks[{i}]: expected (K, 3) µm (Z, Y, X), got shape {a.shape}")
        if not np.isfinite(a).all():
            raise InputError(f"landmarks[{i}]: the points contain NaN or infinite coordinates")
        ks.add(len(a))
        out.append(a)
    if len(ks) > 1:
        raise InputError(f"landmarks: the frames have different numbers of points {sorted(ks)}; pairs are matched by order")
    return out


def _transfer_opts(method: str, options: dict, qc_thresholds) -> dict:
    """The checked transfer options of one chain or one-to-all run (method, options, QC limits)."""
    if method not in METHODS:
        raise InputError(f"method: expected one of {METHODS}, got {method!r}")
    unknown = set(options) - set(_TRANSFER_OPTIONS)
    if unknown:
        raise InputError(f"options: unknown transfer option(s) {sorted(unknown)}; expected some of {_TRANSFER_OPTIONS}")
    opts = _check_options(method, **{**_TRANSFER_DEFAULTS, **options})
    _thresholds(qc_thresholds)
    return opts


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
    landmarks=None,
    **options,
):
    """Carry the reference UV map through a movie, frame k → k±1 → ….

    Each frame is reached from its neighbour nearer the key frame (the last frame that passed
    QC, so one bad frame does not poison the rest of the chain). Every frame gets a QC row;
    a frame whose transfer raised one of the library's expected errors (no overlap, mirror
    image, bad topology, a solver failure: :data:`~napari_tissue_cartography.errors.EXPECTED_ERRORS`)
    gets ``ok=False`` with the reason and ``None`` in the mesh list, never a silent pass. Any
    other exception is a bug: it is logged with its traceback and raised. A
    :class:`~napari_tissue_cartography.errors.Cancelled` raised inside (by a ``progress``
    callback, say) is raised too.

    Parameters
    ----------
    reference : Mesh
        The mesh with the UV map, lying on ``frames[key_frame_index]``.
    key_frame_index : int
        Frame of the reference (negative indices count from the end).
    frames : sequence of Mesh
        The surfaces of all frames, each meshed independently (any vertex count/topology).
    method : {"shrinkwrap", "rigid", "conformal", "affine"}
    direction : {"both", "forward", "backward"}
        Frames after the key frame, before it, or both. Frames not visited get ``None`` and
        a row with ``ok=False``, ``reason="not computed (direction=...)"``.
    qc_thresholds : dict, optional
        Passed to :func:`transfer_qc`.
    progress : callable, optional
        ``progress(done, total, row)`` after each frame.
    cancel : threading.Event or callable, optional
        Checked before each frame; when set, the remaining frames get ``reason="cancelled"``.
    landmarks : sequence of (K, 3) arrays or None, optional
        One entry per frame: points picked on that frame's surface, µm (Z, Y, X), matched by
        order across frames (``None`` for a frame without). A transfer from frame j to frame
        i uses ``(landmarks[j], landmarks[i])`` when both exist (see :func:`transfer_uv`),
        and the QC measures the key frame's landmarks carried onto frame i against
        ``landmarks[i]``.
    **options
        Passed to :func:`transfer_uv` (``scale``, ``max_rigid_distance``, ``n_iter``, ...);
        checked before the first frame.

    Returns
    -------
    meshes : list of Mesh or None
        One per frame; ``meshes[key_frame_index]`` is the reference itself.
    table : pandas.DataFrame
        One QC row per frame (:func:`qc_table`), with ``frame``, ``source_frame``, ``ok``,
        ``reason`` and the :func:`transfer_qc` columns.
    """
    _check_mesh(reference, "reference")
    frames = list(frames)
    n = len(frames)
    if n == 0:
        raise InputError("frames: the list of frame meshes is empty")
    opts = _transfer_opts(method, options, qc_thresholds)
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
    lms = _check_frame_landmarks(landmarks, n)

    def pair(a, b):
        if lms[a] is None or lms[b] is None:
            return None
        return check_landmarks((lms[a], lms[b]), f"landmarks[{a}], landmarks[{b}]")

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
            meshes[k] = reference
            try:
                _check_mesh(frames[k], f"frames[{k}]")
                row = transfer_qc(reference, frames[k], reference, thresholds=qc_thresholds,
                                  prediction=reference.vertices, landmarks=pair(k, k))
                row.update(frame=k, source_frame=k, method="reference", inverted_repaired=0)
            except Cancelled:
                raise
            except EXPECTED_ERRORS as e:  # reported as a failed frame
                row = fail_row(k, k, f"{type(e).__name__}: {e}")
            except Exception:
                _log.exception("propagate_uv: unexpected error on the key frame %d", k)
                raise
        else:
            src = last_ok[side]
            source_mesh = meshes[src]
            try:
                _check_mesh(frames[i], f"frames[{i}]")
                with warnings.catch_warnings():
                    # what the transfer warns about (remaining inversions) is in the QC row
                    warnings.simplefilter("ignore", RuntimeWarning)
                    out, rep = _transfer(source_mesh, frames[i], dict(opts, landmarks=pair(src, i), predict=True))
                # the sliding check compares with an affine alignment of the *source* frame
                # (frame-to-frame motion is near affine; the key frame may be far away)
                row = transfer_qc(out, frames[i], reference, thresholds=qc_thresholds,
                                  prediction=rep["predicted_vertices"],
                                  landmarks=pair(k, i))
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
            except Cancelled:
                raise
            except EXPECTED_ERRORS as e:  # reported as a failed frame
                row = fail_row(i, src, f"{type(e).__name__}: {e}")
            except Exception:
                _log.exception("propagate_uv: unexpected error on frame %d (from frame %d)", i, src)
                raise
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


def transfer_to_each(
    reference: Mesh,
    targets: Sequence[Mesh],
    method: str = "shrinkwrap",
    *,
    reference_landmarks=None,
    landmarks=None,
    qc_thresholds: dict | None = None,
    progress: Callable[[int, int, dict], None] | None = None,
    cancel=None,
    **options,
):
    """The reference transferred onto every target independently (one-to-all), a QC row each.

    For surfaces of different samples (an atlas onto embryos) or frames all close to the
    reference; :func:`propagate_uv` chains through a movie instead. Failures are rows, as in
    :func:`propagate_uv`.

    Parameters
    ----------
    reference : Mesh
        With the UV map.
    targets : sequence of Mesh
    method : {"shrinkwrap", "rigid", "conformal", "affine"}
    reference_landmarks : (K, 3) array, optional
        Points picked on the reference, µm (Z, Y, X).
    landmarks : sequence of (K, 3) arrays or None, optional
        One per target (``None`` for a target without): its points matched by order with
        ``reference_landmarks``.
    qc_thresholds, progress, cancel, **options
        As in :func:`propagate_uv`.

    Returns
    -------
    meshes : list of Mesh or None
    table : pandas.DataFrame
        One row per target (``frame`` = its index, ``source_frame`` = -1).
    """
    _check_mesh(reference, "reference")
    targets = list(targets)
    n = len(targets)
    if n == 0:
        raise InputError("targets: the list of target meshes is empty")
    opts = _transfer_opts(method, options, qc_thresholds)
    for i, fr in enumerate(targets):
        if not isinstance(fr, Mesh):
            raise InputError(f"targets[{i}]: expected a Mesh, got {type(fr).__name__}")
    lms = _check_frame_landmarks(landmarks, n)
    ref_lm = None if reference_landmarks is None else _check_frame_landmarks([reference_landmarks], 1)[0]
    pairs = [None if (ref_lm is None or lm is None) else check_landmarks((ref_lm, lm), f"landmarks[{i}]")
             for i, lm in enumerate(lms)]
    if reference.uv is None:
        raise InputError("reference: the mesh has no UV map to transfer")
    meshes: list[Mesh | None] = [None] * n
    rows = []
    for i, tg in enumerate(targets):
        if _cancelled(cancel):
            rows.append({"frame": i, "source_frame": None, "method": method, "ok": False, "reason": "cancelled"})
            continue
        t0 = time.perf_counter()
        try:
            _check_mesh(tg, f"targets[{i}]")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # in the QC row
                out, rep = _transfer(reference, tg, dict(opts, landmarks=pairs[i], predict=True))
            row = transfer_qc(out, tg, reference, thresholds=qc_thresholds, prediction=rep["predicted_vertices"],
                              landmarks=pairs[i])
            row.update(frame=i, source_frame=-1, method=method,
                       inverted_repaired=rep["inverted_found"] - rep["inverted_remaining"],
                       rigid_scale=rep["rigid_scale"], rigid_mean_distance=rep["rigid_mean_distance"])
            meshes[i] = out
        except Cancelled:
            raise
        except EXPECTED_ERRORS as e:
            row = {"frame": i, "source_frame": -1, "method": method, "ok": False, "reason": f"{type(e).__name__}: {e}"}
        row["seconds"] = time.perf_counter() - t0
        if not row["ok"]:
            warnings.warn(f"transfer_to_each: target {i} failed QC: {row['reason']}", RuntimeWarning, stacklevel=2)
        rows.append(row)
        if progress is not None:
            progress(i + 1, n, row)
    return meshes, qc_table(rows)
