"""Save and load a pixel classifier as plain arrays: an ``.npz`` read with ``allow_pickle=False``.

The file holds the forest's node arrays (children, feature, threshold, class fractions) and a
JSON header (format name and version, feature scales and groups, classes, training record).
Loading parses numbers and text only: nothing in the file is executed, so a classifier from
an untrusted source is safe to open. The arrays are checked (indices in range, every child
after its parent so that each tree walk ends) before the compiled traversal reads them.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from ..errors import InputError, InputFileNotFoundError, OutputExistsError
from . import _features as ft
from ._forest import PixelClassifier

__all__ = ["save_pixel_classifier", "load_pixel_classifier", "FORMAT", "VERSION"]

FORMAT = "napari-tissue-cartography pixel classifier"
VERSION = 1
_ARRAYS = ("roots", "left", "right", "feature", "threshold", "value")


def save_pixel_classifier(classifier: PixelClassifier, path, *, overwrite: bool = True) -> Path:
    """Write ``classifier`` to ``path`` (``.npz`` is appended when missing); returns the path."""
    if not isinstance(classifier, PixelClassifier):
        raise InputError(f"classifier: expected a PixelClassifier, got {type(classifier).__name__}")
    p = Path(path)
    if p.suffix != ".npz":
        p = p.with_name(p.name + ".npz")
    if p.exists() and not overwrite:
        raise OutputExistsError(f"{p}: exists (pass overwrite=True)", p)
    header = {
        "format": FORMAT,
        "version": VERSION,
        "n_classes": classifier.n_classes,
        "classes": [int(c) for c in classifier.classes],
        "n_channels": classifier.n_channels,
        "sigmas_um": list(classifier.sigmas_um),
        "groups": list(classifier.groups),
        "truncate": ft.TRUNCATE,
        "info": classifier.info,
    }
    arrays = {
        "roots": classifier.roots.astype(np.int64),
        "left": classifier.left.astype(np.int32 if len(classifier.left) < 2**31 else np.int64),
        "right": classifier.right.astype(np.int32 if len(classifier.right) < 2**31 else np.int64),
        "feature": classifier.feature.astype(np.int32),
        "threshold": classifier.threshold.astype(np.float64),
        "value": classifier.value.astype(np.float64),
    }
    tmp = p.with_name(p.name + ".part")
    with open(tmp, "wb") as f:
        np.savez_compressed(f, header=np.array(json.dumps(header)), **arrays)
    tmp.replace(p)
    return p


def _bad(path, what):
    return InputError(f"{path}: not a pixel classifier file ({what})")


def load_pixel_classifier(path) -> PixelClassifier:
    """Read a classifier written by :meth:`PixelClassifier.save`.

    Raises
    ------
    InputFileNotFoundError
        No such file.
    InputError
        The file is not a classifier of this format (named, with what is wrong).
    """
    p = Path(path)
    if not p.exists():
        raise InputFileNotFoundError(f"{p}: no such file", p)
    if not p.is_file():
        raise InputError(f"{p}: not a file")
    try:
        z = np.load(p, allow_pickle=False)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
        # np.load refuses pickled content (allow_pickle=False) and unknown bytes with a ValueError
        raise _bad(p, f"unreadable as an .npz of plain arrays: {e}") from None
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise _bad(p, "a single .npy array, not an .npz archive")
    try:
        missing = [k for k in ("header",) + _ARRAYS if k not in z.files]
        if missing:
            raise _bad(p, f"missing {', '.join(missing)}")
        header = z["header"]
        arrs = {k: z[k] for k in _ARRAYS}
    except InputError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as e:
        # an object array inside is refused here (allow_pickle=False)
        raise _bad(p, f"unreadable as an .npz of plain arrays: {e}") from None
    finally:
        z.close()
    if header.dtype.kind != "U" or header.ndim != 0:
        raise _bad(p, "header is not text")
    try:
        h = json.loads(str(header))
    except json.JSONDecodeError as e:
        raise _bad(p, f"header is not JSON: {e}") from None
    if not isinstance(h, dict) or h.get("format") != FORMAT:
        raise _bad(p, "no format tag")
    if h.get("version") != VERSION:
        raise _bad(p, f"format version {h.get('version')!r}, this library reads {VERSION}")
    try:
        groups = tuple(str(g) for g in h["groups"])
        sig = tuple(float(s) for s in h["sigmas_um"])
        n_classes = int(h["n_classes"])
        classes = np.asarray(h["classes"], dtype=np.int64)
        C = int(h["n_channels"])
        info = h.get("info", {})
    except (KeyError, TypeError, ValueError) as e:
        raise _bad(p, f"header field {e}") from None
    if not groups or any(g not in ft.GROUPS for g in groups):
        raise _bad(p, f"unknown feature groups {groups}")
    if not sig or not all(np.isfinite(s) and s > 0 for s in sig) or list(sig) != sorted(sig):
        raise _bad(p, f"sigmas_um {sig}")
    if C < 1 or n_classes < 2 or classes.ndim != 1 or len(classes) < 2 or classes.min() < 1 or classes.max() > n_classes:
        raise _bad(p, "classes / channels")
    if float(h.get("truncate", ft.TRUNCATE)) != ft.TRUNCATE:
        raise _bad(p, f"features truncated at {h.get('truncate')} σ, this library computes {ft.TRUNCATE}")
    _check_forest(p, arrs, ft.n_features(C, len(sig), groups), len(classes))
    return PixelClassifier(n_classes=n_classes, classes=classes, n_channels=C, sigmas_um=sig, groups=groups,
                           info=info if isinstance(info, dict) else {}, **arrs)


def _check_forest(p, a, n_feat, n_cls):
    for k in ("roots", "left", "right", "feature"):
        if a[k].dtype.kind not in "iu" or a[k].ndim != 1:
            raise _bad(p, f"{k} is not a 1D integer array")
    for k in ("threshold", "value"):
        if a[k].dtype.kind != "f":
            raise _bad(p, f"{k} is not a float array")
    n = len(a["left"])
    if not (len(a["right"]) == len(a["feature"]) == len(a["threshold"]) == n) or a["value"].shape != (n, n_cls):
        raise _bad(p, "node arrays of different lengths")
    roots = a["roots"].astype(np.int64)
    if len(roots) == 0 or roots[0] != 0 or np.any(np.diff(roots) <= 0) or roots[-1] >= n:
        raise _bad(p, "tree roots")
    left, right = a["left"].astype(np.int64), a["right"].astype(np.int64)
    # the end of each node's tree: children must lie after their node and inside its tree
    end = np.repeat(np.append(roots[1:], n), np.diff(np.append(roots, n)))
    idx = np.arange(n)
    internal = left >= 0
    if np.any((left >= 0) != (right >= 0)) or np.any(left < -1) or np.any(right < -1):
        raise _bad(p, "children")
    if np.any(internal & ((left <= idx) | (left >= end) | (right <= idx) | (right >= end))):
        raise _bad(p, "a child index outside its tree or before its parent")
    f = a["feature"].astype(np.int64)
    if np.any(internal & ((f < 0) | (f >= n_feat))):
        raise _bad(p, f"a feature index outside [0, {n_feat})")
    if not np.all(np.isfinite(a["threshold"][internal])):
        raise _bad(p, "non-finite threshold")
    v = a["value"]
    if not np.all(np.isfinite(v)) or np.any(v < 0) or np.any(v > 1 + 1e-9):
        raise _bad(p, "class fractions outside [0, 1]")
