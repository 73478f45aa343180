"""The tissue steps of the mesh widget: height maps (with a preview of the height field) and
snapping a surface onto the signal. Generator steps like those of :mod:`._steps` (they yield
progress, return layer data tuples and never touch a viewer)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..types import Mesh, Volume
from ._layers import mesh_to_surface_tuple

__all__ = ["HEIGHT_METHODS", "REFINE_TARGETS", "height_preview_step", "height_mesh_step", "refine_step",
           "refine_text"]

#: widget words → :func:`~napari_tissue_cartography.height_map` methods
HEIGHT_METHODS = {"local mean maximum": "max_mean", "local std maximum": "max_std",
                  "threshold crossing": "threshold"}
#: widget words → :func:`~napari_tissue_cartography.refine_to_signal` targets
REFINE_TARGETS = {"intensity maximum": "max", "edge": "edge", "falling edge (bright inside)": "falling_edge",
                  "rising edge": "rising_edge"}


def _height_kwargs(method: str, axis: int, channel, sigma_um, bin: int, median: int,  # noqa: A002
                   smoothness: float, threshold, from_end: str, min_contrast: float) -> dict:
    if method not in HEIGHT_METHODS and method not in HEIGHT_METHODS.values():
        raise InputError(f"method: expected one of {tuple(HEIGHT_METHODS)}, got {method!r}")
    return dict(axis=int(axis), method=HEIGHT_METHODS.get(method, method), channel=channel,
                sigma_um=sigma_um or None, bin=int(bin), median=int(median), smoothness=float(smoothness),
                threshold=threshold, from_end=from_end, min_contrast=float(min_contrast))


def height_preview_step(volume: Volume, *, method: str = "local std maximum", axis: int = 0, channel=0,
                        sigma_um=None, bin: int = 1, median: int = 3, smoothness: float = 0.0,  # noqa: A002
                        threshold=None, from_end: str = "low", min_contrast: float = 0.0,
                        name: str = "height field"):
    """Step: the height field of :func:`~napari_tissue_cartography.height_map` → an Image layer.

    The (Hb, Wb) image holds, per binned column, the position of the signal along ``axis`` in
    µm (NaN where a column was dropped), placed over the two other axes (block centres, µm):
    seen along Z (``axis=0``) it lies over the volume's (Y, X) plane in 2D.
    """
    from ..surface import height_map

    kw = _height_kwargs(method, axis, channel, sigma_um, bin, median, smoothness, threshold, from_end, min_contrast)
    yield "height field"
    _, info = height_map(volume, **kw, return_info=True)
    h = np.asarray(info["height"], np.float32)
    rows, cols = np.asarray(info["rows_um"], float), np.asarray(info["cols_um"], float)
    step_r = float(rows[1] - rows[0]) if rows.size > 1 else 1.0
    step_c = float(cols[1] - cols[0]) if cols.size > 1 else 1.0
    fin = h[np.isfinite(h)]
    lim = (float(fin.min()), float(max(fin.max(), fin.min() + 1e-6))) if fin.size else (0.0, 1.0)
    meta = {"ntc_height_field": kw, "units": f"µm along axis {kw['axis']}",
            "ntc_kept_fraction": float(np.mean(info["kept"]))}
    return [(h, dict(name=name, colormap="viridis", contrast_limits=lim, scale=(step_r, step_c),
                     translate=(float(rows[0]), float(cols[0])), metadata=meta), "image")]


def height_mesh_step(volume: Volume, *, method: str = "local std maximum", axis: int = 0, channel=0,
                     sigma_um=None, bin: int = 1, median: int = 3, smoothness: float = 0.0,  # noqa: A002
                     threshold=None, from_end: str = "low", min_contrast: float = 0.0, facing: str = "+",
                     name: str = "height map surface", history: list | None = None, inputs=()):
    """Step: an open surface from the height field, with its UV map along ``axis`` (ready to
    project) → a Surface layer tuple with ``metadata["ntc_quality"]``."""
    from ..surface import height_map, mesh_quality
    from ._steps import HISTORY_KEY, extend_history, mesh_quality_warnings, _warn

    kw = _height_kwargs(method, axis, channel, sigma_um, bin, median, smoothness, threshold, from_end, min_contrast)
    yield "height map"
    mesh = height_map(volume, **kw, facing=facing)
    mesh.name = name
    yield "checking quality"
    q = {k: v for k, v in mesh_quality(mesh).items() if not isinstance(v, np.ndarray)}
    for w in mesh_quality_warnings(q):
        _warn(f"{name}: {w}")
    rec = dict(step="height_map", input=list(inputs), name=name, **{k: v for k, v in kw.items()}, facing=facing)
    meta = {"ntc_params": dict(kw, facing=facing), "ntc_quality": q, "ntc_uv_method": f"height map (axis {kw['axis']})",
            HISTORY_KEY: extend_history(history, rec)}
    return [mesh_to_surface_tuple(mesh, name, metadata=meta)]


def refine_text(before: Mesh, after: Mesh) -> str:
    """How far the surface moved, in words."""
    d = np.linalg.norm(after.vertices - before.vertices, axis=1)
    return (f"snapped to the signal: vertices moved {float(np.mean(d)):.2f} µm on average "
            f"(95% within {float(np.percentile(d, 95)):.2f} µm, at most {float(d.max()):.2f} µm)")


def refine_step(mesh: Mesh, volume: Volume, *, search_um: float = 3.0, target: str = "intensity maximum",
                smoothness: float = 2.0, iterations: int = 2, sigma_um=None, channel=0, min_contrast: float = 0.1,
                name: str = "surface snapped", metadata: dict | None = None, surface_name: str | None = None,
                images=()):
    """Step: :func:`~napari_tissue_cartography.refine_to_signal` (same faces and UV) → a Surface
    layer tuple; ``metadata["ntc_refine"]`` holds the settings and the displacement summary."""
    from ..surface import mesh_quality, refine_to_signal
    from ._steps import HISTORY_KEY, extend_history

    if target not in REFINE_TARGETS and target not in REFINE_TARGETS.values():
        raise InputError(f"target: expected one of {tuple(REFINE_TARGETS)}, got {target!r}")
    kw = dict(search_um=search_um, target=REFINE_TARGETS.get(target, target), smoothness=smoothness,
              iterations=int(iterations), sigma_um=sigma_um or None, channel=channel, min_contrast=min_contrast)
    yield f"snapping {mesh.n_vertices} vertices onto the signal (±{search_um:g} µm)"
    out = refine_to_signal(mesh, volume, **kw)
    out.name = name
    yield "checking quality"
    meta = {k: v for k, v in (metadata or {}).items() if k not in ("ntc_mesh", "ntc_new_to_old")}
    d = np.linalg.norm(out.vertices - mesh.vertices, axis=1)
    meta["ntc_refine"] = dict(kw, mean_move_um=float(d.mean()), max_move_um=float(d.max()))
    meta["ntc_refine_text"] = refine_text(mesh, out)
    meta["ntc_quality"] = {k: v for k, v in mesh_quality(out).items() if not isinstance(v, np.ndarray)}
    meta[HISTORY_KEY] = extend_history(meta.get(HISTORY_KEY), dict(
        step="refine_to_signal", input=surface_name or mesh.name or "surface", images=list(images), name=name, **kw))
    return [mesh_to_surface_tuple(out, name, metadata=meta)]
