"""PNG textures of a projection, for Blender (and any tool that reads an OBJ's UV texture).

One grey-value PNG per channel and layer, ``<stem>_<channel>.png`` (one layer) or
``<stem>_<channel>_l<k>.png`` (layer ``k`` of several). Used by
:func:`~napari_tissue_cartography.write_projection` with ``png=True``.

Orientation. The PNG is the projection's (H, W) image as it is: row 0 is the top of the
picture and ``v = 1``, columns go along ``u`` (docs/conventions.md). This is how Blender, the
OBJ / MTL convention and trimesh map an image onto UV coordinates (image top at ``v = 1``,
``u = 0`` at the left edge), so the texture lands on the mesh where the projection was
sampled. With ``grid="btc"`` pixel (i, j) is at ``u = j / (W - 1)``, ``v = 1 - i / (H - 1)``,
exactly trimesh's (and Blender's nearest-pixel) lookup; with the default ``grid="center"``
pixel centres are at ``u = (j + 0.5) / W``, ``v = 1 - (i + 0.5) / H``, which is how Blender
places the pixels of an image (linear interpolation between pixel centres).

Intensity scaling (documented in the sidecar JSON, ``png_textures``). For each channel, one
linear map for all its layers (so layers compare): ``vmin`` / ``vmax`` are the given
``limits`` or the ``percentiles`` (default 0.5 and 99.5 %) of the channel's finite values;
``value = round(clip((x - vmin) / (vmax - vmin), 0, 1) * (2**bits - 1))``. Pixels outside the
UV layout or the volume (NaN) are 0.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .._validate import as_finite_real
from ..errors import InputError, InputWarning

__all__ = ["texture_images", "texture_paths", "write_png"]

SCALING = ("value = round(clip((x - vmin) / (vmax - vmin), 0, 1) * (2**bits - 1)); NaN -> 0; "
           "row 0 is v = 1, columns along u (Blender / OBJ texture orientation)")


def _channel_tags(names, n: int) -> list[str]:
    tags = []
    for k in range(n):
        raw = str(names[k]) if names is not None and k < len(names) else ""
        t = re.sub(r"[^A-Za-z0-9._-]+", "_", raw).strip("._") or f"c{k}"
        tags.append(t if t not in tags else f"{t}_{k}")
    return tags


def texture_paths(projection, stem: Path) -> list[tuple[Path, int, int]]:
    """``(path, channel, layer)`` of each PNG for a projection written at ``stem``."""
    c, nl = projection.data.shape[:2]
    tags = _channel_tags(projection.channel_names, c)
    out = []
    for ch in range(c):
        for la in range(nl):
            name = f"{stem.name}_{tags[ch]}" + (f"_l{la}" if nl > 1 else "") + ".png"
            out.append((stem.with_name(name), ch, la))
    return out


def _check_options(bits, percentiles, limits):
    if bits not in (8, 16) or isinstance(bits, bool):
        raise InputError(f"png_bits: expected 8 or 16, got {bits!r}")
    if limits is not None:
        try:
            lo, hi = limits
        except (TypeError, ValueError):
            raise InputError(f"png_limits: expected (vmin, vmax), got {limits!r}") from None
        lo = as_finite_real(lo, "png_limits", "finite numbers (vmin, vmax)")
        hi = as_finite_real(hi, "png_limits", "finite numbers (vmin, vmax)")
        if not hi > lo:
            raise InputError(f"png_limits: expected vmin < vmax, got ({lo}, {hi})")
        return None, (lo, hi)
    try:
        lo, hi = (float(q) for q in percentiles)
    except (TypeError, ValueError):
        raise InputError(f"png_percentiles: expected two percentiles (lo, hi), got {percentiles!r}") from None
    if not (0 <= lo < hi <= 100):
        raise InputError(f"png_percentiles: expected 0 <= lo < hi <= 100, got ({lo}, {hi})")
    return (lo, hi), None


def texture_images(projection, stem: Path, *, bits: int = 8, percentiles=(0.5, 99.5), limits=None):
    """The PNG images of a projection: a list of dicts with ``path``, ``channel``, ``layer``,
    ``offset_um``, ``image`` ((H, W) uint8 / uint16), ``vmin``, ``vmax``, ``bits`` (see the
    module docstring for the scaling)."""
    import warnings

    pct, lim = _check_options(bits, percentiles, limits)
    dtype = np.uint8 if bits == 8 else np.uint16
    top = float(np.iinfo(dtype).max)
    spans = {}
    for ch in range(projection.data.shape[0]):
        vals = projection.data[ch]
        if lim is not None:
            spans[ch] = lim
            continue
        fin = vals[np.isfinite(vals)]
        if fin.size == 0:
            spans[ch] = (0.0, 1.0)
            continue
        lo, hi = (float(q) for q in np.percentile(fin, pct))
        if not hi > lo:
            warnings.warn(f"projection: channel {ch} is constant ({lo:g}) between the percentiles; "
                          "its PNG is black inside the layout", InputWarning, stacklevel=3)
            hi = lo + 1.0
        spans[ch] = (lo, hi)
    out = []
    for path, ch, la in texture_paths(projection, stem):
        lo, hi = spans[ch]
        x = projection.data[ch, la].astype(np.float64)
        img = np.clip((x - lo) / (hi - lo), 0, 1) * top
        img = np.where(np.isfinite(img), np.rint(img), 0).astype(dtype)
        out.append({"path": path, "channel": ch, "layer": la, "offset_um": float(projection.offsets[la]),
                    "image": img, "vmin": lo, "vmax": hi, "bits": bits})
    return out


def write_png(path, image: np.ndarray) -> None:
    """Write a (H, W) uint8 or uint16 array as a grey PNG (8 or 16 bit), row 0 at the top."""
    from PIL import Image

    a = np.ascontiguousarray(image)
    im = Image.fromarray(a if a.dtype == np.uint8 else a.astype("<u2"))  # "L" or "I;16"
    with open(path, "wb") as fh:  # the temporary name has no .png suffix: say the format
        im.save(fh, format="PNG")
