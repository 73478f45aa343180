"""A random-forest pixel classifier: train on scribbles, predict probabilities block by block.

Training uses scikit-learn's :class:`~sklearn.ensemble.RandomForestClassifier` on the features
(:mod:`._features`) of the scribbled voxels. The fitted forest is then kept as plain arrays
(per node: children, feature, threshold, class fractions) and evaluated by a compiled tree
traversal: the same code predicts for a freshly trained classifier and for one loaded from a
file, and loading builds no scikit-learn object (nothing in the file is executed).
"""

from __future__ import annotations

import logging

import numpy as np
from numba import njit, prange

from .._validate import as_spacing, available_bytes, check_alloc, check_finite, count, positive_real, volume_array
from ..errors import Cancelled, InputError
from . import _features as ft

__all__ = ["PixelClassifier", "train_pixel_classifier", "predict_probabilities", "iter_predict", "iter_blocks"]

log = logging.getLogger(__name__)

# the feature matrix of one block may use this many bytes (the block grid follows from it)
_BLOCK_BYTES = 512 * 2**20


class PixelClassifier:
    """A trained pixel classifier: the features it reads and its forest as plain arrays.

    Made by :func:`train_pixel_classifier` or :func:`load_pixel_classifier`; applied by
    :func:`predict_probabilities`. ``n_classes`` (K) is the largest scribble label; a label
    between 1 and K with no scribble gets probability 0 everywhere.

    Attributes
    ----------
    n_classes : int
    classes : (K',) int
        The scribble labels it was trained on (1..K, those present).
    n_channels : int
        Channels the volume must have.
    sigmas_um : tuple of float
        Feature scales, µm.
    groups : tuple of str
        Feature groups (see :mod:`napari_tissue_cartography.classifier._features`).
    feature_names : list of str
    info : dict
        Training record (voxels per class, spacing, forest options, out-of-bag score).
    """

    def __init__(self, *, n_classes, classes, n_channels, sigmas_um, groups, roots, left, right,
                 feature, threshold, value, info=None):
        self.n_classes = int(n_classes)
        self.classes = np.asarray(classes, dtype=np.int64)
        self.n_channels = int(n_channels)
        self.sigmas_um = tuple(float(s) for s in sigmas_um)
        self.groups = tuple(str(g) for g in groups)
        self.roots = np.ascontiguousarray(roots, dtype=np.int64)
        self.left = np.ascontiguousarray(left, dtype=np.int64)
        self.right = np.ascontiguousarray(right, dtype=np.int64)
        self.feature = np.ascontiguousarray(feature, dtype=np.int64)
        self.threshold = np.ascontiguousarray(threshold, dtype=np.float64)
        self.value = np.ascontiguousarray(value, dtype=np.float64)
        self.info = dict(info or {})

    @property
    def n_features(self) -> int:
        return ft.n_features(self.n_channels, len(self.sigmas_um), self.groups)

    @property
    def feature_names(self) -> list[str]:
        return ft.feature_names(self.n_channels, self.sigmas_um, self.groups)

    @property
    def n_trees(self) -> int:
        return len(self.roots)

    def halo(self, spacing) -> np.ndarray:
        """(3,) voxels of context a block needs on a grid of this spacing."""
        return ft.halo(self.sigmas_um, spacing, self.groups)

    def predict_features(self, X) -> np.ndarray:
        """(N, K) float32 class probabilities of feature rows ``X`` (N, F)."""
        X = np.ascontiguousarray(X, dtype=np.float32)
        if X.ndim != 2 or X.shape[1] != self.n_features:
            raise InputError(f"X: expected shape (N, {self.n_features}), got {X.shape}")
        acc = np.zeros((X.shape[0], self.value.shape[1]), np.float64)
        _forest_sum(X, self.roots, self.left, self.right, self.feature, self.threshold, self.value, acc)
        acc /= len(self.roots)
        out = np.zeros((X.shape[0], self.n_classes), np.float32)
        out[:, self.classes - 1] = acc
        return out

    def save(self, path, *, overwrite: bool = True):
        """Write to an ``.npz`` of plain arrays and JSON (see :func:`load_pixel_classifier`)."""
        from ._io import save_pixel_classifier

        return save_pixel_classifier(self, path, overwrite=overwrite)

    def __repr__(self) -> str:
        return (f"PixelClassifier(n_classes={self.n_classes}, n_channels={self.n_channels}, "
                f"sigmas_um={self.sigmas_um}, n_features={self.n_features}, n_trees={self.n_trees}, "
                f"n_nodes={len(self.left)})")


