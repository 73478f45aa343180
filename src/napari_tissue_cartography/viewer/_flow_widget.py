"""Flow dock widget (Plugins ▸ Tissue Cartography ▸ 12 Tissue flow).

A projected movie (a Time-lapse result, or a movie store opened with the plugin's reader or
named by its path) → :func:`~._flow_steps.flow_step` in a worker (one progress step per frame
pair, Cancel between pairs) → velocity Vectors on the map (2D) and on the surface (3D),
divergence / curl / area-rate / normal-velocity map layers, and the per-pair summary table
in the widget. Units follow the time unit typed in (velocities µm per unit, rates 1 per unit).
"""

from __future__ import annotations

import threading

import numpy as np
from magicgui.widgets import CheckBox, ComboBox, FloatSpinBox, Label, LineEdit, PushButton, SpinBox, Table

from ..errors import InputError
from ._base import _StepWidget, new_base_name, status_label
from ._flow_steps import (
    FLOW_METHODS,
    flow_inputs,
    flow_layer_suffixes,
    flow_step,
    flow_summary_text,
    show_flow_layers,
)
from ._movie import movie_frames

__all__ = ["FlowWidget", "TABLE_COLUMNS"]

#: (column of flow_movie's table, header; "{u}" is the time unit)
TABLE_COLUMNS = (
    ("pair", "pair"),
    ("mean_speed", "mean speed (µm/{u})"),
    ("mean_divergence", "mean div (1/{u})"),
    ("mean_abs_curl", "mean |curl| (1/{u})"),
    ("mean_normal_velocity", "mean v_n (µm/{u})"),
    ("mean_area_rate", "mean area rate (1/{u})"),
    ("valid_fraction", "with velocity"),
    ("error", "error"),
)


def _is_movie(layer) -> bool:
    frames = movie_frames(layer)
    return frames is not None and len(frames) >= 2


class FlowWidget(_StepWidget):
    """Tissue flow of a projected movie: velocities, divergence, curl, area rate, per-pair table."""

    what = "tissue flow"

    def __init__(self, napari_viewer):
        super().__init__(napari_viewer)
        self.movie_box = self._layer_box("projected movie", ("image",), optional=True, pred=_is_movie)
        self.store = LineEdit(label="or movie store", value="",
                              tooltip="path of a NAME.ome.zarr movie store (used instead of the layer when set)")
        self.method = ComboBox(label="method", choices=list(FLOW_METHODS), value="optical_flow",
                               tooltip="optical_flow: TV-L1; ilk: Lucas-Kanade (faster); piv: OpenPIV windows")
        self.channel = SpinBox(label="channel", value=0, min=0, max=63)
        self.dt = FloatSpinBox(label="time between frames", value=1.0, min=1e-6, max=1e6, step=0.5)
        self.time_unit = LineEdit(label="time unit", value="min")
        self.margin = LineEdit(label="margin (px)", value="auto",
                               tooltip="pixels next to the layout's border or a seam left out; 'auto' or a number")
        self.stride = SpinBox(label="arrow every (px)", value=0, min=0, max=512,
                              tooltip="0: one arrow every max(H, W)/32 pixels")
        self.write = CheckBox(value=False, text="write the flow into the movie store (replaces its earlier flow)")
        self.name = LineEdit(label="name", value="flow")
        self.run_button = PushButton(text="Compute flow")
        self.run_button.changed.connect(self.run)
        self.summary = status_label()
        self.table_view = Table(value={h.format(u="min"): [] for _, h in TABLE_COLUMNS})
        self.table_view.native.setMinimumHeight(160)
        self._busy_buttons = [self.run_button]
        self._event = None
        self.table = None
        self.layers_made: list = []
        self.extend([self.movie_box, self.store, self.method, self.channel, self.dt, self.time_unit, self.margin,
                     self.stride, self.write, self.name, self.run_button, self._cancel, self._status,
                     Label(value="per frame pair (area-weighted means):"), self.summary, self.table_view])

    def _margin(self):
        text = self.margin.value.strip().lower()
        if text in ("", "auto"):
            return None
        try:
            m = int(text)
        except ValueError:
            raise InputError(f"margin: expected 'auto' or a whole number of pixels ≥ 0, got {text!r}") from None
        if m < 0:
            raise InputError(f"margin: expected 'auto' or a whole number of pixels ≥ 0, got {m}")
        return m

    def run(self, _=None):
        """Compute the flow of the chosen movie (in a worker); returns the worker (None on bad input)."""
        if self.worker is not None:
            return None
        try:
            source, ref, n = flow_inputs(self.movie_box.value, self.store.value.strip() or None)
            margin = self._margin()
            layer = self.movie_box.value
            z_range = None
            if layer is not None and not self.store.value.strip():
                # the map layers span the movie layer's Z plane (it may be the volume's extent)
                sc, tr = np.asarray(layer.scale, float), np.asarray(layer.translate, float)
                z_range = (tr[-3] - sc[-3] / 2, tr[-3] + sc[-3] / 2)
            self._unit = self.time_unit.value.strip() or "frame"
            name = new_base_name(self.viewer, self.name.value.strip() or "flow", flow_layer_suffixes(self._unit))
        except InputError as exc:
            self._fail(exc)
            return None
        self._event = threading.Event()
        return self._run(flow_step, source, reference=ref, dt=float(self.dt.value), time_unit=self._unit,
                         method=self.method.value, channel=int(self.channel.value), margin=margin,
                         write=bool(self.write.value), stride=int(self.stride.value) or None, name=name,
                         cancel=self._event, z_range=z_range, on_done=self._done, total=n + 1)

    def cancel(self, _=None):
        """Stop before the next frame pair; nothing is added (a store keeps the pairs written)."""
        if self._event is not None:
            self._event.set()
        super().cancel()

    def _show_table(self, table):
        self.table = table
        u = self._unit

        def cell(v):
            if isinstance(v, (float, np.floating)):
                return "" if not np.isfinite(v) else float(f"{float(v):.4g}")
            return v if isinstance(v, (int, str, np.integer)) else ("" if v is None else str(v))

        cols = {}
        for key, head in TABLE_COLUMNS:
            if key not in table:
                continue
            vals = list(table[key])
            if key == "pair":
                vals = [f"{int(a)}→{int(b)}" for a, b in zip(table["t0"], table["t1"])]
            elif key == "valid_fraction":
                vals = ["" if not np.isfinite(x) else f"{100 * x:.0f} %" for x in vals]
            cols[head.format(u=u)] = [cell(v) for v in vals]
        self.table_view.value = cols
        tv = self.table_view.native
        tv.resizeColumnsToContents()
        rows_h = sum(tv.rowHeight(i) for i in range(min(len(table), 20)))
        tv.setMinimumHeight(min(max(160, rows_h + tv.horizontalHeader().height() + 24), 600))
        self.summary.value = flow_summary_text(table, u)

    def _done(self, result):
        tuples, table = result
        self._show_table(table)
        self.layers_made = self._add(tuples)
        show_flow_layers(self.viewer, self.layers_made)
