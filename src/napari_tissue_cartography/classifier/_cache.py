"""Features of a whole volume, computed once: train, retrain, preview and predict without
recomputing them.

The expensive part of the classifier is the features (Gaussians of σ up to 8 voxels, seven
per channel and scale), not the forest. Computed block by block for every call, as
:func:`~napari_tissue_cartography.train_pixel_classifier` and
:func:`~napari_tissue_cartography.predict_probabilities` do on a volume, they cost most of a
minute per call and, around a preview slice, a halo of ~3σ slices on each side. A
:class:`PixelFeatures` holds them for every voxel (N = Z·Y·X rows of F float32 values, 2.7 GB
for a (190, 509, 188) volume with 37 features), computed in slabs along z with their halo (the
values are bit for bit those of a block computation). Pass it in place of the volume to
:func:`~napari_tissue_cartography.train_pixel_classifier` (only the scribbled rows are read),
to :func:`~napari_tissue_cartography.predict_probabilities` (the forest alone; ``region=`` a
slice for a live preview, in a fraction of a second).
"""

from __future__ import annotations

import numpy as np

from .._validate import as_int, available_bytes, check_alloc, count
from ..errors import InputError
from . import _features as ft

__all__ = ["PixelFeatures", "compute_pixel_features", "iter_pixel_features", "table_fits"]

# voxels of one slab (with its halo): the feature intermediates take about 80 bytes per voxel
_SLAB_VOXELS = 2**25


class PixelFeatures:
    """The features of every voxel of one volume (see :func:`compute_pixel_features`).

    Attributes
    ----------
    data : (Z·Y·X, F) float32
        One row per voxel in C order of (Z, Y, X), columns as ``feature_names``.
    shape : (3,) int
        (Z, Y, X) of the volume.
    spacing : (3,) float
        µm per voxel.
    sigmas_um, groups, n_channels
        The feature options (they must match a classifier applied to it).
    """

    def __init__(self, data, *, shape, spacing, sigmas_um, groups, n_channels):
        self.data = data
        self.shape = tuple(int(s) for s in shape)
        self.spacing = np.asarray(spacing, dtype=np.float64)
        self.sigmas_um = tuple(float(s) for s in sigmas_um)
        self.groups = tuple(groups)
        self.n_channels = int(n_channels)

    @property
    def n_features(self) -> int:
        return int(self.data.shape[1])

    @property
    def feature_names(self) -> list[str]:
        return ft.feature_names(self.n_channels, self.sigmas_um, self.groups)

    @property
    def nbytes(self) -> int:
        return int(self.data.nbytes)

    def rows(self, region) -> np.ndarray:
        """(n, F) features of the voxels of ``region`` (3 slices, C order)."""
        if all(r.start == 0 and r.stop == n for r, n in zip(region[1:], self.shape[1:])):
            # whole planes: a contiguous run of rows, no copy
            Y, X = self.shape[1:]
            return self.data[region[0].start * Y * X: region[0].stop * Y * X]
        view = self.data.reshape(self.shape + (self.n_features,))
        return view[region].reshape(-1, self.n_features)

    def check_matches(self, classifier, name="volume"):
        """InputError unless ``classifier`` reads exactly these features."""
        if (classifier.n_channels, classifier.sigmas_um, classifier.groups) != (
                self.n_channels, self.sigmas_um, self.groups):
            raise InputError(
                f"{name}: these features ({self.n_channels} channel(s), σ {self.sigmas_um} µm, {self.groups}) "
                f"are not those the classifier reads ({classifier.n_channels} channel(s), σ {classifier.sigmas_um} "
                f"µm, {classifier.groups}); compute them with the classifier's sigmas_um and features"
            )

    def __repr__(self) -> str:
        return (f"PixelFeatures(shape={self.shape}, n_features={self.n_features}, sigmas_um={self.sigmas_um}, "
                f"{self.nbytes / 2**20:.0f} MB)")


def table_fits(volume, *, sigmas_um=None, features=None, spacing=None) -> bool:
    """Whether the feature table of ``volume`` fits in memory (else: the block route)."""
    from .._validate import _MEMORY_SHARE
    from ._forest import _as_groups, _as_sigmas, _volume_and_spacing

    data, sp = _volume_and_spacing(volume, spacing)
    F = ft.n_features(int(data.shape[0]), len(_as_sigmas(sigmas_um, sp)), _as_groups(features))
    return float(np.prod(data.shape[1:], dtype=np.float64)) * F * 4.0 <= _MEMORY_SHARE * available_bytes()