@njit(cache=True, parallel=True)
def _forest_sum(X, roots, left, right, feature, threshold, value, acc):
    """acc[i] += class fractions of the leaf each tree sends row i to (scikit-learn's rule:
    go left when ``x[feature] <= threshold``, float32 feature compared in float64)."""
    n = X.shape[0]
    K = value.shape[1]
    for i in prange(n):
        for t in range(roots.shape[0]):
            node = roots[t]
            while left[node] >= 0:
                if np.float64(X[i, feature[node]]) <= threshold[node]:
                    node = left[node]
                else:
                    node = right[node]
            for k in range(K):
                acc[i, k] += value[node, k]


# ---------------------------------------------------------------- inputs


def _volume_and_spacing(volume, spacing, name="volume"):
    """(C, Z, Y, X) array-like (not loaded) and (3,) spacing from a Volume or an array."""
    if hasattr(volume, "channel") and hasattr(volume, "spacing") and hasattr(volume, "data"):
        data = volume.data
        sp = volume.spacing if spacing is None else as_spacing(spacing)
    else:
        data = volume if hasattr(volume, "ndim") and hasattr(volume, "shape") else np.asarray(volume)
        if data.ndim == 3:
            data = data[None]
        if data.ndim != 4:
            raise InputError(f"{name}: expected a (Z, Y, X) or (C, Z, Y, X) array, got shape {tuple(data.shape)}")
        sp = as_spacing((1.0, 1.0, 1.0) if spacing is None else spacing)
    volume_array(data, name)
    return data, sp


