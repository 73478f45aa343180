"""Volumes for ilastik: :func:`export_for_ilastik` writes an HDF5 file ilastik opens as it is.

The file holds one dataset (``"data"`` unless named) with ilastik's ``axistags`` attribute (the
vigra JSON ilastik reads: ``{"axes": [{"key": "z", "typeFlags": 2, "resolution": 0.5,
"description": ""}, ...]}``; typeFlags 1 = channel, 2 = space, 8 = time; ``resolution`` is the
voxel size in µm, which :func:`~napari_tissue_cartography.read_volume` and
:func:`~napari_tissue_cartography.read_ilastik` read back as the spacing), plus
``element_size_um`` (Z, Y, X; Fiji's HDF5 reader). Axis orders: ``zyx`` (one channel),
``czyx`` (several), ``tzyx`` / ``tzyxc`` for a movie. The data are chunked (one channel and
frame, at most 64³ voxels per chunk) and gzip-compressed; the file is written to a temporary
name beside the target and moved into place at the end (never over an existing file unless
``overwrite=True``).

Downsampling keeps the coordinate convention (docs/conventions.md): voxel ``i`` of the result
lies at ``i * new_spacing`` µm, exactly on the grid of the input (voxel 0 stays at 0), so that
ilastik's probability maps mesh at the right place in µm. Output voxel ``i`` along an axis is
the input sampled at ``x = i * step`` voxels (linear interpolation between the two nearest
voxels; no interpolation at integer positions), after a box filter of width ``step`` voxels
centred on each voxel (``method="mean"``: a block mean that does not shift the grid; for an
even integer step the two end voxels of the box weigh one half).
"""

from __future__ import annotations

import json
import os
import secrets
from pathlib import Path

import numpy as np

from .._validate import as_finite_real, as_int, check_alloc, is_int
from ..errors import InputError, InputWarning
from ..types import Volume, as_volume
from ._files import _check_output_path, _move_into_place

__all__ = ["export_for_ilastik", "iter_export_for_ilastik", "axistags_json"]

_FLAGS = {"c": 1, "z": 2, "y": 2, "x": 2, "t": 8}  # vigra AxisType: Channels, Space, Time
_DTYPES = ("float32", "uint8", "uint16")


def axistags_json(axes: str, spacing=None) -> str:
    """ilastik / vigra axistags JSON for the axis letters ``axes`` (e.g. ``"tzyxc"``), with the
    (Z, Y, X) ``spacing`` in µm as the spatial axes' ``resolution`` (0: unknown)."""
    sp = dict(zip("zyx", [0.0, 0.0, 0.0] if spacing is None else [float(s) for s in spacing]))
    return json.dumps({"axes": [
        {"key": k, "typeFlags": _FLAGS[k], "resolution": sp.get(k, 0.0), "description": ""} for k in axes
    ]})


def _frames(volume, spacing) -> tuple[list[Volume], bool]:
    """The input as a list of (C, Z, Y, X) frames with one spacing, and whether it is a movie."""
    if isinstance(volume, (list, tuple)):
        if not volume:
            raise InputError("volume: an empty list of frames; expected a volume or a list of frames")
        frames = [as_volume(v, spacing) for v in volume]
        for k, f in enumerate(frames[1:], start=1):
            if f.shape != frames[0].shape or not np.allclose(f.spacing, frames[0].spacing):
                raise InputError(
                    f"volume: frame {k} has shape {f.shape} and spacing {f.spacing.tolist()} µm, frame 0 "
                    f"{frames[0].shape} and {frames[0].spacing.tolist()} µm; a movie needs equal frames"
                )
        return frames, True
    if not isinstance(volume, Volume) and getattr(volume, "ndim", np.ndim(volume)) == 5:
        return [as_volume(volume[t], spacing) for t in range(volume.shape[0])], True  # (T, C, Z, Y, X)
    return [as_volume(volume, spacing)], False


def _box(step: float) -> np.ndarray:
    """Weights of a box of width ``step`` voxels centred on voxel 0 (each voxel's overlap)."""
    h = int(np.ceil(step / 2 - 0.5 + 1e-12))
    j = np.arange(-h, h + 1, dtype=np.float64)
    w = np.clip(np.minimum(j + 0.5, step / 2) - np.maximum(j - 0.5, -step / 2), 0, None)
    return w / w.sum()


