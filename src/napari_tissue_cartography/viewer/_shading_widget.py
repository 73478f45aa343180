"""Shade a surface layer with the volume's values (live).

A thin widget over :mod:`._steps` (see :mod:`._base`)."""

from __future__ import annotations

import re
import warnings

import numpy as np
from magicgui.widgets import (
    CheckBox,
    FloatSlider,
    PushButton,
)
from napari.utils.notifications import show_error

from ..errors import EXPECTED_ERRORS, InputError
from . import _api as api
from . import _steps as s
from ._base import _StepWidget
from ._layers import (
    PROJECTION_KEY,
    _unwrap,
    layer_kind,
    layers_to_volume,
    surface_to_mesh,
)
from ._worker import warning_message

LIVE_SYNC_VERTICES = 300_000


def _set_vertex_values(layer, values: np.ndarray) -> None:
    """New ``vertex_values`` of the same shape for a Surface layer, redrawn without the rest.

    The public setter also recomputes the layer's extent, which makes the viewer recompute
    its dims for every layer (three quarters of a slider step's time): values of the same
    shape change neither, so only the displayed slice is refreshed (napari's private
    ``_vertex_values``; the public setter where that is missing)."""
    old = getattr(layer, "_vertex_values", None)
    if old is not None and np.shape(old) == np.shape(values):
        layer._vertex_values = values
        try:
            layer.refresh(extent=False, thumbnail=False, highlight=False)
            return
        except TypeError:  # an older napari's refresh() without these keywords
            pass
    layer.vertex_values = values


