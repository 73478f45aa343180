"""Argument checks shared by the stages (segmentation, meshing, projection).

Each check returns the value in the form the algorithms use, or raises
:class:`~napari_tissue_cartography.errors.InputError` naming the parameter and what was expected,
before any large allocation.
"""

from __future__ import annotations

import numbers

import numpy as np

from .errors import InputError
from .types import Volume, _as_spacing

__all__ = [
    "as_spacing",
    "channel_array",
    "check_finite",
    "as_real",
    "as_finite_real",
    "as_int",
    "as_origin",
    "is_int",
]

as_spacing = _as_spacing  # (3,) positive µm per voxel (Z, Y, X); one value is repeated


def is_int(x) -> bool:
    """A Python or numpy integer, not a bool."""
    return isinstance(x, numbers.Integral) and not isinstance(x, (bool, np.bool_))


def channel_array(volume_or_array, channel=0, spacing=None, name="volume"):
    """(Z, Y, X) numpy array and (3,) spacing from a Volume, a 3D array or a (C, Z, Y, X) array."""
    if isinstance(volume_or_array, Volume):
        sp = volume_or_array.spacing if spacing is None else _as_spacing(spacing)
        data = volume_or_array.channel(channel)
        return data, sp
    if not hasattr(volume_or_array, "ndim"):
        volume_or_array = np.asarray(volume_or_array)
    nd = volume_or_array.ndim
    if nd == 2:
        raise InputError(
            f"{name}: got a 2D array of shape {tuple(volume_or_array.shape)}; a 3D volume (Z, Y, X) "
            "or (C, Z, Y, X) is needed (for a single slice add an axis: a[None])"
        )
    if nd == 4:
        c = channel
        if isinstance(c, str) or not -volume_or_array.shape[0] <= c < volume_or_array.shape[0]:
            raise InputError(
                f"channel: {c!r} is not a channel index of a (C, Z, Y, X) array with "
                f"{volume_or_array.shape[0]} channels"
            )
        data = np.asarray(volume_or_array[c])
    elif nd == 3:
        data = np.asarray(volume_or_array)
    else:
        raise InputError(f"{name}: expected a (Z, Y, X) or (C, Z, Y, X) array, got shape {tuple(volume_or_array.shape)}")
    sp = _as_spacing((1.0, 1.0, 1.0) if spacing is None else spacing)
    return data, sp


def check_finite(data, name="volume"):
    """InputError for NaN (naming the first bad voxel) or infinite values of a float array."""
    if data.dtype.kind == "f":
        bad = np.isnan(data)
        if bad.any():
            raise InputError(
                f"{name}: {int(bad.sum())} NaN value(s) (first at voxel {tuple(np.argwhere(bad)[0].tolist())}); "
                "replace them first, e.g. np.nan_to_num(data, nan=0.0)"
            )
        if np.isinf(data).any():
            raise InputError(f"{name}: contains infinite values")


def as_real(x, name: str, expected: str) -> float:
    """``x`` as a float, or an InputError naming the argument (not numpy's bare TypeError)."""
    if isinstance(x, (bool, np.bool_)) or np.ndim(x) != 0:
        raise InputError(f"{name}: expected {expected}, got {x!r}")
    try:
        if np.iscomplexobj(x):
            raise TypeError
        return float(x)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected {expected}, got {x!r}") from None


def as_finite_real(x, name: str, expected: str = "a finite number", *, lo=None, hi=None,
                   lo_open: bool = False) -> float:
    """:func:`as_real` that also refuses NaN / inf and values outside ``[lo, hi]``
    (``(lo, hi]`` with ``lo_open``)."""
    v = as_real(x, name, expected)
    if not np.isfinite(v) or (lo is not None and (v < lo or (lo_open and v == lo))) or (hi is not None and v > hi):
        raise InputError(f"{name}: expected {expected}, got {x!r}")
    return v


def as_int(x, name: str, *, lo=None, hi=None, expected: str | None = None) -> int:
    """An integer (an integral float such as 10.0 is accepted, NaN / 2.5 / bools are not) in ``[lo, hi]``."""
    what = expected or ("an integer" + (f" >= {lo}" if lo is not None and hi is None else "")
                        + (f" in [{lo}, {hi}]" if lo is not None and hi is not None else ""))
    if isinstance(x, (bool, np.bool_)):
        raise InputError(f"{name}: expected {what}, got {x!r}")
    if is_int(x):
        v = int(x)
    else:
        f = as_real(x, name, what)
        if not np.isfinite(f) or f != int(f):
            raise InputError(f"{name}: expected {what}, got {x!r}")
        v = int(f)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise InputError(f"{name}: expected {what}, got {x!r}")
    return v


def as_origin(origin, name: str = "origin") -> np.ndarray:
    """(3,) finite µm position (Z, Y, X)."""
    try:
        org = np.asarray(origin, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected 3 finite µm values (Z, Y, X), got {origin!r}") from None
    if org.shape != (3,) or not np.all(np.isfinite(org)):
        raise InputError(f"{name}: expected 3 finite µm values (Z, Y, X), got {origin!r}")
    return org