def _resample_axis(a: np.ndarray, axis: int, step: float, n_out: int, mean: bool) -> np.ndarray:
    """``a`` sampled along ``axis`` at ``i * step`` voxels, i < n_out (see the module docstring)."""
    from scipy.ndimage import correlate1d

    n = a.shape[axis]
    if step == 1 and n_out == n:
        return a
    if mean and step > 1:
        a = correlate1d(a, _box(step), axis=axis, mode="nearest", output=np.float32)
    x = np.arange(n_out, dtype=np.float64) * step
    i0 = np.minimum(np.floor(x + 1e-9).astype(np.int64), n - 1)
    w = x - i0
    w[np.abs(w) < 1e-9] = 0.0
    lo = np.take(a, i0, axis=axis).astype(np.float32, copy=False)
    if not w.any():
        return lo
    hi = np.take(a, np.minimum(i0 + 1, n - 1), axis=axis).astype(np.float32, copy=False)
    shape = [1] * a.ndim
    shape[axis] = n_out
    w = w.reshape(shape).astype(np.float32)
    return lo * (1 - w) + hi * w


def _plan(shape_zyx, spacing, downsample, voxel_size):
    """Per axis (step in input voxels, output size) and the output spacing (µm)."""
    n = np.asarray(shape_zyx)
    if isinstance(downsample, str):
        if downsample != "isotropic":
            raise InputError(f"downsample: expected an integer >= 1, three integers or 'isotropic', got {downsample!r}")
        t = float(spacing.max()) if voxel_size is None else as_finite_real(
            voxel_size, "voxel_size", "a voxel size > 0 in µm", lo=0.0, lo_open=True)
        steps = t / spacing
        new_spacing = np.full(3, t)
    else:
        if voxel_size is not None:
            raise InputError("voxel_size: only with downsample='isotropic'")
        if np.ndim(downsample) == 0:
            k = [as_int(downsample, "downsample", lo=1, expected="an integer >= 1, three integers or 'isotropic'")] * 3
        else:
            if np.shape(downsample) != (3,) or not all(is_int(d) or float(d).is_integer() for d in downsample):
                raise InputError(f"downsample: expected an integer >= 1, three integers (Z, Y, X) or 'isotropic', got {downsample!r}")
            k = [as_int(d, "downsample", lo=1, expected="integers >= 1 (Z, Y, X)") for d in downsample]
        steps = np.asarray(k, dtype=np.float64)
        new_spacing = spacing * steps
    name = "voxel_size" if isinstance(downsample, str) else "downsample"
    if steps.max() > max(int(n.max()), 1):  # before a box filter of that width is made
        raise InputError(f"{name}: a step of {steps.max():g} voxels is wider than the volume ({int(n.max())} voxels "
                         "along its longest axis); expected a smaller downsampling")
    n_out = np.floor((n - 1) / steps + 1e-9).astype(np.int64) + 1
    return steps, n_out, new_spacing


def _check_normalize(normalize, dtype):
    if normalize is None or normalize is False:
        if dtype is not None:
            raise InputError(f"dtype: {dtype!r} needs normalize= (the percentiles mapped to the dtype's range)")
        return None, None
    lo, hi = (0.5, 99.5) if normalize is True else (None, None)
    if lo is None:
        try:
            lo, hi = (float(q) for q in normalize)
        except (TypeError, ValueError):
            raise InputError(f"normalize: expected None, True or two percentiles (lo, hi), got {normalize!r}") from None
        if not (0 <= lo < hi <= 100):
            raise InputError(f"normalize: percentiles must satisfy 0 <= lo < hi <= 100, got ({lo}, {hi})")
    try:
        dtype = "float32" if dtype is None else np.dtype(dtype).name
    except TypeError:
        pass
    if dtype not in _DTYPES:
        raise InputError(f"dtype: expected one of {', '.join(_DTYPES)}, got {dtype!r}")
    return (lo, hi), dtype


