"""The steps of the Segment (pixel classifier) widget, as generators over plain package types.

As in :mod:`._steps`: each step takes keyword parameters, yields short progress messages (a
worker cancels at the next one) and returns its result; none touches a viewer. The features
of the chosen volume are computed once (:func:`features_step`) and reused by training,
the live preview and prediction (see :mod:`napari_tissue_cartography.classifier._cache`).

Labels follow the widget's convention: label 1 = the surface / foreground whose
probability is meshed, label 2 = background, 3.. = more classes.
"""

from __future__ import annotations

import numpy as np

from ..classifier import PixelClassifier, PixelFeatures
from ..classifier._cache import iter_pixel_features, table_fits
from ..classifier._forest import iter_predict, train_pixel_classifier
from ..errors import InputError
from ..types import Volume
from ._layers import AXES_KEY, TIME_AXES

__all__ = ["FOREGROUND", "features_step", "train_step", "predict_step", "preview_slice",
           "classifier_quality_text", "classifier_quality_warnings", "scribble_counts",
           "features_and_train_step"]

#: the label whose probability is meshed
FOREGROUND = 1


def _warn(msg: str) -> None:
    import warnings

    from ..errors import InputWarning

    warnings.warn(msg, InputWarning, stacklevel=3)


def _messages(gen):
    """Relay a library generator's ``(done, total, message)`` as progress messages; return its value."""
    while True:
        try:
            done, total, msg = next(gen)
        except StopIteration as stop:
            return stop.value
        yield f"{msg} ({done}/{total})" if total else msg


def features_step(volume: Volume, *, sigmas_um=None, groups=None):
    """The features of every voxel of ``volume`` (:class:`PixelFeatures`), once (scales in µm
    and feature groups as :func:`~napari_tissue_cartography.compute_pixel_features`)."""
    if not isinstance(volume, Volume):
        raise InputError(f"volume: expected a Volume, got {type(volume).__name__}")
    yield f"features of {tuple(volume.data.shape[1:])} voxels"
    return (yield from _messages(iter_pixel_features(volume, sigmas_um=sigmas_um, features=groups)))


def scribble_counts(scribbles) -> dict[int, int]:
    """Scribbled voxels per label (label 0 = unlabeled left out)."""
    lab = np.asarray(scribbles)
    if lab.dtype.kind not in "iu":
        raise InputError(f"scribbles: expected an integer Labels layer, got dtype {lab.dtype}")
    k, n = np.unique(lab[lab > 0], return_counts=True)
    return {int(a): int(b) for a, b in zip(k, n)}


def train_step(features: PixelFeatures, scribbles, *, n_estimators: int = 100):
    """A classifier trained on the scribbled voxels' rows of ``features``."""
    if not isinstance(features, PixelFeatures):
        raise InputError(f"features: expected PixelFeatures, got {type(features).__name__}")
    counts = scribble_counts(scribbles)
    if FOREGROUND not in counts:
        raise InputError(f"scribbles: no voxel has label {FOREGROUND} (the surface / foreground); paint some")
    yield f"fitting {n_estimators} trees on {sum(counts.values())} scribbled voxels"
    return train_pixel_classifier(features, scribbles, n_estimators=n_estimators)


def features_and_train_step(volume: Volume | None, scribbles, *, features: PixelFeatures | None = None,
                            n_estimators: int = 100):
    """``(features, classifier)``: the features of ``volume`` unless given (computed once),
    then a classifier trained on the scribbled rows. When the feature table does not fit in
    memory: ``(None, classifier)`` trained block by block (a warning says so)."""
    if features is None:
        zyx = tuple(volume.data.shape[1:]) if volume is not None else None
        if zyx is not None and tuple(np.shape(scribbles)) != zyx:
            raise InputError(f"scribbles: shape {tuple(np.shape(scribbles))} is not the volume's {zyx}")
        counts = scribble_counts(scribbles)  # bad labels before the long feature computation
        if not table_fits(volume):
            _warn("the features of every voxel do not fit in memory: training and prediction compute them "
                  "block by block each time (slower), and there is no live preview")
            if FOREGROUND not in counts:
                raise InputError(f"scribbles: no voxel has label {FOREGROUND} (the surface / foreground); paint some")
            yield "training block by block"
            return None, train_pixel_classifier(volume, scribbles, n_estimators=n_estimators)
        features = yield from features_step(volume)
    clf = yield from train_step(features, scribbles, n_estimators=n_estimators)
    return features, clf


