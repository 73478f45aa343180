"""Argument checks shared by the stages: numbers, volumes, index arrays, sizes against memory.

Each check returns the value in the form the algorithms use, or raises
:class:`~napari_tissue_cartography.errors.InputError` naming the parameter and what was expected,
before any large allocation. A parameter that sets the size of an allocation (a smoothing σ, a
structuring-element radius, a pixel count, a sampling step) is checked with :func:`check_alloc`
against the memory this process may still use: the smaller of the system's available memory and
the address-space limit (``RLIMIT_AS``) left.
"""

from __future__ import annotations

import numbers

import numpy as np

from .errors import InputError

__all__ = [
    "as_spacing",
    "channel_array",
    "check_finite",
    "as_real",
    "as_finite_real",
    "as_int",
    "as_origin",
    "is_int",
    "available_bytes",
    "check_alloc",
    "real",
    "nonneg_real",
    "positive_real",
    "count",
    "volume_array",
    "index_array",
    "points",
]

def as_spacing(spacing, name: str = "spacing") -> np.ndarray:
    """(3,) positive µm per voxel (Z, Y, X); one value is repeated."""
    msg = f"{name}: expected 3 positive µm per voxel values (Z, Y, X), got {spacing!r}"
    if isinstance(spacing, (str, bytes)) or (
        isinstance(spacing, (list, tuple)) and any(isinstance(x, (str, bytes)) for x in spacing)
    ):
        raise InputError(msg + " (numbers, not text)")
    try:
        s = np.asarray(spacing, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(msg) from None
    if s.size == 1:
        s = np.repeat(s, 3)
    if s.shape != (3,) or not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise InputError(f"{name}: expected 3 positive µm per voxel values (Z, Y, X), got {spacing!r}")
    return s

_as_spacing = as_spacing


def is_int(x) -> bool:
    """A Python or numpy integer, not a bool."""
    return isinstance(x, numbers.Integral) and not isinstance(x, (bool, np.bool_))


def channel_array(volume_or_array, channel=0, spacing=None, name="volume"):
    """(Z, Y, X) numpy array and (3,) spacing from a Volume, a 3D array or a (C, Z, Y, X) array."""
    if hasattr(volume_or_array, "channel") and hasattr(volume_or_array, "spacing"):  # a Volume (no import: types uses this module)
        sp = volume_or_array.spacing if spacing is None else _as_spacing(spacing)
        volume_array(volume_or_array.data, name)
        data = volume_or_array.channel(channel)
        return data, sp
    if not hasattr(volume_or_array, "ndim"):
        volume_or_array = np.asarray(volume_or_array)
    nd = volume_or_array.ndim
    if nd in (3, 4):
        volume_array(volume_or_array, name)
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
    """``x`` as a float, or an InputError naming the argument (not numpy's bare TypeError).
    Bools, text and complex numbers are refused."""
    if isinstance(x, (bool, np.bool_, str, bytes)) or np.ndim(x) != 0:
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


# a single request may use at most this share of what is available (numpy and scipy make
# temporaries of the same size)
_MEMORY_SHARE = 0.5


def available_bytes() -> int:
    """Bytes this process may still allocate (system memory available, RLIMIT_AS left)."""
    avail = None
    try:
        import psutil

        avail = int(psutil.virtual_memory().available)
    except Exception:  # noqa: BLE001 - psutil missing or unsupported platform: fall back
        try:
            import os

            avail = int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            avail = 2**34
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            with open("/proc/self/statm") as f:
                used = int(f.read().split()[0]) * resource.getpagesize()
            avail = min(avail, max(soft - used, 0))
    except (ImportError, OSError, ValueError):
        pass
    return avail


def _fmt(n: float) -> str:
    for unit, k in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20)):
        if n >= k:
            return f"{n / k:.1f} {unit}"
    return f"{n:.0f} bytes"


def check_alloc(nbytes: float, name: str, what: str, hint: str = "") -> None:
    """Refuse (InputError naming ``name``) a request of ``nbytes`` that does not fit in memory."""
    limit = _MEMORY_SHARE * available_bytes()
    if not np.isfinite(nbytes) or nbytes > limit:
        msg = f"{name}: {what} would need about {_fmt(float(nbytes))}, more than the {_fmt(limit)} available"
        raise InputError(msg + (f"; {hint}" if hint else ""))


def real(x, name: str, expected: str = "a finite number") -> float:
    """``x`` as a finite float (not a bool, text or a complex), or an InputError."""
    return as_finite_real(x, name, expected)


def nonneg_real(x, name: str, unit: str = "") -> float:
    return as_finite_real(x, name, f"a finite number >= 0{unit}", lo=0.0)


def positive_real(x, name: str, unit: str = "") -> float:
    return as_finite_real(x, name, f"a finite number > 0{unit}", lo=0.0, lo_open=True)


def count(x, name: str, minimum: int = 0, maximum: int | None = None) -> int:
    """``x`` as an int in [minimum, maximum] (integral floats accepted), or an InputError."""
    rng = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
    return as_int(x, name, lo=minimum, hi=maximum, expected=f"an integer {rng}")


def volume_array(data, name: str = "volume") -> None:
    """Refuse empty, complex, non-numeric and 0-channel volume data (shape and dtype only)."""
    shape = tuple(getattr(data, "shape", ()))
    dtype = getattr(data, "dtype", None)
    if dtype is not None and (np.issubdtype(dtype, np.complexfloating)):
        raise InputError(f"{name}: complex data ({dtype}); expected real-valued data (take np.abs() or .real first)")
    if dtype is not None and not (np.issubdtype(dtype, np.number) or np.issubdtype(dtype, np.bool_)):
        raise InputError(f"{name}: expected numeric data, got dtype {dtype}")
    if len(shape) == 4 and shape[0] == 0:
        raise InputError(f"{name}: the volume has no channels (shape {shape})")
    if any(s == 0 for s in shape):
        raise InputError(f"{name}: empty data (shape {shape}); expected at least one voxel per axis")


def index_array(faces, name: str, n_targets: int) -> np.ndarray:
    """(F, 3) integer indices into ``n_targets`` items, or an InputError (no wrap-around)."""
    arr = np.asarray(faces)
    if arr.size == 0:
        return np.zeros((0, 3), np.int64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name}: expected shape (F, 3), got {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        if not np.issubdtype(arr.dtype, np.number) or not np.all(np.isfinite(arr)) or not np.all(np.mod(arr, 1) == 0):
            raise InputError(f"{name}: expected integer indices, got dtype {arr.dtype}")
    arr = arr.astype(np.int64, copy=False)
    lo, hi = int(arr.min()), int(arr.max())
    if lo < 0 or hi >= n_targets:
        bad = np.argwhere((arr < 0) | (arr >= n_targets))[0]
        raise InputError(f"{name}: index {arr[tuple(bad)]} at face {bad[0]} is out of range [0, {n_targets})")
    return arr


def points(a, name: str, dim: int) -> np.ndarray:
    """(N, dim) finite float array, or an InputError."""
    try:
        arr = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an (N, {dim}) array of numbers") from None
    if arr.ndim == 1 and arr.size == dim:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InputError(f"{name}: expected shape (N, {dim}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: non-finite value (NaN or inf) at row {int(np.argmax(~np.isfinite(arr).all(1)))}")
    return arr