class ShadingWidget(_StepWidget):
    """Intensity at a chosen offset along the normals, shown on the surface (no UV needed);
    refreshed live while the offset slider moves.

    The first shading (and every press of Shade) makes the "<surface> shading" layer in a
    worker. A slider step after that only resamples the intensities and sets the
    ``vertex_values`` of that same layer (no new layer, no normals or seams recomputed, the
    contrast limits as they are), on the GUI thread: a slider step takes milliseconds.

    While the slider moves, an error (bad layers, a failed sampling) is notified once, not
    once per slider step: a repeat of the last error is shown only in the status line, until
    the image or surface choice changes, a shading succeeds or Shade is pressed.
    """

    what = "Vertex shading"

    def __init__(self, napari_viewer):
        super().__init__(napari_viewer, labels=True)
        self.image = self._layer_box("image", ("image",),
                                     pred=lambda lay: PROJECTION_KEY not in (lay.metadata or {}))
        self.surface = self._layer_box("surface", ("surface",))
        self.offset = FloatSlider(label="offset µm", value=0.0, min=-20.0, max=20.0, step=0.5)
        self.live = CheckBox(text="live", value=True)
        self.shade_button = PushButton(text="Shade")
        self.shade_button.changed.connect(self.shade)
        self.offset.changed.connect(self._offset_changed)
        self.image.changed.connect(self._inputs_changed)
        self.surface.changed.connect(self._inputs_changed)
        self._pending = False
        self._last_error: str | None = None  # the error last notified (live repeats are dropped)
        self._live_state: dict | None = None  # what a slider step resamples in place (see _live_target)
        self._busy_buttons = [self.shade_button]
        self.extend([self.image, self.surface, self.offset, self.live, self.shade_button, self._cancel,
                     self._status])

    def _offset_changed(self, _=None):
        if not self.live.value:
            return
        if self.worker is not None:
            self._pending = True  # rerun with the latest offset when this one finishes
            return
        if self.shade_in_place(float(self.offset.value)):
            return
        self.shade(live=True)

    def _inputs_changed(self, _=None):
        self._last_error = None  # another problem, if any: notify it again

    def _live_target(self) -> dict | None:
        """The state of the last shading when a slider step can update its layer in place:
        the same image and surface are chosen, neither was changed (data, placement), the
        shading layer is still in the viewer with its vertices; else None."""
        st = self._live_state
        if st is None:
            return None
        img, surf, lay = _unwrap(self.image.value), _unwrap(self.surface.value), st["layer"]
        if img is not st["image"] or surf is not st["surface"]:
            return None
        if not any(_unwrap(x) is lay for x in self.viewer.layers):
            return None
        if img.data is not st["image_data"] or surf.vertices is not st["vertices"] or lay.vertices is not st["shown"]:
            return None
        for a, b in ((img.scale, st["image_scale"]), (img.translate, st["image_translate"]),
                     (surf.scale, st["surface_scale"]), (surf.translate, st["surface_translate"])):
            if not np.array_equal(np.asarray(a), b):
                return None
        return st

    def shade_in_place(self, offset: float) -> bool:
        """Resample at ``offset`` µm into the existing shading layer's ``vertex_values``.

        Returns False (nothing done) when there is no such layer to update (see
        :meth:`_live_target`) or the mesh is too big for the GUI thread; :meth:`shade` then
        makes the layer."""
        st = self._live_target()
        if st is None or st["mesh"].n_vertices > LIVE_SYNC_VERTICES:
            return False
        from .._project import project_vertices

        try:
            with warnings.catch_warnings(record=True) as rec:
                warnings.simplefilter("always")
                vals = project_vertices(st["volume"], st["mesh"], offsets=(float(offset),), channels=[st["channel"]])
        except EXPECTED_ERRORS as exc:
            self._fail(exc)
            return True
        lay = st["layer"]
        v = vals[0, 0]
        # NaN (outside the volume) shows as the lowest colour, as when the layer was made
        np.copyto(v, np.float32(lay.contrast_limits[0]), where=~np.isfinite(v))
        lay.metadata["ntc_offset"] = float(offset)
        _set_vertex_values(lay, v)
        msgs = [warning_message(w.message) for w in rec if not issubclass(w.category, DeprecationWarning)]
        if msgs:
            # once, not once per slider step (the message names the offset: compare without numbers)
            key = re.sub(r"-?\d+(\.\d+)?", "#", msgs[0])
            if key != self._last_error:
                self._last_error = key
                self._warn(msgs[0])
            else:
                self._status.value = f"warning: {msgs[0]}"[:300]
        else:
            self._last_error = None
            self._status.value = f"{self.what}: offset {float(offset):g} µm"
        return True

    def _remember(self, img, surf, layer, vol, mesh, channel: int):
        img, surf, layer = _unwrap(img), _unwrap(surf), _unwrap(layer)
        if getattr(img, "ndim", 0) != 3 or layer_kind(layer) != "surface":
            self._live_state = None  # a time-lapse frame may change under the slider: no shortcut
            return
        self._live_state = dict(
            image=img, surface=surf, layer=layer, volume=vol, mesh=mesh, channel=int(channel),
            image_data=img.data, vertices=surf.vertices, shown=layer.vertices,
            image_scale=np.array(img.scale), image_translate=np.array(img.translate),
            surface_scale=np.array(surf.scale), surface_translate=np.array(surf.translate),
        )

    def _show_error(self, msg: str):
        if msg == self._last_error:
            return  # the same problem as at the last slider step: the status line says it
        self._last_error = msg
        show_error(msg)

    def shade(self, _=None, live: bool = False):
        """Shade at the slider's offset (``live``: from a slider step; repeated errors are
        not notified again)."""
        if not live:
            self._last_error = None  # pressed Shade: report the problem again
        img, lay = self.image.value, self.surface.value
        try:
            vol = layers_to_volume(img)
            mesh = surface_to_mesh(lay)
        except InputError as exc:
            self._fail(exc)
            return None
        def done(tuples):
            layers = api.add_shading_layer(self.viewer, tuples, lay)
            self._last_error = None  # the problem is gone: a new one is notified
            if layers:
                self._remember(img, lay, layers[0], vol, mesh, 0)

        w = self._run(s.shade_step, vol, mesh, offset=float(self.offset.value), channel=0, name=f"{lay.name} shading",
                      on_done=done, total=1)
        w.finished.connect(self._after)
        return w

    def _after(self):
        if self._pending:
            self._pending = False
            if self.worker is None and not self.shade_in_place(float(self.offset.value)):
                self.shade(live=True)


# -- save ---------------------------------------------------------------------------------