def classifier_quality_text(classifier: PixelClassifier) -> str:
    """Training quality in words: scribbles per class, out-of-bag accuracy."""
    info = classifier.info
    counts = info.get("n_scribbled", {})
    parts = ["scribbled voxels: " + ", ".join(f"label {k}: {v}" for k, v in counts.items())]
    oob = info.get("oob_accuracy")
    if oob is not None:
        parts.append(f"out-of-bag accuracy {100 * oob:.1f} % (voxels each tree did not see: "
                     "an estimate of accuracy near the strokes)")
    parts.append(f"{classifier.n_trees} trees, {classifier.n_features} features at σ "
                 + ", ".join(f"{s:.3g}" for s in classifier.sigmas_um) + " µm")
    return "\n".join(parts)


def classifier_quality_warnings(classifier: PixelClassifier) -> list[str]:
    out = []
    counts = classifier.info.get("n_scribbled", {})
    small = [k for k, v in counts.items() if v < 50]
    if small:
        out.append(f"few scribbles for label(s) {', '.join(small)} (under 50 voxels): paint longer strokes")
    oob = classifier.info.get("oob_accuracy")
    if oob is not None and oob < 0.9:
        out.append(f"out-of-bag accuracy only {100 * oob:.0f} %: the classes look alike in these features; "
                   "add strokes where the preview is wrong")
    return out


def preview_slice(classifier: PixelClassifier, features: PixelFeatures, axis: int, index: int) -> np.ndarray:
    """The foreground probability on one slice (2D, the other two axes), the forest alone."""
    region = [slice(None)] * 3
    region[axis] = int(index)
    gen = iter_predict(classifier, features, region=tuple(region))
    while True:
        try:
            next(gen)
        except StopIteration as stop:
            p = stop.value
            break
    return np.squeeze(p[FOREGROUND - 1], axis=axis)


def predict_step(classifier: PixelClassifier, *, features: PixelFeatures | Volume | None = None, frames=None,
                 frame: int | None = None, spacing=None, name: str = "probability", history=None):
    """The foreground probability as an Image layer tuple: of the volume of ``features`` (a
    :class:`PixelFeatures`, or a Volume: block by block), or of every frame of ``frames``
    (T, Z, Y, X) — cached features serve frame ``frame``.

    Returns ``[(data, kwargs, "image")]``: (Z, Y, X) or (T, Z, Y, X) float32 in [0, 1]; mesh it
    with "Segment and mesh" at threshold 0.5.
    """
    if not isinstance(classifier, PixelClassifier):
        raise InputError(f"classifier: expected a PixelClassifier (train or load one first), got {type(classifier).__name__}")
    if features is None and frames is None:
        raise InputError("features: nothing to predict (no volume)")
    if frames is None:
        yield "predicting"
        p = yield from _messages(iter_predict(classifier, features))
        data = p[FOREGROUND - 1]
        sp = features.spacing
        meta = {}
    else:
        T = int(frames.shape[0])
        sp = np.asarray(spacing if spacing is not None else features.spacing, dtype=np.float64)
        data = np.empty(tuple(frames.shape[:1]) + tuple(frames.shape[-3:]), np.float32)
        for t in range(T):
            yield f"frame {t + 1}/{T}"
            if isinstance(features, PixelFeatures) and t == frame and features.shape == data.shape[1:]:
                src = features
            else:
                f = np.asarray(frames[t], dtype=np.float32)
                src = Volume(f[None] if f.ndim == 3 else f, sp)
            p = yield from _messages(iter_predict(classifier, src))
            data[t] = p[FOREGROUND - 1]
        meta = {AXES_KEY: TIME_AXES}
    sp = tuple(float(s) for s in sp)
    kw = dict(
        name=name, scale=sp if data.ndim == 3 else (1.0,) + sp, colormap="inferno", contrast_limits=(0.0, 1.0),
        blending="additive",
        metadata={"ntc_spacing": sp, "ntc_probability_of_label": FOREGROUND,
                  "ntc_history": list(history or []) + [{"step": "pixel classifier", "n_trees": classifier.n_trees,
                                                         "sigmas_um": list(classifier.sigmas_um)}], **meta},
    )
    return [(data, kw, "image")]