def _block_shape(shape, n_feat, halo, block_shape, name="block_shape"):
    """Core block shape: as given, or the largest blocks (splitting the longest axis first) whose
    feature matrix fits in ``_BLOCK_BYTES`` (and a quarter of the memory available)."""
    if block_shape is not None:
        try:
            bs = [count(b, name, 1) for b in block_shape]
        except TypeError:
            raise InputError(f"{name}: expected 3 positive integers (Z, Y, X), got {block_shape!r}") from None
        if len(bs) != 3:
            raise InputError(f"{name}: expected 3 positive integers (Z, Y, X), got {block_shape!r}")
        return tuple(min(b, s) for b, s in zip(bs, shape))
    budget = min(_BLOCK_BYTES, available_bytes() // 4)
    bs = list(shape)
    while np.prod(bs) * n_feat * 4 > budget and max(bs) > 8:
        a = int(np.argmax(bs))
        bs[a] = (bs[a] + 1) // 2
    return tuple(bs)


def iter_blocks(region, block_shape, shape, halo):
    """Yield ``(core, read, inner)`` per block: the core's slices in the volume, the slices to read
    (core plus halo, clipped to the volume) and the core's slices within what is read."""
    starts = [range(r.start, r.stop, b) for r, b in zip(region, block_shape)]
    for z0 in starts[0]:
        for y0 in starts[1]:
            for x0 in starts[2]:
                lo = (z0, y0, x0)
                core, read, inner = [], [], []
                for a in range(3):
                    hi = min(lo[a] + block_shape[a], region[a].stop)
                    r0 = max(lo[a] - int(halo[a]), 0)
                    r1 = min(hi + int(halo[a]), shape[a])
                    core.append(slice(lo[a], hi))
                    read.append(slice(r0, r1))
                    inner.append(slice(lo[a] - r0, hi - r0))
                yield tuple(core), tuple(read), tuple(inner)


def _read_block(data, read, name="volume"):
    ext = np.asarray(data[(slice(None),) + tuple(read)])
    if ext.dtype.kind == "f":
        check_finite(ext, name)
    return ext.astype(np.float32, copy=False)


def _cancelled(cancel) -> bool:
    if cancel is None:
        return False
    if hasattr(cancel, "is_set"):
        return bool(cancel.is_set())
    return bool(cancel())


def _check_callable(f, name):
    if f is not None and not callable(f):
        raise InputError(f"{name}: expected a callable (or None), got {f!r}")


def _check_cancel(cancel):
    if cancel is not None and not (hasattr(cancel, "is_set") or callable(cancel)):
        raise InputError(f"cancel: expected a threading.Event or a callable (or None), got {cancel!r}")


def _as_sigmas(sigmas_um, spacing, shape=None):
    """The scales (µm), sorted; with the volume's (Z, Y, X) ``shape``, none wider than the
    volume (a Gaussian of σ 10^6 voxels has a kernel of 8·10^6 taps: a hang, not a feature)."""
    if sigmas_um is None:
        base = float(np.min(spacing))
        return tuple(base * f for f in (1.0, 2.0, 4.0, 8.0))
    if np.ndim(sigmas_um) == 0:
        sigmas_um = (sigmas_um,)
    try:
        vals = [positive_real(s, "sigmas_um", " µm") for s in sigmas_um]
    except TypeError:
        raise InputError(f"sigmas_um: expected positive µm values, got {sigmas_um!r}") from None
    if not vals:
        raise InputError("sigmas_um: expected at least one scale (µm)")
    if shape is not None:
        extent = float(np.max(np.asarray(shape, dtype=np.float64) * np.asarray(spacing, dtype=np.float64)))
        if max(vals) > extent:
            raise InputError(f"sigmas_um: {max(vals):g} µm is wider than the volume ({extent:g} µm along its longest "
                             "axis); expected scales of the structures to tell apart, up to the volume's size")
    return tuple(sorted(set(vals)))


def _as_groups(features):
    if features is None:
        return ft.GROUPS
    if isinstance(features, str):
        features = (features,)
    groups = tuple(str(g) for g in features)
    bad = [g for g in groups if g not in ft.GROUPS]
    if bad or not groups:
        raise InputError(f"features: expected a non-empty subset of {ft.GROUPS}, got {features!r}")
    return tuple(g for g in ft.GROUPS if g in groups)


def _as_scribbles(scribbles, shape):
    lab = np.asarray(scribbles)
    if lab.shape != tuple(shape):
        raise InputError(f"scribbles: expected shape {tuple(shape)} (the volume's Z, Y, X), got {lab.shape}")
    if lab.dtype.kind == "b":
        raise InputError("scribbles: expected integer labels (0 = unlabeled, 1..K = classes), got a bool mask")
    if lab.dtype.kind not in "iu":
        if lab.dtype.kind != "f" or not np.all(np.isfinite(lab)) or not np.all(lab == np.round(lab)):
            raise InputError(f"scribbles: expected integer labels (0 = unlabeled, 1..K = classes), got dtype {lab.dtype}")
        lab = lab.astype(np.int64)
    if lab.size and lab.min() < 0:
        raise InputError(f"scribbles: labels must be >= 0 (0 = unlabeled), found {int(lab.min())}")
    return lab


# ---------------------------------------------------------------- training


def train_pixel_classifier(volume, scribbles, *, sigmas_um=None, features=None, spacing=None,
                           n_estimators: int = 100, max_depth: int | None = None,
                           max_samples_per_class: int = 100_000, class_weight="balanced",
                           random_state: int = 0, n_jobs: int = -1, block_shape=None,
                           progress=None, cancel=None) -> PixelClassifier:
    """Train a random-forest pixel classifier on scribbles.

    Parameters
    ----------
    volume : Volume, (Z, Y, X) / (C, Z, Y, X) array, or PixelFeatures
        All channels are used. numpy, dask, h5py and memory-mapped arrays are read block by
        block (only the blocks around scribbles). Precomputed features
        (:func:`compute_pixel_features`) are read at the scribbled voxels only: retraining after
        more strokes takes the fitting time alone.
    scribbles : (Z, Y, X) int
        Labels on the volume's grid: 0 = unlabeled, 1..K = classes (a napari Labels layer).
        At least two classes must be scribbled.
    sigmas_um : sequence of float, optional
        Feature scales in µm (converted per axis with the spacing). Default: 1, 2, 4 and 8 times
        the finest voxel size.
    features : sequence of str, optional
        Feature groups, default all: ``intensity``, ``gaussian``, ``gradient``, ``dog``,
        ``hessian``, ``structure`` (see :mod:`napari_tissue_cartography.classifier._features`).
    spacing : (3,) float, optional
        µm per voxel (Z, Y, X); overrides the Volume's (default 1 for an array).
    n_estimators, max_depth, class_weight, random_state, n_jobs
        scikit-learn's RandomForestClassifier options. ``class_weight="balanced"`` weighs each
        class by the inverse of its scribble count (a big background stroke does not drown a
        thin foreground one).
    max_samples_per_class : int
        At most this many scribbled voxels per class are used (a random subset; training time
        grows with it).
    block_shape : (3,) int, optional
        Core block shape for the features (default: from memory).
    progress : callable, optional
        ``progress(done, total, message)`` per block of features and before fitting.
    cancel : threading.Event or callable, optional
        Checked before each block; set → :class:`~napari_tissue_cartography.errors.Cancelled`.

    Returns
    -------
    PixelClassifier

    Raises
    ------
    InputError
        Scribbles of another shape, not integer labels, fewer than two scribbled classes; a
        NaN or infinite value in the volume; bad options.
    """
    from ._cache import PixelFeatures

    cached = isinstance(volume, PixelFeatures)
    if cached:
        data, sp, shape = None, volume.spacing, volume.shape
        if spacing is not None and not np.allclose(as_spacing(spacing), sp):
            raise InputError(f"spacing: the features were computed at {tuple(sp)} µm, not {tuple(spacing)}")
        sig = volume.sigmas_um if sigmas_um is None else _as_sigmas(sigmas_um, sp)
        groups = volume.groups if features is None else _as_groups(features)
        if (sig, groups) != (volume.sigmas_um, volume.groups):
            raise InputError("sigmas_um / features: differ from those of the precomputed features "
                             f"(σ {volume.sigmas_um} µm, {volume.groups}); leave them unset")
    else:
        data, sp = _volume_and_spacing(volume, spacing)
        shape = tuple(int(s) for s in data.shape[1:])
        sig = _as_sigmas(sigmas_um, sp, shape)
        groups = _as_groups(features)
    lab = _as_scribbles(scribbles, shape)
    n_est = count(n_estimators, "n_estimators", 1)
    depth = None if max_depth is None else count(max_depth, "max_depth", 1)
    cap = count(max_samples_per_class, "max_samples_per_class", 1)
    count(random_state, "random_state", 0)
    _check_callable(progress, "progress")
    _check_cancel(cancel)
    classes, counts = np.unique(lab[lab > 0], return_counts=True)
    if len(classes) == 0:
        raise InputError("scribbles: no voxel is labelled (all 0); paint at least two classes (labels 1 and 2)")
    if len(classes) == 1:
        raise InputError(
            f"scribbles: only class {int(classes[0])} is labelled; paint at least two classes "
            "(e.g. 1 = background, 2 = tissue)"
        )
    C = volume.n_channels if cached else int(data.shape[0])
    F = ft.n_features(C, len(sig), groups)

    # a random subset of at most ``cap`` voxels per class, chosen before any feature is computed
    rng = np.random.default_rng(random_state)
    chosen = np.zeros(shape, bool)
    for k in classes:
        idx = np.flatnonzero(lab.reshape(-1) == k)
        if len(idx) > cap:
            idx = np.sort(rng.choice(idx, cap, replace=False))
        chosen.reshape(-1)[idx] = True
    n_samples = int(chosen.sum())
    check_alloc(n_samples * F * 4.0 * 2, "scribbles", f"a feature table of {n_samples} voxels x {F} features",
                "lower max_samples_per_class")

    if cached:
        # only the scribbled rows of the table are read
        idx = np.flatnonzero(chosen.reshape(-1))
        X, y = volume.data[idx], lab.reshape(-1)[idx]
        return _fit(X, y, classes, counts, C, sig, groups, sp, n_est, depth, class_weight, random_state,
                    n_jobs, progress, cancel, 1)
    # features only in the bounding box of the scribbles, block by block
    nz = np.nonzero(chosen)
    region = tuple(slice(int(a.min()), int(a.max()) + 1) for a in nz)
    h = ft.halo(sig, sp, groups)
    bs = _block_shape(tuple(r.stop - r.start for r in region), F, h, block_shape)
    blocks = list(iter_blocks(region, bs, shape, h))
    X_parts, y_parts, idx_parts = [], [], []
    for i, (core, read, inner) in enumerate(blocks):
        if _cancelled(cancel):
            raise Cancelled("train_pixel_classifier: cancelled")
        m = chosen[core]
        if not m.any():
            continue
        if progress is not None:
            progress(i, len(blocks) + 1, f"features of block {i + 1}/{len(blocks)}")
        ext = _read_block(data, read)
        feats = ft.block_features(ext, sp, sig, groups, inner)
        sel = m.reshape(-1)
        X_parts.append(feats[sel])
        y_parts.append(lab[core].reshape(-1)[sel])
        local = np.nonzero(m)
        idx_parts.append(np.ravel_multi_index(tuple(a + c.start for a, c in zip(local, core)), shape))
    # rows in the volume's C order, whatever the blocks: the forest's bootstrap draws the same
    # voxels as from a feature table (PixelFeatures), so both routes fit the same forest
    order = np.argsort(np.concatenate(idx_parts), kind="stable")
    X = np.concatenate(X_parts)[order]
    y = np.concatenate(y_parts)[order]
    return _fit(X, y, classes, counts, C, sig, groups, sp, n_est, depth, class_weight, random_state,
                n_jobs, progress, cancel, len(blocks) + 1)


def _fit(X, y, classes, counts, C, sig, groups, sp, n_est, depth, class_weight, random_state, n_jobs,
         progress, cancel, steps):
    if _cancelled(cancel):
        raise Cancelled("train_pixel_classifier: cancelled")
    if progress is not None:
        progress(steps - 1, steps, f"fitting {n_est} trees on {len(y)} voxels")

    from sklearn.ensemble import RandomForestClassifier

    rf = RandomForestClassifier(
        n_estimators=n_est, max_depth=depth, class_weight=class_weight, random_state=int(random_state),
        n_jobs=n_jobs, oob_score=len(y) >= 2 * len(classes),
    )
    import warnings

    with warnings.catch_warnings():
        # few scribbles: some voxels are in every bootstrap sample (no out-of-bag vote for them)
        warnings.simplefilter("ignore", UserWarning)
        rf.fit(X, y)
    oob = float(rf.oob_score_) if getattr(rf, "oob_score", False) and hasattr(rf, "oob_score_") else None
    clf = from_sklearn(rf, n_classes=int(classes.max()), n_channels=C, sigmas_um=sig, groups=groups)
    clf.info.update(
        spacing=[float(s) for s in sp],
        n_scribbled={str(int(k)): int(c) for k, c in zip(classes, counts)},
        n_samples=int(len(y)),
        n_estimators=n_est,
        max_depth=depth,
        class_weight=class_weight if isinstance(class_weight, (str, type(None))) else str(class_weight),
        random_state=int(random_state),
        train_accuracy=float(np.mean(clf.predict_features(X).argmax(1) + 1 == y)),
        oob_accuracy=oob,
    )
    if progress is not None:
        progress(steps, steps, "trained")
    return clf


def from_sklearn(rf, *, n_classes, n_channels, sigmas_um, groups) -> PixelClassifier:
    """A :class:`PixelClassifier` of a fitted scikit-learn forest (its trees as flat arrays).

    Node values are normalised per node as scikit-learn's ``predict_proba`` does, so the sum
    over trees divided by their number is its probability."""
    roots, left, right, feat, thr, val = [], [], [], [], [], []
    off = 0
    for est in rf.estimators_:
        t = est.tree_
        n = t.node_count
        lft = t.children_left.astype(np.int64)
        rgt = t.children_right.astype(np.int64)
        internal = lft >= 0
        lft = np.where(internal, lft + off, -1)
        rgt = np.where(internal, rgt + off, -1)
        v = np.asarray(t.value[:, 0, :], dtype=np.float64)
        norm = v.sum(axis=1, keepdims=True)
        norm[norm == 0.0] = 1.0
        roots.append(off)
        left.append(lft)
        right.append(rgt)
        feat.append(np.where(internal, t.feature, 0).astype(np.int64))
        thr.append(np.where(internal, t.threshold, 0.0))
        val.append(v / norm)
        off += n
    return PixelClassifier(
        n_classes=n_classes, classes=np.asarray(rf.classes_, dtype=np.int64), n_channels=n_channels,
        sigmas_um=sigmas_um, groups=groups, roots=np.asarray(roots), left=np.concatenate(left),
        right=np.concatenate(right), feature=np.concatenate(feat), threshold=np.concatenate(thr),
        value=np.concatenate(val), info={},
    )


# ---------------------------------------------------------------- prediction


def _as_region(region, shape):
    if region is None:
        return tuple(slice(0, s) for s in shape)
    if not isinstance(region, (tuple, list)) or len(region) != 3:
        raise InputError(f"region: expected 3 slices (Z, Y, X) or ints, got {region!r}")
    out = []
    for r, n in zip(region, shape):
        if isinstance(r, slice):
            if r.step not in (None, 1):
                raise InputError(f"region: slices must have step 1, got {r!r}")
            a, b, _ = r.indices(n)
        elif isinstance(r, (int, np.integer)) and not isinstance(r, bool):
            if not -n <= r < n:
                raise InputError(f"region: index {r} out of range for an axis of {n} voxels")
            a = int(r) % n
            b = a + 1
        else:
            raise InputError(f"region: expected 3 slices (Z, Y, X) or ints, got {region!r}")
        if b <= a:
            raise InputError(f"region: empty range {r!r} on an axis of {n} voxels")
        out.append(slice(a, b))
    return tuple(out)


def predict_probabilities(classifier: PixelClassifier, volume, *, spacing=None, region=None,
                          block_shape=None, out=None, progress=None, cancel=None) -> np.ndarray:
    """Per-class probabilities of every voxel, computed block by block.

    Parameters
    ----------
    classifier : PixelClassifier
    volume : Volume, (Z, Y, X) / (C, Z, Y, X) array, or PixelFeatures
        With the classifier's number of channels. Read one block (plus its halo of about
        3σ_max) at a time: a dask, h5py or memory-mapped volume larger than memory works when
        ``out`` is too. Precomputed features (:func:`compute_pixel_features` with the
        classifier's scales) skip the feature computation: only the forest runs.
    spacing : (3,) float, optional
        µm per voxel; overrides the Volume's (default 1 for an array). The scales stay in µm.
    region : 3 slices or ints (Z, Y, X), optional
        Predict only this box (e.g. ``(z, slice(None), slice(None))`` for a live preview of
        slice z). Its values equal those of the whole prediction there.
    block_shape : (3,) int, optional
        Core block shape (default: from memory). The result does not depend on it.
    out : (K, z, y, x) array, optional
        Written in place (e.g. a ``np.memmap`` or a zarr/h5py dataset for a volume larger than
        memory) and returned.
    progress : callable, optional
        ``progress(done, total, message)`` after each block.
    cancel : threading.Event or callable, optional
        Checked before each block; set → :class:`~napari_tissue_cartography.errors.Cancelled`
        (``out`` is then partly written).

    Returns
    -------
    (K, z, y, x) float32
        Probabilities in [0, 1] summing to 1 over the K classes (label k is row k - 1); z, y,
        x are the region's (the volume's) sizes. ``probabilities[k - 1]`` goes straight into
        :func:`~napari_tissue_cartography.marching_cubes` (level 0.5).
    """
    if not isinstance(classifier, PixelClassifier):
        raise InputError(f"classifier: expected a PixelClassifier (train_pixel_classifier, load_pixel_classifier), got {type(classifier).__name__}")
    _check_callable(progress, "progress")
    _check_cancel(cancel)
    gen = iter_predict(classifier, volume, spacing=spacing, region=region, block_shape=block_shape, out=out)
    return _drive(gen, progress, cancel, "predict_probabilities")


def _drive(gen, progress, cancel, what: str):
    """Run a ``(done, total, message)`` generator to its value, reporting ``progress`` and
    honouring ``cancel`` before each next piece of work (the first yield comes once the inputs
    are checked)."""
    while True:
        try:
            done, total, msg = next(gen)
        except StopIteration as stop:
            return stop.value
        if progress is not None and done > 0:
            progress(done, total, msg)
        if done < total and _cancelled(cancel):
            gen.close()
            raise Cancelled(f"{what}: cancelled")


#: rows of precomputed features per forest call (progress and cancel between them)
_ROWS = 2**18


def iter_predict(classifier, volume, *, spacing=None, region=None, block_shape=None, out=None):
    """:func:`predict_probabilities` as a generator: yields ``(done, total, message)`` after each
    block (of a volume) or run of rows (of :class:`PixelFeatures`), returns the probabilities.
    The first yield, ``(0, total, ...)``, comes once the inputs are checked and ``out`` allocated."""
    from ._cache import PixelFeatures

    if not isinstance(classifier, PixelClassifier):
        raise InputError(f"classifier: expected a PixelClassifier (train_pixel_classifier, load_pixel_classifier), got {type(classifier).__name__}")
    cached = isinstance(volume, PixelFeatures)
    if cached:
        volume.check_matches(classifier)
        shape, sp = volume.shape, volume.spacing
    else:
        data, sp = _volume_and_spacing(volume, spacing)
        if int(data.shape[0]) != classifier.n_channels:
            raise InputError(
                f"volume: the classifier was trained on {classifier.n_channels} channel(s), the volume has {data.shape[0]}"
            )
        shape = tuple(int(s) for s in data.shape[1:])
    reg = _as_region(region, shape)
    K = classifier.n_classes
    rshape = tuple(r.stop - r.start for r in reg)
    if out is None:
        check_alloc(K * np.prod(rshape, dtype=np.float64) * 4.0, "volume", f"a ({K}, {rshape}) float32 probability map",
                    "pass out= (a memory-mapped array) or a region=")
        out = np.empty((K,) + rshape, np.float32)
    elif tuple(out.shape) != (K,) + rshape:
        raise InputError(f"out: expected shape {(K,) + rshape}, got {tuple(out.shape)}")
    if cached:
        # the forest alone, over runs of whole planes (or the region's rows)
        plane = rshape[1] * rshape[2]
        step = max(1, _ROWS // plane)
        starts = list(range(0, rshape[0], step))
        yield 0, len(starts), "predicting"
        for i, z0 in enumerate(starts):
            z1 = min(z0 + step, rshape[0])
            sub = (slice(reg[0].start + z0, reg[0].start + z1),) + reg[1:]
            p = classifier.predict_features(volume.rows(sub))
            out[:, z0:z1] = p.T.reshape((K, z1 - z0) + rshape[1:])
            yield i + 1, len(starts), f"predicted planes {reg[0].start + z0}-{reg[0].start + z1 - 1}"
        return out
    h = classifier.halo(sp)
    F = classifier.n_features
    bs = _block_shape(rshape, F, h, block_shape)
    blocks = list(iter_blocks(reg, bs, shape, h))
    yield 0, len(blocks), "predicting"
    for i, (core, read, inner) in enumerate(blocks):
        ext = _read_block(data, read)
        feats = ft.block_features(ext, sp, classifier.sigmas_um, classifier.groups, inner)
        del ext
        p = classifier.predict_features(feats)
        del feats
        cshape = tuple(c.stop - c.start for c in core)
        dst = tuple(slice(c.start - r.start, c.stop - r.start) for c, r in zip(core, reg))
        out[(slice(None),) + dst] = p.T.reshape((K,) + cshape)
        yield i + 1, len(blocks), f"predicted block {i + 1}/{len(blocks)}"
    return out
