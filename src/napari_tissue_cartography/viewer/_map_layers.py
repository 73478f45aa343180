"""Layers of a projection's per-pixel maps: the best-focus choice of a ``reduce="best_focus"``
projection and the maps of ``metadata["maps"]`` (curvature, thickness) read back from files."""

from __future__ import annotations

import numpy as np

from ..types import Projection
from ._layers import PROJECTION_KEY, _finite_limits, projection_placement

__all__ = ["best_focus_tuple", "saved_map_tuples"]


def best_focus_tuple(projection: Projection, name: str = "projection") -> tuple:
    """The best-focus choice of a ``reduce="best_focus"`` projection as an Image layer tuple.

    Per pixel, the normal offset (µm) of the layer chosen
    (``metadata["layer_offsets_um"][metadata["best_focus_layer"]]``), NaN where no layer had
    data; (H, W) for one channel, else (C, H, W). Placed over the projection (same scale and
    translate as its positions layer); ``metadata["ntc_field"] = "best_focus"``.
    """
    idx = np.asarray(projection.metadata["best_focus_layer"])
    offs = np.asarray(projection.metadata.get("layer_offsets_um", projection.offsets), dtype=np.float32)
    um = np.where(idx >= 0, offs[np.clip(idx, 0, len(offs) - 1)], np.nan).astype(np.float32)
    px, y0, x0 = projection_placement(projection)
    if um.shape[0] == 1:
        um, scale, translate = um[0], (px, px), (y0, x0)
    else:
        scale, translate = (1.0, px, px), (0.0, y0, x0)
    lim = (float(offs.min()), float(offs.max())) if offs.max() > offs.min() else (float(offs[0]) - 1, float(offs[0]) + 1)
    return (um, dict(name=f"{name} best focus", colormap="turbo", contrast_limits=lim, scale=scale,
                     translate=translate, metadata={PROJECTION_KEY: projection, "ntc_field": "best_focus",
                                                    "units": "µm (normal offset of the sharpest layer)"}),
            "image")


def saved_map_tuples(projection: Projection, name: str = "projection") -> list[tuple]:
    """Image layer tuples of the per-pixel maps a projection carries (read back from its files):
    the best-focus choice (:func:`best_focus_tuple`) and each ``metadata["maps"]`` image
    (``"<name> <map> map"``, hidden), placed over the projection."""
    meta = projection.metadata or {}
    out = []
    if isinstance(meta.get("best_focus_layer"), np.ndarray):
        out.append(best_focus_tuple(projection, name=name))
    px, y0, x0 = projection_placement(projection)
    for key, img in (meta.get("maps") or {}).items():
        img = np.asarray(img, np.float32)
        lead = (1.0,) * (img.ndim - 2)
        out.append((img, dict(name=f"{name} {str(key).replace('_', ' ')} map", colormap="viridis",
                              contrast_limits=_finite_limits(img), scale=(*lead, px, px),
                              translate=(*(0.0,) * len(lead), y0, x0), visible=False,
                              metadata={PROJECTION_KEY: projection, "ntc_field": str(key), "ntc_map": str(key)}),
                    "image"))
    return out
