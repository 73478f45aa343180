"""Shared pieces of the volume readers: units, axis letters to (C, Z, Y, X), warnings, the
Volume made from a read array (docs/conventions.md)."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path


from ..errors import InputError, InputWarning
from ..types import Volume


# Length units -> µm. Keys are lower case; the micro sign (U+00B5), Greek mu (U+03BC) and
# ImageJ's literal "\u00B5m" escape all appear in real files.
_UNITS = {
    "m": 1e6, "meter": 1e6, "metre": 1e6,
    "cm": 1e4, "centimeter": 1e4,
    "mm": 1e3, "millimeter": 1e3, "millimetre": 1e3,
    "um": 1.0, "µm": 1.0, "μm": 1.0, "\\u00b5m": 1.0, "\\u03bcm": 1.0, "micron": 1.0,
    "microns": 1.0, "micrometer": 1.0, "micrometre": 1.0, "micrometers": 1.0, "micrometres": 1.0,
    "nm": 1e-3, "nanometer": 1e-3, "nanometre": 1e-3,
    "pm": 1e-6, "å": 1e-4, "angstrom": 1e-4, "a": 1e-4,
    "in": 25400.0, "inch": 25400.0,
}  # fmt: skip

_MAGIC_TIF = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")
_MAGIC_H5 = b"\x89HDF\r\n\x1a\n"
_MAGIC_NPY = b"\x93NUMPY"


def _warn(msg: str) -> None:
    """An :class:`InputWarning` attributed to the caller of the public reader (the helpers
    that warn sit at different depths below read_volume / read_ilastik, in the modules of
    this io package)."""
    import os

    here = os.path.dirname(__file__)
    level, f = 1, sys._getframe(0)
    while f is not None and os.path.dirname(f.f_code.co_filename) == here:
        f = f.f_back
        level += 1
    warnings.warn(msg, InputWarning, stacklevel=level)


def unit_to_um(unit) -> float | None:
    """µm per ``unit`` (e.g. ``"nm"`` -> 0.001, ``"micron"`` -> 1), or None if unknown."""
    if unit is None:
        return None
    if isinstance(unit, bytes):
        unit = unit.decode("utf-8", "replace")
    u = str(unit).strip().lower().replace("\x00", "")
    return _UNITS.get(u)


# -- axes ---------------------------------------------------------------------------------------


def _axes_to_czyx(arr, axes: str, path, t=None, where: str = "image"):
    """Rearrange ``arr`` with axis letters ``axes`` (tifffile codes) to (C, Z, Y, X).

    Unknown axes (tifffile's ``Q`` and ``I``) of size > 1 are resolved only where unambiguous:
    one becomes Z (or C when Z is known); two become (Z, C) with C the clearly smaller one.
    Returns the array (a view where possible) and the final axes of the source, for messages.
    """
    axes = axes.upper()
    if len(axes) != arr.ndim:
        raise InputError(f"{path}: axes {axes!r} do not match the {arr.ndim}D {where} of shape {tuple(arr.shape)}")
    shape = dict(zip(range(arr.ndim), arr.shape))
    letters = list(axes)
    # Drop singleton axes other than Y and X (keeps Z / C of size 1 where named).
    index: list = []
    kept: list[str] = []
    for i, a in enumerate(letters):
        if shape[i] == 1 and a not in "YXZC":
            index.append(0)
        else:
            index.append(slice(None))
            kept.append(a)
    arr = arr[tuple(index)]
    letters = kept
    if len(set(a for a in letters if a not in "QI")) != len([a for a in letters if a not in "QI"]):
        raise InputError(f"{path}: repeated axis letter in {axes!r}")
    unknown = [i for i, a in enumerate(letters) if a in "QI"]
    if unknown:
        known = set(letters) - {"Q", "I"}
        sizes = [arr.shape[i] for i in unknown]
        hint = "pass axes= (a string such as 'ZCYX' or 'TZCYX', one letter per axis)"
        if len(unknown) == 1:
            letters[unknown[0]] = "Z" if "Z" not in known else ("C" if "C" not in known and "S" not in known else "?")
        elif len(unknown) == 2 and not ({"Z", "C", "S"} & known):
            a, b = sizes
            if min(a, b) <= 8 and min(a, b) * 2 <= max(a, b):
                small = 0 if a < b else 1
                letters[unknown[small]] = "C"
                letters[unknown[1 - small]] = "Z"
                _warn(
                    f"{path}: no axis metadata; read the axes of shape {tuple(arr.shape)} as "
                    f"{''.join(letters)} (channels = the small axis); {hint} to override"
                )
            else:
                letters = ["?"] * len(letters)
        else:
            letters = ["?"] * len(letters)
        if "?" in letters:
            raise InputError(
                f"{path}: {arr.ndim}D {where} of shape {tuple(arr.shape)} has no axis metadata "
                f"(axes {axes!r}), so its channel / z / time axes are ambiguous; {hint}"
            )
    if "Y" not in letters or "X" not in letters:
        raise InputError(f"{path}: the {where} (axes {axes!r}) has no Y and X axes")
    if "T" in letters:
        ti = letters.index("T")
        nt = arr.shape[ti]
        if t is None:
            raise InputError(
                f"{path}: the {where} has a time axis with {nt} frames; pass t= (0 to {nt - 1}) to choose one"
            )
        if not -nt <= int(t) < nt:
            raise InputError(f"{path}: t={t} out of range for {nt} frames")
        arr = arr[(slice(None),) * ti + (int(t),)]
        letters.pop(ti)
    elif t not in (None, 0):
        raise InputError(f"{path}: t={t} given, but the {where} has no time axis")
    other = [a for a in letters if a not in "ZCYXS"]
    if other:
        i = letters.index(other[0])
        raise InputError(
            f"{path}: unsupported axis {other[0]!r} of size {arr.shape[i]} in {''.join(letters)}; "
            "pass axes= to name it (T, Z, C, Y, X or S)"
        )
    # Samples (RGB) are channels; with both C and S, channels run C-major.
    if "S" in letters:
        if "C" in letters:
            ci, si = letters.index("C"), letters.index("S")
            order = [i for i in range(len(letters)) if i not in (ci, si)]
            arr = arr.transpose(order + [ci, si])
            letters = [letters[i] for i in order] + ["C", "S"]
            arr = arr.reshape(arr.shape[:-2] + (arr.shape[-2] * arr.shape[-1],))
            letters = letters[:-2] + ["C"]
        else:
            letters[letters.index("S")] = "C"
    for a in "ZC":
        if a not in letters:
            arr = arr[None]
            letters.insert(0, a)
    return arr.transpose([letters.index(a) for a in "CZYX"])


def _check_axes(axes):
    """``axes=`` as given by the caller: None or a string of distinct letters from TZCYXS."""
    if axes is None:
        return None
    if not isinstance(axes, str) or not axes:
        raise InputError(f"axes: expected a string of axis letters such as 'ZCYX', got {axes!r}")
    up = axes.upper()
    bad = sorted(set(up) - set("TZCYXS"))
    if bad:
        raise InputError(
            f"axes: unknown letter(s) {''.join(bad)!r} in {axes!r}; expected letters from T, Z, C, Y, X, S "
            "(S = RGB samples), one per stored axis"
        )
    if len(set(up)) != len(up):
        raise InputError(f"axes: repeated letter in {axes!r}")
    return up


def _volume(p: Path, arr, sp, names) -> Volume:
    """The Volume, with the file named in any complaint about its data (empty, complex...)."""
    from .._validate import volume_array

    try:
        volume_array(arr, "data")
        return Volume(arr, sp, names, path=str(p))
    except InputError as exc:
        raise InputError(f"{p}: {exc}") from None


# -- tif ----------------------------------------------------------------------------------------