def iter_pixel_features(volume, *, sigmas_um=None, features=None, spacing=None, slab_voxels=None, n_jobs=None):
    """:func:`compute_pixel_features` as a generator: yields ``(done, total, message)`` after each
    scale of each slab (a worker cancels there), returns the :class:`PixelFeatures`.

    The first yield, ``(0, total, ...)``, comes once the inputs are checked and the table allocated.
    """
    from ._forest import _as_groups, _as_sigmas, _read_block, _volume_and_spacing, iter_blocks

    data, sp = _volume_and_spacing(volume, spacing)
    shape = tuple(int(s) for s in data.shape[1:])
    sig = _as_sigmas(sigmas_um, sp, shape)
    groups = _as_groups(features)
    budget = _SLAB_VOXELS if slab_voxels is None else count(slab_voxels, "slab_voxels", 1)
    if n_jobs is not None:  # else int('a') fails deep in the Gaussians
        as_int(n_jobs, "n_jobs", expected="an integer number of threads (< 1 or None: every core)")
    C = int(data.shape[0])
    F = ft.n_features(C, len(sig), groups)
    N = int(np.prod(shape))
    check_alloc(N * F * 4.0, "volume", f"the features of every voxel ({N} voxels x {F} features, float32)",
                "train and predict on the volume itself (block by block, features recomputed)")
    # a slab's intermediates (about 20 arrays of its size) must fit too
    budget = int(min(budget, max(available_bytes() - N * F * 4, 0) // 100))
    h = ft.halo(sig, sp, groups)
    plane = shape[1] * shape[2]
    depth = max(1, budget // max(plane, 1) - 2 * int(h[0]))
    table = np.empty((N, F), np.float32)
    region = tuple(slice(0, s) for s in shape)
    blocks = list(iter_blocks(region, (min(depth, shape[0]),) + shape[1:], shape, h))
    total = len(blocks) * C * len(sig)
    done = 0
    yield done, total, "features"
    for core, read, inner in blocks:
        ext = _read_block(data, read)
        rows = table[core[0].start * plane: core[0].stop * plane]
        for c, si in ft.iter_block_features(ext, sp, sig, groups, inner, rows, n_jobs):
            done += 1
            yield done, total, f"features: z {core[0].start}-{core[0].stop - 1}, channel {c}, σ {sig[si]:g} µm"
        del ext
    return PixelFeatures(table, shape=shape, spacing=sp, sigmas_um=sig, groups=groups, n_channels=C)


def compute_pixel_features(volume, *, sigmas_um=None, features=None, spacing=None, n_jobs=None,
                           progress=None, cancel=None) -> PixelFeatures:
    """The classifier's features of every voxel, computed once (slabs along z with their halo).

    Parameters
    ----------
    volume : Volume or (Z, Y, X) / (C, Z, Y, X) array
    sigmas_um, features, spacing
        As :func:`~napari_tissue_cartography.train_pixel_classifier` (default scales 1, 2, 4 and
        8 times the finest voxel size, µm; every feature group).
    n_jobs : int, optional
        Threads for the Gaussians (default every core); the values do not depend on it.
    progress : callable, optional
        ``progress(done, total, message)`` after each scale of each slab.
    cancel : threading.Event or callable, optional
        Checked after each scale of each slab; set → :class:`~napari_tissue_cartography.errors.Cancelled`.

    Returns
    -------
    PixelFeatures
        Pass it as the volume of ``train_pixel_classifier`` and ``predict_probabilities``.

    Raises
    ------
    InputError
        The table does not fit in memory (then train and predict on the volume, block by
        block), bad options or volume.
    """
    from ._forest import _check_callable, _check_cancel, _drive

    _check_callable(progress, "progress")
    _check_cancel(cancel)
    gen = iter_pixel_features(volume, sigmas_um=sigmas_um, features=features, spacing=spacing, n_jobs=n_jobs)
    return _drive(gen, progress, cancel, "compute_pixel_features")