def iter_export_for_ilastik(volume, path, *, downsample=1, normalize=None, overwrite=False, spacing=None,
                            voxel_size=None, method="mean", dtype=None, dataset="data"):
    """:func:`export_for_ilastik` as a generator: yields progress messages, returns the Path
    (the viewer's worker runs it, so that it can be cancelled between frames and channels)."""
    p = _check_output_path(path, overwrite)
    if p.suffix.lower() not in (".h5", ".hdf5"):
        raise InputError(f"path: {p.name}: expected an .h5 or .hdf5 file name for ilastik")
    if method not in ("mean", "linear"):
        raise InputError(f"method: expected 'mean' (box filter, then sampling) or 'linear', got {method!r}")
    if not isinstance(dataset, str) or not dataset.strip("/"):
        raise InputError(f"dataset: expected a dataset name, got {dataset!r}")
    frames, movie = _frames(volume, spacing)
    pct, out_dtype = _check_normalize(normalize, dtype)
    c, nz, ny, nx = frames[0].shape
    sp = frames[0].spacing
    steps, n_out, new_spacing = _plan((nz, ny, nx), sp, downsample, voxel_size)
    n_t = len(frames) if movie else 0
    # the output, plus one channel of the input in float32 and a filtered copy while resampling
    check_alloc(4.0 * max(n_t, 1) * c * float(np.prod(n_out)) + 8.0 * nz * ny * nx, "volume", "the exported volume",
                "downsample more (downsample=2, 'isotropic' with a larger voxel_size)")
    src_dtype = np.dtype(frames[0].data.dtype)
    if src_dtype.kind == "b":  # a mask: ilastik reads it as 0 / 1 integers
        src_dtype = np.dtype(np.uint8)
    if src_dtype.kind not in "uif":
        raise InputError(f"volume: dtype {src_dtype} is not a real number type")
    resampled = bool(np.any(steps != 1) or np.any(n_out != (nz, ny, nx)))

    out = np.empty((max(n_t, 1), c, *n_out), dtype=np.float32 if (resampled or pct) else src_dtype)
    for t, fr in enumerate(frames):
        for ch in range(c):
            yield f"resampling frame {t + 1}/{len(frames)}, channel {ch + 1}/{c}" if n_t else \
                f"resampling channel {ch + 1}/{c}"
            a = np.asarray(fr.data[ch])
            if a.dtype.kind == "f" and not np.isfinite(a).all():
                raise InputError(f"volume: channel {ch}{f' of frame {t}' if n_t else ''} has NaN or inf values; "
                                 "replace them first (np.nan_to_num)")
            if resampled:
                a = a.astype(np.float32, copy=False)
                for ax in range(3):
                    a = _resample_axis(a, ax, float(steps[ax]), int(n_out[ax]), method == "mean")
            out[t, ch] = a
    attrs: dict = {}
    if pct is not None:
        yield "normalising"
        limits = []
        for ch in range(c):
            q_lo, q_hi = np.percentile(out[:, ch], pct)
            limits.append([float(q_lo), float(q_hi)])
            span = q_hi - q_lo
            if span <= 0:
                import warnings

                warnings.warn(f"volume: channel {ch} is constant between the {pct[0]} and {pct[1]} percentiles; "
                              "exported as 0", InputWarning, stacklevel=2)
                out[:, ch] = 0
            else:
                np.clip((out[:, ch] - q_lo) / span, 0, 1, out=out[:, ch])
        if out_dtype != "float32":
            top = np.iinfo(out_dtype).max
            out = np.rint(out * top).astype(out_dtype)
        attrs["normalize_percentiles"] = list(pct)
        attrs["normalize_values"] = json.dumps(limits)
    # axis order: zyx / czyx; a movie tzyx / tzyxc (ilastik's own order for time-lapses)
    if n_t:
        data, axes = (out[:, 0], "tzyx") if c == 1 else (np.moveaxis(out, 1, -1), "tzyxc")
    else:
        data, axes = (out[0, 0], "zyx") if c == 1 else (out[0], "czyx")
    # one frame, one channel (all channels when they are last), at most 64 voxels per spatial axis
    chunks = tuple(1 if k == "t" or (k == "c" and axes[0] == "c") else s if k == "c" else min(64, s)
                   for k, s in zip(axes, data.shape))
    yield f"writing {p.name}"
    import h5py

    tmp = p.parent / f".{p.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        try:
            f = h5py.File(tmp, "w")
        except OSError as e:  # e.g. a read-only or virtual file system (h5py: FileNotFoundError)
            raise InputError(f"{p}: cannot write a file in {p.parent} ({e})") from None
        with f:
            d = f.create_dataset(dataset, data=data, chunks=chunks, compression="gzip", compression_opts=4,
                                 shuffle=True)
            d.attrs["axistags"] = axistags_json(axes, new_spacing)
            d.attrs["element_size_um"] = np.asarray(new_spacing, dtype=np.float64)
            f.attrs["software"] = "napari-tissue-cartography export_for_ilastik"
            f.attrs["source_spacing_um"] = np.asarray(sp, dtype=np.float64)
            f.attrs["source_shape_czyx"] = np.asarray(frames[0].shape, dtype=np.int64)
            f.attrs["downsample"] = str(downsample)
            f.attrs["method"] = method
            if frames[0].channel_names:
                f.attrs["channel_names"] = json.dumps(list(frames[0].channel_names))
            for k, v in attrs.items():
                f.attrs[k] = v
        _move_into_place(tmp, p, overwrite)
    finally:
        if tmp.exists():
            tmp.unlink()
    return p


