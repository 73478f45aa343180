"""The Flow step: tissue flow of a projected movie as napari layers (no Qt widgets here).

:func:`flow_step` runs :func:`~napari_tissue_cartography.flow_movie` (every frame pair of a
Time-lapse result or a movie store) in a helper thread, yielding one progress message per
pair, and turns the result into layer data tuples:

* ``"<name> velocity 2D"``: Vectors on the map, ``(N, 2, 4)`` = (pair, Z plane, row, col)
  start and the image-plane direction (:func:`~napari_tissue_cartography.flow.velocity_to_pixels`:
  the tangential velocity in pixels per time unit), with the map layers' scale and translate,
  so the arrows lie on the movie's map; coloured by the 3D speed (µm per time unit);
* ``"<name> velocity 3D"``: Vectors on the surface, ``(N, 2, 4)`` = (pair, Z, Y, X) µm: each
  pair's positions and 3D velocity (scale 1, like the Surface layers);
* ``"<name> divergence"``, ``curl``, ``area rate``, ``normal velocity``: Image layers
  ``(T-1, 1, H, W)`` over the map (diverging colormap, contrast symmetric about 0);

pair k (frame k → k+1) is drawn at time k, so the time slider of the movie moves through the
pairs. The per-pair summary table (:func:`~napari_tissue_cartography.flow_movie`'s) comes back
with the layers; failed pairs and a low share of pixels with a velocity become warnings.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import InputError, InputWarning
from ..flow import METHODS
from ..types import Projection
from ._layers import _z_slab, projection_placement
from ._movie import movie_source

__all__ = ["FLOW_METHODS", "FLOW_MAPS", "flow_inputs", "flow_step", "flow_summary_text", "symmetric_limits",
           "flow_layer_suffixes", "show_flow_layers"]

#: the image-motion estimators, in the widget's order
FLOW_METHODS = METHODS

#: (array of flow_movie, layer suffix, unit kind): the map layers, in the layer list's order
FLOW_MAPS = (
    ("divergence", "divergence", "rate"),
    ("curl", "curl", "rate"),
    ("area_rate", "area rate", "rate"),
    ("normal_velocity", "normal velocity", "speed"),
)

#: metadata key of the flow layers: {"field": ..., "unit": ..., "table": DataFrame}
FLOW_KEY = "ntc_flow"

#: below this share of the layout with a velocity a pair gets a warning
_LOW_VALID = 0.5


def symmetric_limits(values, q: float = 99.0) -> tuple[float, float]:
    """(-m, m), m the ``q``-th percentile of |finite values| (1e-12 when there are none)."""
    a = np.abs(np.asarray(values, dtype=np.float64))
    a = a[np.isfinite(a)]
    m = float(np.percentile(a, q)) if a.size else 0.0
    m = m if m > 0 else 1e-12
    return (-m, m)


def flow_layer_suffixes(time_unit: str = "frame") -> list[str]:
    """The names of the flow layers after the prefix, with their units (``"divergence (1/min)"``, ...)."""
    unit = str(time_unit).strip() or "frame"
    units = {"rate": f"1/{unit}", "speed": f"µm/{unit}"}
    return [f"{label} ({units[kind]})" for _, label, kind in FLOW_MAPS] + ["velocity 2D", "velocity 3D"]


def show_flow_layers(viewer, layers) -> None:
    """Make a flow result visible: the first pair on the time slider, the divergence's colorbar."""
    if not layers:
        return
    if viewer.dims.ndim >= 4:
        viewer.dims.set_point(viewer.dims.ndim - 4, 0)  # the layers' first (pair) axis
    for lay in layers:
        if (lay.metadata or {}).get(FLOW_KEY, {}).get("field") == "divergence" and hasattr(lay, "colorbar"):
            lay.colorbar.visible = True


