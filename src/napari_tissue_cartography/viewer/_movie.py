"""Movie stores and time-lapse results as napari layers: lazy per-frame Projections.

A movie store (:func:`napari_tissue_cartography.batch_project` with ``out="name.ome.zarr"``,
:mod:`napari_tissue_cartography.io.zarr`) becomes one (L, T, 1, H, W) Image layer per channel,
a dask array over the store, placed like a Time-lapse result
(:func:`~._layers.movie_to_layer_tuples`); its ``metadata["ntc_frames"]`` is a
:class:`StoreFrames`, which reads a frame's Projection when asked for it, so
:func:`~._layers.projection_or_none` gives the frame the time slider shows with that frame's
own positions and normals.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ._layers import (
    AXES_KEY,
    CHANNEL_COLORMAPS,
    FRAMES_KEY,
    PROJECTION_KEY,
    _finite_limits,
    _layer_axis,
    _z_slab,
    projection_placement,
)

__all__ = ["STORE_KEY", "StoreFrames", "store_to_layer_tuples", "movie_frames", "movie_source"]


#: metadata key of a layer read from a movie store: the store's path (str)
STORE_KEY = "ntc_store"


class StoreFrames:
    """The per-frame Projections of a movie store, read on demand (a lazy sequence).

    ``frames[t]`` is frame ``t``'s :class:`Projection` with its own positions and normals
    (None where the frame failed or is not complete); the last few frames read are kept, so
    moving the time slider back and forth does not read them again. It stands in for the
    list of Projections of ``metadata["ntc_frames"]`` (:func:`projection_or_none`).
    """

    def __init__(self, path, cache: int = 4):
        from collections import OrderedDict

        from ..io.zarr import open_movie

        self.store = open_movie(path)
        self.path = self.store.path
        self._n = self.store.n_frames
        self._cache: OrderedDict = OrderedDict()
        self._size = int(cache)

    def __len__(self) -> int:
        return self._n

    def __bool__(self) -> bool:
        return self._n > 0

    def __iter__(self):
        return (self[t] for t in range(self._n))

    def __getitem__(self, t):
        from ..io.zarr import COMPLETE

        t = int(t)
        if not -self._n <= t < self._n:
            raise IndexError(f"frame {t} out of range for {self._n} frames")
        t %= self._n
        if t in self._cache:
            self._cache.move_to_end(t)
            return self._cache[t]
        p = self.store.projection(t) if int(self.store.status()[t]) == COMPLETE else None
        self._cache[t] = p
        while len(self._cache) > self._size:
            self._cache.popitem(last=False)
        return p

    def __repr__(self) -> str:
        return f"StoreFrames({str(self.path)!r}, {self._n} frames)"


def store_to_layer_tuples(path, name: str | None = None, key_frame: int | None = None, z_range=None,
                          extra_metadata: dict | None = None) -> list[tuple]:
    """Image layer tuples of a movie store, read lazily: one (L, T, 1, H, W) layer per channel.

    The data is a dask array over the store (a frame's chunks are read when the time slider
    shows it); the layers are placed like :func:`movie_to_layer_tuples`'s (offset axis, time
    axis, one Z plane, the UV grid) and carry :class:`StoreFrames` as ``metadata["ntc_frames"]``
    (each frame's own Projection: positions and normals of that frame), the key frame's
    Projection as ``metadata["ntc_projection"]``, the QC table (``ntc_qc``) and the store's
    path (``ntc_store``). Contrast limits come from the key frame alone. ``z_range`` (µm): the
    Z extent the map's single plane spans (default the key frame's surface).

    Raises
    ------
    InputError
        Not a movie store, or no frame of it is complete.
    """
    from pathlib import Path

    frames = StoreFrames(path)
    store = frames.store
    status = store.status()
    from ..io.zarr import COMPLETE

    done = np.flatnonzero(status == COMPLETE)
    if done.size == 0:
        raise InputError(f"{frames.path}: no frame of this movie store is complete (run batch_project again "
                         "with resume=True)")
    if key_frame is None:
        key_frame = int((store.parameters or {}).get("key_frame", done[0]))
    if not (0 <= key_frame < len(frames)) or status[key_frame] != COMPLETE:
        key_frame = int(done[0])
    ref = frames[key_frame]
    if name is None:
        name = Path(frames.path).name
        for suffix in (".zarr", ".ome"):
            name = name[: -len(suffix)] if name.endswith(suffix) else name
    data = store.data()  # (T, C, L, H, W), lazy
    c = data.shape[1]
    px, y0, x0 = projection_placement(ref)
    ls, lt = _layer_axis(ref.offsets)
    zs, zt = _z_slab(ref, z_range)
    colormaps = ["gray"] if c == 1 else [CHANNEL_COLORMAPS[i % 6] for i in range(c)]
    try:
        qc = store.qc()
    except (InputError, KeyError, ValueError):
        qc = None
    out = []
    for i in range(c):
        movie = data[:, i].transpose(1, 0, 2, 3)[:, :, None]  # (L, T, 1, H, W)
        meta = {PROJECTION_KEY: ref, FRAMES_KEY: frames, STORE_KEY: str(frames.path), "ntc_channel": i,
                "ntc_offsets": ref.offsets.tolist(), AXES_KEY: "offset, T, Z (one plane), V, U", "ntc_qc": qc}
        meta.update(extra_metadata or {})
        out.append((movie, dict(name=f"{name} {ref.channel_names[i]}", colormap=colormaps[i],
                                blending="translucent_no_depth" if i == 0 else "additive",
                                contrast_limits=_finite_limits(ref.data[i]), scale=(ls, 1.0, zs, px, px),
                                translate=(lt, 0.0, zt, y0, x0), depiction="plane", metadata=meta), "image"))
    return out


def movie_frames(layer):
    """The per-frame Projections of a time-lapse / movie-store layer (a list or a
    :class:`StoreFrames`), or None for any other layer."""
    meta = getattr(layer, "metadata", None)
    if not isinstance(meta, dict):
        return None
    frames = meta.get(FRAMES_KEY)
    return frames if frames else None


def movie_source(layer):
    """What :func:`~napari_tissue_cartography.measure_labels` and
    :func:`~napari_tissue_cartography.tracks_to_3d` take as a movie for this layer: the
    store's path for a layer read from a movie store, else the list of per-frame Projections;
    None for a layer that is not a movie."""
    meta = getattr(layer, "metadata", None)
    if not isinstance(meta, dict):
        return None
    if meta.get(STORE_KEY):
        return str(meta[STORE_KEY])
    frames = movie_frames(layer)
    return None if frames is None else list(frames)
