"""Quality control of a transfer: one frame (:func:`transfer_qc`), a table (:func:`qc_table`)
and a plot (:func:`plot_qc`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from .._geometry import face_areas, map_distortion
from ..errors import InputError
from ..types import Mesh
from ._shrinkwrap import _orientation_measure
from ._target import _check_mesh, _mean_edge, _referenced, _Surface

__all__ = ["QC_THRESHOLDS", "transfer_qc", "predict_positions", "qc_in_words", "qc_table", "plot_qc"]

#: Default pass/fail thresholds of :func:`transfer_qc`. Distances are in units of the target's
#: mean edge length ``h`` unless given in µm by the caller (``max_mean_distance_um`` etc.).
QC_THRESHOLDS = {
    "max_mean_distance": 0.1,  # × h, transferred → target, mean
    "max_hausdorff": 1.0,  # × h, max over both directions
    "max_inverted": 0,  # triangles
    "max_conformal_p99": 10.0,  # σ1/σ2 of the reference → transferred map, 99th percentile
    "max_sliding": 1.0,  # × h, mean distance of the transferred vertices from their predicted place
    "max_distortion_change": 0.1,  # area-weighted mean |log K - log K_predicted| (K = σ1/σ2)
    "max_landmark_error": 2.0,  # × h, mean distance of the carried reference landmarks from the target's
}
_THRESHOLD_KEYS = set(QC_THRESHOLDS) | {"max_mean_distance_um", "max_hausdorff_um", "max_sliding_um",
                                        "max_landmark_error_um"}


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


def _thresholds(thresholds) -> dict:
    thr = dict(QC_THRESHOLDS)
    if thresholds is None:
        return thr
    if not isinstance(thresholds, dict):
        raise InputError(f"thresholds: expected a dict, got {type(thresholds).__name__}")
    for key, val in thresholds.items():
        if key not in _THRESHOLD_KEYS:
            raise InputError(f"thresholds: unknown key {key!r}; expected some of {sorted(_THRESHOLD_KEYS)}")
        try:
            ok = math.isfinite(float(val)) and float(val) >= 0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise InputError(f"thresholds[{key!r}]: expected a finite number >= 0, got {val!r}")
        thr[key] = float(val)
    return thr


def predict_positions(reference: Mesh, target: Mesh, *, landmarks=None, seed: int = 0) -> np.ndarray:
    """Where each reference vertex should land on the target by an affine alignment alone.

    The similarity pre-alignment (with ``landmarks`` if given) and the affine ICP of
    ``transfer_uv(method="affine")``, then each moved vertex projected onto the target
    (closest point). This is independent of how a transfer was made, so a transfer whose
    vertices lie on the target but far from these places has slid tangentially.

    Parameters
    ----------
    reference, target : Mesh
        µm (Z, Y, X).
    landmarks : (ref_points (K, 3), target_points (K, 3)), optional
        As in :func:`transfer_uv`.
    seed : int

    Returns
    -------
    (V, 3) float
        µm, on the target surface.
    """
    from ._affine import check_landmarks

    _check_mesh(reference, "reference")
    _check_mesh(target, "target")
    lm = check_landmarks(landmarks)
    tgt = _Surface(target.vertices, target.faces)
    return _predict(reference, tgt, lm, seed)


def _predict(reference, tgt, lm, seed=0):
    from ._api import _prealign_affine
    from ._rigid import _rigid_align

    rig = _rigid_align(reference, tgt, scale=True, seed=seed, landmarks=lm)
    aff = _prealign_affine(reference, tgt, rig, dict(landmarks=lm, landmark_weight=1.0, seed=seed, icp_samples=2000))
    return tgt.closest(aff["vertices"])[2]


def _carry_points(reference: Mesh, moved_vertices, points) -> np.ndarray:
    """Points near the reference surface, carried with it: the closest reference face and
    the barycentric coordinates there, applied to the moved vertices."""
    ref = _Surface(reference.vertices, reference.faces)
    _, I, C = ref.closest(points)
    B = ref.barycentric(C, I)
    return np.einsum("pk,pki->pi", B, np.asarray(moved_vertices, dtype=np.float64)[reference.faces[I]])


def _check_prediction(prediction, n_vertices):
    if prediction is None or (isinstance(prediction, str) and prediction == "affine"):
        return prediction
    if isinstance(prediction, str):
        raise InputError(f"prediction: expected 'affine', None or a (V, 3) array of positions, got {prediction!r}")
    try:
        p = np.asarray(prediction, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"prediction: expected a (V, 3) array of positions, got {type(prediction).__name__}") from None
    if p.shape != (n_vertices, 3):
        raise InputError(f"prediction: expected ({n_vertices}, 3) positions (one per reference vertex), got {p.shape}")
    if not np.isfinite(p).all():
        raise InputError("prediction: the positions contain NaN or infinite values")
    return p


def transfer_qc(
    transferred: Mesh,
    target: Mesh,
    reference: Mesh,
    *,
    thresholds: dict | None = None,
    prediction="affine",
    landmarks=None,
) -> dict:
    """Quality of a transfer: distances to the target, inversions, distortion, mirror flips,
    tangential sliding.

    Closest-point checks cannot see a map that slides *along* the target (every vertex on
    the surface, none inverted, the UV layout carried to the wrong place). Two figures do:
    ``sliding_mean`` compares each transferred vertex with where an affine alignment of the
    reference onto the target puts it (:func:`predict_positions`, or the caller's
    ``prediction``), and ``distortion_change`` compares the map's conformal distortion
    (:func:`~napari_tissue_cartography.mesh.map_distortion`) with that of the predicted map.
    With ``landmarks`` the reference landmarks carried by the transferred mesh are compared
    with the target's (``landmark_error_mean``).

    Parameters
    ----------
    transferred : Mesh
        The result of :func:`transfer_uv` (the reference's faces, on the target surface).
    target : Mesh
        The surface it should lie on.
    reference : Mesh
        The mesh it was transferred from (same faces), for the distortion statistics.
    thresholds : dict, optional
        Overrides of :data:`QC_THRESHOLDS`; ``max_mean_distance_um`` / ``max_hausdorff_um`` /
        ``max_sliding_um`` / ``max_landmark_error_um`` give those limits in µm instead of
        target edge lengths.
    prediction : "affine", None or (V, 3) array
        Where the transferred vertices are expected (µm): ``"affine"`` computes it
        (:func:`predict_positions`, with ``landmarks``); an array is used as given (projected
        onto the target); ``None`` skips the sliding figures (NaN, not assessed).
    landmarks : (ref_points (K, 3), target_points (K, 3)), optional
        Corresponding points, µm (Z, Y, X), as in :func:`transfer_uv`.

    Returns
    -------
    dict
        ``mean_distance``, ``max_distance`` (µm, transferred vertices → target surface),
        ``mean_distance_back``, ``max_distance_back`` (target vertices → transferred
        surface), ``hausdorff`` (max of both), ``edge_length`` (target mean, µm),
        ``inverted`` (faces whose normal opposes the target's normal under them, against
        the area-weighted majority: :func:`~napari_tissue_cartography.mesh.orientation_flips`),
        ``degenerate`` (faces of zero area), ``mirror`` (the best
        orthogonal map reference → transferred is a reflection), ``area_ratio_p01``,
        ``area_ratio_p99``, ``area_ratio_min``, ``area_log_std`` (per-face area ratio
        normalised by the total), ``conformal_mean``, ``conformal_p99``, ``conformal_max``
        (σ1/σ2 of the per-face linear map, 1 = angle preserving), ``angle_error_deg``
        (mean absolute change of the corner angles); ``sliding_mean``, ``sliding_p95`` (µm,
        transferred vertex → predicted place), ``distortion_change`` (area-weighted mean
        ``|log K - log K_pred|``), ``sliding_assessed``; ``landmark_error_mean``,
        ``landmark_error_max`` (µm; NaN without landmarks); ``ok`` and ``reason``.
    """
    _check_mesh(transferred, "transferred")
    _check_mesh(transferred, "transferred")
    _check_mesh(target, "target")
    _check_mesh(reference, "reference")
    if transferred.n_vertices != reference.n_vertices or not np.array_equal(transferred.faces, reference.faces):
        raise InputError(
            "transferred: expected the reference's faces and vertex count (a mesh made by transfer_uv), "
            f"got {transferred.n_vertices} vertices / {transferred.n_faces} faces for a reference with "
            f"{reference.n_vertices} / {reference.n_faces}"
        )
    thr = _thresholds(thresholds)
    from ._affine import check_landmarks, check_landmarks_near

    lm = check_landmarks(landmarks)
    check_landmarks_near(lm, reference.vertices[_referenced(reference.faces, reference.n_vertices)],
                         target.vertices[_referenced(target.faces, target.n_vertices)])
    prediction = _check_prediction(prediction, reference.n_vertices)
    tgt = _Surface(target.vertices, target.faces)
    x = transferred.vertices
    f = transferred.faces
    d2, I, _ = tgt.closest(x)
    # distances between the surfaces: loose vertices (in no face) are not part of either
    used = _referenced(f, len(x))
    d = np.sqrt(d2[used])
    back = _Surface(x, f)
    db = np.sqrt(back.closest(target.vertices[_referenced(target.faces, target.n_vertices)])[0])
    h = _mean_edge(target.vertices, target.faces)
    # the one definition of distortion and of an inverted face (the orientation measure: the
    # face normal against the target normal under it), as the transfer's own repair uses it
    dist = map_distortion(reference.vertices, f, x, signed=_orientation_measure(x, f, tgt, I))
    K, ratio = dist["conformal"], dist["area_ratio"]
    fin = np.isfinite(ratio) & (ratio > 0)
    ang = np.degrees(np.abs(_corner_angles(x, f) - _corner_angles(reference.vertices, f)))
    # mirror: the best orthogonal map between corresponding vertices is a reflection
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
        "inverted": int(dist["flipped"].sum()),
        "degenerate": int(dist["degenerate"].sum()),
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
    row.update(_sliding(reference, x, f, used, tgt, prediction, lm, K))
    row.update(_landmark_error(reference, x, lm))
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
    lim_s = thr.get("max_sliding_um", thr["max_sliding"] * h)
    if row["sliding_mean"] > lim_s:  # NaN (not assessed) never fails
        reasons.append(f"sliding: {row['sliding_mean']:.3g} µm from the affine prediction on average > {lim_s:.3g} µm")
    if row["distortion_change"] > thr["max_distortion_change"]:
        reasons.append(f"sliding: distortion change {row['distortion_change']:.3g} > {thr['max_distortion_change']:.3g}")
    lim_l = thr.get("max_landmark_error_um", thr["max_landmark_error"] * h)
    if row["landmark_error_mean"] > lim_l:
        reasons.append(f"landmarks missed by {row['landmark_error_mean']:.3g} µm on average > {lim_l:.3g} µm")
    row["ok"] = not reasons
    row["reason"] = "; ".join(reasons)
    return row


def _sliding(reference, x, f, used, tgt, prediction, lm, K) -> dict:
    """The sliding figures of :func:`transfer_qc` (NaN and ``sliding_assessed=False`` when
    there is no prediction or it could not be computed)."""
    from ..errors import EXPECTED_ERRORS

    nan = float("nan")
    out = dict(sliding_mean=nan, sliding_p95=nan, distortion_change=nan, sliding_assessed=False)
    if prediction is None:
        return out
    try:
        if isinstance(prediction, str):
            p = _predict(reference, tgt, lm)
        else:
            p = tgt.closest(prediction)[2]
    except EXPECTED_ERRORS:  # an alignment that fails is no verdict on the transfer
        return out
    e = np.linalg.norm(x[used] - p[used], axis=1)
    Kp = map_distortion(reference.vertices, f, p)["conformal"]
    a = face_areas(reference.vertices, f)
    ok = np.isfinite(K) & np.isfinite(Kp) & (a > 0)
    dc = float((a[ok] * np.abs(np.log(K[ok]) - np.log(Kp[ok]))).sum() / a[ok].sum()) if ok.any() else nan
    return dict(sliding_mean=float(e.mean()), sliding_p95=float(np.percentile(e, 95)), distortion_change=dc,
                sliding_assessed=True)


def _landmark_error(reference, x, lm) -> dict:
    if lm is None:
        return dict(landmark_error_mean=float("nan"), landmark_error_max=float("nan"))
    e = np.linalg.norm(_carry_points(reference, x, lm[0]) - lm[1], axis=1)
    return dict(landmark_error_mean=float(e.mean()), landmark_error_max=float(e.max()))


def qc_in_words(row: dict, name: str | None = None) -> str:
    """One line on a QC row for people: the verdict, the distance to the target, flipped
    triangles, sliding (and the landmarks when there are some), in µm.

    >>> qc_in_words({"ok": True, "mean_distance": 0.01, "hausdorff": 0.5, "inverted": 0,
    ...              "sliding_mean": 0.2, "edge_length": 1.9}, "frame 1")
    'frame 1: OK: on the target (mean 0.01 µm, max 0.50 µm); 0 flipped triangles; no sliding (0.20 µm from the affine prediction, edge 1.90 µm)'
    """
    def num(key):
        try:
            v = float(row.get(key, float("nan")))
        except (TypeError, ValueError):
            return float("nan")
        return v

    head = f"{name}: " if name else ""
    if "mean_distance" not in row:  # the transfer itself failed
        return f"{head}FAILED: {row.get('reason', 'no result')}"
    parts = [f"on the target (mean {num('mean_distance'):.2f} µm, max {num('hausdorff'):.2f} µm)",
             f"{int(row.get('inverted', 0))} flipped triangle{'s' if int(row.get('inverted', 0)) != 1 else ''}"]
    s, h = num("sliding_mean"), num("edge_length")
    if math.isfinite(s):
        slid = "reason" in row and "sliding" in str(row.get("reason"))
        parts.append(f"{'SLIDING' if slid else 'no sliding'} ({s:.2f} µm from the affine prediction, edge {h:.2f} µm)")
    else:
        parts.append("sliding not assessed")
    le = num("landmark_error_mean")
    if math.isfinite(le):
        parts.append(f"landmarks within {le:.2f} µm")
    verdict = "OK" if row.get("ok") else f"FAILED ({row.get('reason')})"
    return f"{head}{verdict}: " + "; ".join(parts)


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
    "degenerate",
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
    "sliding_mean",
    "sliding_p95",
    "distortion_change",
    "landmark_error_mean",
    "landmark_error_max",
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

    if isinstance(rows, pd.DataFrame):
        rows = rows.to_dict("records")
    try:
        rows = list(rows)
    except TypeError:
        raise InputError(f"rows: expected a sequence of dicts (one QC row per frame), got {type(rows).__name__}") from None
    bad = next((i for i, r in enumerate(rows) if not isinstance(r, dict)), None)
    if bad is not None:
        raise InputError(f"rows: expected a sequence of dicts (one QC row per frame); row {bad} is a {type(rows[bad]).__name__}")
    df = pd.DataFrame(rows)
    cols = [c for c in _QC_COLUMNS if c in df.columns] + [c for c in df.columns if c not in _QC_COLUMNS]
    df = df[cols]
    if "frame" in df.columns and len(df):
        df = df.sort_values("frame", kind="stable").reset_index(drop=True)
    return df



_PLOT_SUFFIXES = (".svg", ".png", ".pdf")


def plot_qc(table, path, overwrite: bool = False) -> Path:
    """Plot a QC table (distances, inverted triangles, distortion per frame) to a file.

    Three panels over the frame number; failing frames are shaded red. Drawn with matplotlib
    (the Agg backend: no display needed); the format follows the file suffix. In an SVG file
    each curve is a group with id ``qc-line-<panel>-<series>`` and each shaded failing frame
    one with id ``qc-fail-<panel>-<frame>``, so the figure can be checked or restyled.

    Parameters
    ----------
    table : pandas.DataFrame or sequence of dict
        From :func:`qc_table` / :func:`propagate_uv`.
    path : str or Path
        Output file: ``.svg``, ``.png`` or ``.pdf``.
    overwrite : bool, default False
        Replace an existing file (otherwise :class:`~napari_tissue_cartography.OutputExistsError`).
        The figure is drawn into a temporary file beside ``path`` and moved into place.

    Returns
    -------
    Path

    Raises
    ------
    InputError
        An unknown suffix, a missing folder, a table without rows (nothing to plot).
    OutputExistsError
        ``path`` exists and ``overwrite`` is False.
    """
    from ..io._files import _check_output_path

    path = _check_output_path(path, overwrite)
    suffix = path.suffix.lower()
    if suffix not in _PLOT_SUFFIXES:
        raise InputError(f"path: expected a file ending in one of {_PLOT_SUFFIXES}, got {path.name!r}")
    df = table if hasattr(table, "columns") else qc_table(table)
    if len(df) == 0:
        raise InputError("table: the QC table has no rows; there is nothing to plot")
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
    # matplotlib is imported here: the package import stays cheap, and the figure is drawn
    # off-screen (a Figure with its own Agg canvas never touches pyplot's global backend)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 7))
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for p, (ax, (title, ylab, series)) in enumerate(zip(axes, panels)):
        for t, fail in zip(frames, fails):
            if fail:
                ax.axvspan(t - 0.4, t + 0.4, color="#f4b6b6", alpha=0.7, gid=f"qc-fail-{p}-{t}")
        for name, v, color in series:
            ax.plot(frames, v, "o-", color=color, label=name, ms=3, gid=f"qc-line-{p}-{name.replace(' ', '_')}")
        ax.set_title(title, fontsize=10)
        ax.set_ylabel(ylab)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("frame")
    fig.tight_layout()
    import io

    from ..io._files import _atomic_write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format=suffix[1:])
    _atomic_write_bytes(path, [buf.getvalue()], overwrite)
    return path