def flow_inputs(layer=None, store=None):
    """``(source, reference Projection, number of frames)`` of a movie layer or a store path.

    ``source`` is what :func:`~napari_tissue_cartography.flow_movie` takes: the store's path
    (a store path given, or a layer read from a movie store) or the per-frame Projections of
    a Time-lapse result. The reference (the first frame with a projection) places the layers.

    Raises
    ------
    InputError
        Neither given, the layer is not a movie (T ≥ 2 frames), or the store has no complete frame.
    """
    store = None if store in (None, "") else str(store)
    if store is not None:
        from ..io.zarr import COMPLETE, open_movie

        st = open_movie(store)
        done = np.flatnonzero(st.status() == COMPLETE)
        if done.size == 0:
            raise InputError(f"movie store: no frame of {store} is complete (run batch_project with resume=True)")
        return store, st.projection(int(done[0])), st.n_frames
    if layer is None:
        raise InputError("movie: choose a projected movie layer (Time-lapse result or movie store) or a movie store")
    src = movie_source(layer)
    if src is None:
        raise InputError(
            f"movie: layer {layer.name!r} is not a projected movie (a Time-lapse result or a movie store opened "
            "with this plugin); the flow needs at least 2 frames"
        )
    if isinstance(src, str):
        return flow_inputs(store=src)
    ref = next((p for p in src if isinstance(p, Projection)), None)
    if ref is None:
        raise InputError(f"movie: no frame of layer {layer.name!r} has a projection")
    return src, ref, len(src)


def _frame(source, k):
    if isinstance(source, str):
        from ..io.zarr import COMPLETE, open_movie

        st = open_movie(source)
        return st.projection(k) if int(st.status()[k]) == COMPLETE else None
    return source[k]


def _vectors(source, velocity, stride: int, n_pairs: int, px: float):
    """(2D data, 3D data, speeds) of every pair's velocity sampled every ``stride`` pixels."""
    from ..flow import velocity_to_pixels

    d2, d3, speed = [], [], []
    for k in range(n_pairs):
        v = np.asarray(velocity[k], dtype=np.float64)
        if not np.isfinite(v).any():
            continue  # a failed pair
        p = _frame(source, k)
        if p is None:
            continue
        a = velocity_to_pixels(p, v)
        vs, as_, pos = v[:, ::stride, ::stride], a[:, ::stride, ::stride], np.asarray(p.positions)[:, ::stride, ::stride]
        rr, cc = np.mgrid[0 : v.shape[1] : stride, 0 : v.shape[2] : stride]
        ok = np.all(np.isfinite(vs), 0) & np.all(np.isfinite(as_), 0) & np.all(np.isfinite(pos), 0)
        n = int(ok.sum())
        if n == 0:
            continue
        kk, zero = np.full(n, float(k)), np.zeros(n)
        d2.append(np.stack([np.column_stack([kk, zero, rr[ok], cc[ok]]),
                            np.column_stack([zero, zero, as_[0][ok], as_[1][ok]])], 1))
        d3.append(np.stack([np.column_stack([kk, pos[0][ok], pos[1][ok], pos[2][ok]]),
                            np.column_stack([zero, vs[0][ok], vs[1][ok], vs[2][ok]])], 1))
        speed.append(np.linalg.norm(vs[:, ok], axis=0))
    if not d2:
        return np.zeros((0, 2, 4)), np.zeros((0, 2, 4)), np.zeros(0)
    return np.concatenate(d2), np.concatenate(d3), np.concatenate(speed)


def flow_summary_text(table, unit: str) -> str:
    """The run's quality in words: pairs done / failed, mean speed, share with a velocity."""
    n = len(table)
    failed = int(table["error"].notna().sum()) if "error" in table else 0
    good = table[table["error"].isna()] if "error" in table else table
    if len(good) == 0:
        return f"{n} frame pairs, all failed (see the warnings)"
    return (f"{n} frame pairs ({failed} failed): mean speed {np.nanmean(good['mean_speed']):.3g} µm/{unit}, "
            f"mean divergence {np.nanmean(good['mean_divergence']):.3g} 1/{unit}, velocity on "
            f"{100 * np.nanmean(good['valid_fraction']):.0f} % of the layout")