def export_for_ilastik(volume, path, *, downsample=1, normalize=None, overwrite=False, spacing=None,
                       voxel_size=None, method="mean", dtype=None, dataset="data") -> Path:
    """Write a volume (or a movie) as an HDF5 file ilastik opens, optionally downsampled and
    normalised.

    Parameters
    ----------
    volume : Volume, array or list of frames
        A :class:`~napari_tissue_cartography.Volume`, a (Z, Y, X) / (C, Z, Y, X) array (with
        ``spacing=``), a (T, C, Z, Y, X) array or a list of frames (Volumes or arrays of one
        shape and spacing) for a movie.
    path : str or Path
        The ``.h5`` / ``.hdf5`` file to write; the folder must exist.
    downsample : int, (3,) ints or "isotropic", default 1
        An integer ``k`` (or one per axis, Z Y X): every ``k``-th voxel after a centred box of
        ``k`` voxels (``method="mean"``), spacing ``k * spacing``, ``(n - 1) // k + 1`` voxels.
        ``"isotropic"``: resampled to cubic voxels of ``voxel_size`` µm (default the coarsest
        spacing), by linear interpolation at ``i * voxel_size`` µm (after a box of
        ``voxel_size / spacing`` voxels along the axes that shrink, for ``"mean"``). Voxel 0
        stays at 0 µm either way.
    normalize : None, True or (lo, hi), default None
        Percentiles (of each channel over the whole output, all frames together) mapped to 0
        and 1 (clipped); ``True`` is (0.5, 99.5). The values used are stored in the file's
        ``normalize_values`` attribute.
    overwrite : bool, default False
        Replace an existing file (otherwise :class:`OutputExistsError`).
    spacing : (3,) float, optional
        µm per voxel (Z, Y, X) of an array input (overrides a Volume's own).
    voxel_size : float, optional
        The isotropic voxel size in µm (only with ``downsample="isotropic"``).
    method : {"mean", "linear"}
        "mean": box filter then sampling (no aliasing); "linear": sampling only.
    dtype : {"float32", "uint8", "uint16"}, optional
        With ``normalize``: the stored type (0..1 mapped to 0..255 / 0..65535, rounded);
        default float32. Without ``normalize`` the data keep their dtype when not resampled,
        float32 when resampled.
    dataset : str, default "data"
        Name of the dataset.

    Returns
    -------
    Path
        The file written. Its dataset has ``axistags`` (``zyx``, ``czyx``, ``tzyx`` or
        ``tzyxc``) with the new spacing as resolution.

    Raises
    ------
    InputError
        Not an .h5 file name, a missing folder, a bad ``downsample`` / ``normalize`` /
        ``dtype`` / ``method``, NaN values, frames that differ, an output too large for memory
        (checked before anything is computed). Nothing is written.
    OutputExistsError
        ``path`` exists and ``overwrite`` is False.
    """
    gen = iter_export_for_ilastik(volume, path, downsample=downsample, normalize=normalize, overwrite=overwrite,
                                  spacing=spacing, voxel_size=voxel_size, method=method, dtype=dtype, dataset=dataset)
    while True:
        try:
            next(gen)
        except StopIteration as stop:
            return stop.value
