"""Movies as lists of frames: every frame of a tif hyperstack, an h5 volume or an ilastik export
with a time axis, read lazily (nothing is loaded until a frame's data is used).

The viewer shows the frames as (T, Z, Y, X) layers; batch jobs and scripts take the list of
:class:`~napari_tissue_cartography.Volume` directly.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..types import Volume

__all__ = ["is_ilastik_export", "movie_n_frames", "read_frames"]

_H5_SUFFIXES = (".h5", ".hdf5", ".hdf")


def is_ilastik_export(path) -> bool:
    """True for an h5 file holding an ilastik export (an ``exported_data`` dataset)."""
    p = Path(os.fspath(path))
    if p.suffix.lower() not in _H5_SUFFIXES or not p.is_file():
        return False
    import h5py

    try:
        with h5py.File(p, "r") as f:
            return "exported_data" in f
    except OSError:
        return False


def movie_n_frames(path, *, axes: str | None = None, kind: str = "auto") -> int:
    """Number of frames of a volume file (1 for a single volume); metadata only.

    ``kind``: ``"auto"`` reads h5 files with an ``exported_data`` dataset as ilastik exports,
    ``"ilastik"`` forces that, ``"volume"`` reads any file with :func:`read_volume`'s rules.
    """
    from .volume import n_frames

    ilastik = _is_ilastik_kind(path, kind)
    return int(n_frames(path, axes=axes, dataset="exported_data" if ilastik else None))


def _is_ilastik_kind(path, kind: str) -> bool:
    if kind not in ("auto", "volume", "ilastik"):
        raise InputError(f"kind: expected 'auto', 'volume' or 'ilastik', got {kind!r}")
    return kind == "ilastik" or (kind == "auto" and is_ilastik_export(path))


def read_frames(path, *, spacing=None, axes: str | None = None, kind: str = "auto",
                lazy: bool | None = None) -> list[Volume]:
    """Every frame of a movie file as a list of Volumes (one frame for a single volume).

    Parameters
    ----------
    path : str or Path
        A tif (hyperstack with a time axis), h5 volume or ilastik export.
    spacing : (3,) float, optional
        µm per voxel (Z, Y, X); overrides the file. A file without calibration warns once,
        not once per frame.
    axes : str, optional
        The file's axis letters when its metadata does not say (e.g. ``"TZCYX"``).
    kind : {"auto", "volume", "ilastik"}
    lazy : bool, optional
        ``None`` (default): frames stay memory maps or dask arrays when the whole movie is
        larger than :data:`~napari_tissue_cartography.io.volume.MEMMAP_BYTES`, and are loaded
        into memory otherwise; ``True`` keeps them lazy; ``False`` loads them.

    Returns
    -------
    list of Volume
        Equal shapes and spacing; ``Volume.path`` is the file.
    """
    from .volume import MEMMAP_BYTES, read_ilastik, read_volume

    ilastik = _is_ilastik_kind(path, kind)
    n = movie_n_frames(path, axes=axes, kind="ilastik" if ilastik else "volume")
    if ilastik:
        import h5py

        with h5py.File(path, "r") as f:
            dset = f["exported_data"]
            nbytes = int(dset.size) * dset.dtype.itemsize
        # read_ilastik loads the whole dataset per frame unless lazy: a big movie stays lazy
        ilastik_lazy = True if (lazy or (lazy is None and nbytes > MEMMAP_BYTES)) else None
        if n == 1:
            return [read_ilastik(path, spacing=spacing, axes=axes, lazy=ilastik_lazy)]

        def read(k, sp):
            return read_ilastik(path, spacing=sp, t=k, axes=axes, lazy=ilastik_lazy)
    else:
        if n == 1:
            vol = read_volume(path, spacing=spacing, axes=axes, lazy=bool(lazy) if lazy is not None else None)
            return [vol]

        def read(k, sp):
            return read_volume(path, spacing=sp, axes=axes, t=k, lazy=True)

    first = read(0, spacing)
    sp = tuple(float(x) for x in first.spacing)  # the calibration warning once, not per frame
    frames = [first] + [read(k, sp) for k in range(1, n)]
    total = sum(int(np.prod(fr.data.shape)) * fr.data.dtype.itemsize for fr in frames)
    if lazy is False or (lazy is None and total <= MEMMAP_BYTES):
        frames = [Volume(np.asarray(fr.data), fr.spacing, fr.channel_names, path=fr.path) for fr in frames]
    return frames