def flow_step(source, *, reference: Projection, dt: float = 1.0, time_unit: str = "frame",
              method: str = "optical_flow", channel=0, margin=None, write: bool = False, stride: int | None = None,
              name: str = "flow", cancel=None, z_range=None):
    """Step generator of the Flow widget: yields progress messages, returns ``(layer tuples, table)``.

    Parameters
    ----------
    source : str or list of Projection
        A movie store path or a Time-lapse result's frames (:func:`flow_inputs`).
    reference : Projection
        A frame of the movie: the layers are placed like its map (scale, translate).
    dt : float
        Time between frames, in ``time_unit``; velocities are µm per ``time_unit``.
    time_unit : str
        The unit's name, for layer names, units and the table (e.g. ``"min"``).
    method, channel, margin
        As :func:`~napari_tissue_cartography.surface_velocity`.
    write : bool
        A store: write the flow into it (``flow_movie(write=True)``; replaces its earlier flow).
    stride : int, optional
        One arrow every ``stride`` pixels (default ``max(H, W) / 32``).
    name : str
        Prefix of the layer names.
    cancel : threading.Event, optional
        Checked before each pair (:class:`~napari_tissue_cartography.errors.Cancelled`).
    z_range : (float, float), optional
        The Z extent (µm) of the map's single plane (default the reference surface's), as
        the movie layer's.
    """
    from ..flow import flow_movie
    from ._timelapse_widget import _pump

    if method not in METHODS:
        raise InputError(f"method: expected one of {METHODS}, got {method!r}")
    unit = str(time_unit).strip() or "frame"
    h, w = reference.shape
    if stride is None or int(stride) <= 0:
        stride = max(1, int(round(max(h, w) / 32)))
    stride = int(stride)
    kw = {"channel": channel}
    if margin is not None:
        kw["margin"] = margin
    write = bool(write) and isinstance(source, str)
    yield f"tissue flow ({method}): the first frame pair"

    def job(put):
        return flow_movie(source, dt, method=method, write=write, cancel=cancel,
                          progress=lambda d, t, m: put(f"{m} ({d}/{t})"), **kw)

    table, arrays = yield from _pump(job, cancel)
    n_pairs = len(table)
    for row in table.to_dict("records"):
        err = row.get("error")
        if isinstance(err, str):
            warnings.warn(f"flow: frame pair {row['t0']}→{row['t1']} failed: {err}", InputWarning, stacklevel=2)
        elif row.get("valid_fraction", 1.0) < _LOW_VALID:
            warnings.warn(f"flow: frame pair {row['t0']}→{row['t1']} has a velocity on only "
                          f"{100 * row['valid_fraction']:.0f} % of the layout (seams, borders, a displacement "
                          "the texture cannot follow: try a smaller margin or another method)", InputWarning,
                          stacklevel=2)
    yield "making layers"
    px, y0, x0 = projection_placement(reference)
    zs, zt = _z_slab(reference, z_range)
    units = {"rate": f"1/{unit}", "speed": f"µm/{unit}"}
    tuples = []
    for (key, _, kind), label in zip(FLOW_MAPS, flow_layer_suffixes(unit)):
        arr = arrays[key]
        data = arr[:, None] if isinstance(arr, np.ndarray) else _lazy(arr)[:, None]
        lim = symmetric_limits(np.asarray(arr[: min(n_pairs, 8)]))
        meta = {FLOW_KEY: {"field": key, "unit": units[kind], "table": table, "dt": dt, "method": method}}
        tuples.append((data, dict(name=f"{name} {label}", colormap="PiYG", contrast_limits=lim,
                                  scale=(1.0, zs, px, px), translate=(0.0, zt, y0, x0), depiction="plane",
                                  opacity=0.7, blending="translucent", visible=key == "divergence",
                                  metadata=meta), "image"))
    d2, d3, speed = _vectors(source, arrays["velocity"], stride, n_pairs, px)
    med_px = float(np.median(np.linalg.norm(d2[:, 1], axis=1))) if len(d2) else 0.0
    med_um = float(np.median(speed)) if len(speed) else 0.0
    # the median arrow as long as 0.8 of the spacing between arrows (napari's `length` scales them)
    len2 = 0.8 * stride / med_px if med_px > 0 else 1.0
    len3 = 0.8 * stride * px / med_um if med_um > 0 else 1.0
    feats = {"speed": speed}
    vmeta = {FLOW_KEY: {"field": "velocity", "unit": units["speed"], "table": table, "dt": dt, "method": method,
                        "stride": stride}}
    common = dict(features=feats, edge_color="speed", edge_colormap="viridis", vector_style="arrow",
                  metadata=vmeta)
    tuples.append((d2, dict(name=f"{name} velocity 2D", length=len2, edge_width=max(0.3 * stride, 0.5),
                            scale=(1.0, zs, px, px), translate=(0.0, zt, y0, x0), **common), "vectors"))
    tuples.append((d3, dict(name=f"{name} velocity 3D", length=len3, edge_width=max(0.3 * stride * px, 0.2),
                            **common), "vectors"))
    return tuples, table


def _lazy(arr):
    """A store's zarr array as a dask array (one chunk per pair): layers read pairs when shown."""
    import dask.array as da

    return da.from_array(arr, chunks=(1,) + tuple(arr.shape[1:]))
