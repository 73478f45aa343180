"""Dock widgets, one per pipeline stage (Plugins ▸ Tissue Cartography).

Each widget is a thin magicgui :class:`~magicgui.widgets.Container`: it reads its inputs from
the chosen layers on the GUI thread, runs the matching step of :mod:`._steps` (with keywords) in a thread
worker (progress in the activity dock, a Cancel button) and adds the returned layers only when
the step completed. Bad input becomes an error notification; the viewer stays alive and
nothing half-made is added.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
from magicgui.widgets import (
    CheckBox,
    ComboBox,
    Container,
    FileEdit,
    FloatSlider,
    FloatSpinBox,
    Label,
    LineEdit,
    PushButton,
    Select,
    SpinBox,
)
from napari.utils.notifications import show_error, show_info, show_warning

from ..errors import EXPECTED_ERRORS, InputError
from . import _api as api
from . import _steps as s
from ._layers import (
    MESH_KEY,
    NEW_TO_OLD_KEY,
    PROJECTION_KEY,
    _unwrap,
    add_layer_tuples,
    layer_kind,
    layer_projection,
    layers_to_volume,
    surface_to_mesh,
)
from ._worker import error_message, start_step, warning_message

__all__ = ["LoadWidget", "MeshWidget", "UVWidget", "ProjectWidget", "ShadingWidget", "SaveWidget", "hide_volumes",
           "show_volumes", "new_name", "new_base_name"]

_AXES = {"Z (0)": 0, "Y (1)": 1, "X (2)": 2}


def status_label(value: str = "") -> Label:
    """A status line that wraps (a long message never widens the dock)."""
    lab = Label(value=value)
    lab.native.setWordWrap(True)
    try:
        from qtpy.QtWidgets import QSizePolicy

        lab.native.setSizePolicy(QSizePolicy.Ignored, QSizePolicy.Preferred)
        lab.native.setMinimumWidth(50)
    except ImportError:  # pragma: no cover
        pass
    return lab


def new_name(viewer, name: str) -> str:
    """``name``, or ``"name 2"``, ``"name 3"``, ... when a layer has it: a step never silently
    replaces the user's earlier result."""
    if name not in viewer.layers:
        return name
    k = 2
    while f"{name} {k}" in viewer.layers:
        k += 1
    return f"{name} {k}"


def new_base_name(viewer, base: str, suffixes) -> str:
    """``base``, or ``"base 2"``, ``"base 3"``, ...: the first for which no layer is named
    ``"<base> <suffix>"`` for any of ``suffixes`` (a step that makes several layers, e.g. one
    per channel, never replaces another run's layers)."""
    suffixes = list(suffixes)

    def taken(b):
        return any(f"{b} {x}" in viewer.layers for x in suffixes)

    if not taken(base):
        return base
    k = 2
    while taken(f"{base} {k}"):
        k += 1
    return f"{base} {k}"


#: the volumes hidden so that 3D results show (per viewer): restored by :func:`show_volumes`
_HIDDEN: dict[int, list] = {}


def _is_volume(lay) -> bool:
    meta = lay.metadata or {}
    return layer_kind(lay) == "image" and PROJECTION_KEY not in meta and getattr(lay, "ndim", 0) >= 3


def hide_volumes(viewer, widget=None) -> list[str]:
    """Hide the volume layers (additive volumes cover surfaces, seams and textures in 3D);
    a notification says how to show them again. Returns the names hidden."""
    hidden = [lay for lay in viewer.layers if _is_volume(lay) and lay.visible]
    if not hidden:
        return []
    for lay in hidden:
        lay.visible = False
    _HIDDEN.setdefault(id(viewer), []).extend(lay.name for lay in hidden)
    names = [lay.name for lay in hidden]
    show_info(f"volumes hidden so that the result shows in 3D: {', '.join(names)} "
              "(tick them in the layer list, or press 'Show volumes again')")
    return names


def show_volumes(viewer) -> list[str]:
    """Show the volumes :func:`hide_volumes` hid again. Returns their names."""
    names = [n for n in _HIDDEN.pop(id(viewer), []) if n in viewer.layers]
    for n in names:
        viewer.layers[n].visible = True
    return names


class _StepWidget(Container):
    """Shared plumbing: layer choices that follow the viewer, a worker, Cancel, a status line."""

    #: name of the step for the activity dock and messages
    what = "step"

    def __init__(self, napari_viewer, **kwargs):
        super().__init__(**kwargs)
        self.viewer = napari_viewer
        self.worker = None
        self._status = status_label()
        self.warnings: list[str] = []  # the warnings of the last run (also notified)
        self._cancel = PushButton(text="Cancel", enabled=False)
        self._cancel.changed.connect(self.cancel)
        ev = self.viewer.layers.events
        for name in ("inserted", "removed", "moved", "reordered"):
            if hasattr(ev, name):
                getattr(ev, name).connect(self._layers_changed)
        self._busy_buttons: list[PushButton] = []

    # layers --------------------------------------------------------------------------------
    def _layer_box(self, label: str, kinds: tuple[str, ...], optional: bool = False, pred=None) -> ComboBox:
        def choices(_w=None):
            out = []
            for lay in self.viewer.layers:
                if layer_kind(lay) in kinds and (pred is None or pred(lay)):
                    out.append((lay.name, lay))
            return out

        return ComboBox(label=label, choices=choices, nullable=optional)

    def _layers_changed(self, event=None):
        try:
            self.reset_choices()
        except RuntimeError:  # widget already deleted (viewer closing)
            pass

    # running ---------------------------------------------------------------------------------
    def _set_busy(self, busy: bool):
        for b in self._busy_buttons:
            b.enabled = not busy
        self._cancel.enabled = busy

    def _show_error(self, msg: str):
        """Show an error notification (a widget may override it to drop repeats)."""
        show_error(msg)

    def _fail(self, exc: BaseException):
        """Report bad input found on the GUI thread (before a worker starts); a bug is logged
        with its traceback as well."""
        import traceback

        from ._worker import log_failure

        log_failure(self.what, exc, "".join(traceback.format_exception(exc)))
        self._show_error(error_message(exc, self.what))
        self._status.value = f"failed: {exc}"[:300]

    def _warn(self, msg: str):
        """A warning found on the GUI thread: a notification and a status line."""
        show_warning(msg)
        self._status.value = f"warning: {msg}"[:300]

    def _run(self, step, *args, on_done, total: int = 0, what: str | None = None, **kwargs):
        what = what or self.what
        self._set_busy(True)
        self._status.value = f"{what}…"
        self.warnings = []

        ended = [False]  # the final status is shown: later progress messages are dropped
        self._ended = ended

        def final(text):
            ended[0] = True
            if self.warnings:
                text += "\n" + "\n".join(f"warning: {m}" for m in self.warnings[:4])
            self._status.value = text[:600]

        def warned(msg):
            self.warnings.append(msg)
            if not ended[0]:
                self._status.value = f"{what}: warning: {msg}"[:300]

        def done(result):
            on_done(result)
            final(f"{what}: done")

        def finish():
            ended[0] = True
            if self.worker is worker:
                self._set_busy(False)
                self.worker = None

        def message(msg):
            if not ended[0] and self.worker is worker:
                self._status.value = f"{what}: {msg}"

        def errored(exc):
            final(f"{what} failed: {exc}"[:200])

        def cancelled():
            final(f"{what}: cancelled; nothing was added")

        worker = start_step(step, *args, on_done=done, what=what, total=total, on_finish=finish,
                            on_message=message, on_error=errored, on_cancel=cancelled, on_warning=warned,
                            notify_error=self._show_error, **kwargs)
        self.worker = worker
        return worker

    def _add(self, tuples):
        return add_layer_tuples(self.viewer, tuples)

    def cancel(self, _=None):
        """Stop the running step at its next stage; nothing it made is added."""
        if self.worker is not None:
            self.worker.quit()
            if not getattr(self, "_ended", [True])[0]:
                self._status.value = f"{self.what}: cancelling…"


# -- load ---------------------------------------------------------------------------------


class LoadWidget(_StepWidget):
    """Load a volume (tif, h5) or an ilastik probability map as Image layers (scale = spacing)."""

    what = "Load volume"

    def __init__(self, napari_viewer):
        super().__init__(napari_viewer, labels=True)
        self.path = FileEdit(label="file", mode="r", filter="*.tif *.tiff *.h5 *.hdf5")
        self.kind = ComboBox(label="kind", choices=["auto", "volume", "ilastik"], value="auto")
        self.use_spacing = CheckBox(text="override spacing", value=False)
        self.spacing_z = FloatSpinBox(label="spacing Z µm", value=1.0, min=1e-4, max=1e4, step=0.05)
        self.spacing_y = FloatSpinBox(label="spacing Y µm", value=1.0, min=1e-4, max=1e4, step=0.05)
        self.spacing_x = FloatSpinBox(label="spacing X µm", value=1.0, min=1e-4, max=1e4, step=0.05)
        self.channel_axis = ComboBox(label="channel axis", choices=["from file", "0", "1", "2", "3"], value="from file")
        self.load_button = PushButton(text="Load")
        self.sample_button = PushButton(text="Open sample: synthetic embryo")
        self.load_button.changed.connect(self.load)
        self.sample_button.changed.connect(self.open_sample)
        self._busy_buttons = [self.load_button, self.sample_button]
        self.extend([self.path, self.kind, self.use_spacing, self.spacing_z, self.spacing_y, self.spacing_x,
                     self.channel_axis, self.load_button, self.sample_button, self._cancel, self._status])

    def load(self, _=None):
        path = Path(self.path.value)
        spacing = (self.spacing_z.value, self.spacing_y.value, self.spacing_x.value) if self.use_spacing.value else None
        ca = None if self.channel_axis.value == "from file" else int(self.channel_axis.value)
        if not str(self.path.value) or str(self.path.value) == ".":
            self._fail(InputError("file: choose a volume file first"))
            return None
        return self._run(s.load_volume_step, path, spacing=spacing, channel_axis=ca, kind=self.kind.value,
                         on_done=self._add, total=2)

    def open_sample(self, _=None):
        def step():
            yield "generating"
            return api.load_sample(None)

        return self._run(step, on_done=self._add, total=1, what="Open sample")


# -- segment and mesh ---------------------------------------------------------------------


class MeshWidget(_StepWidget):
    """Segment (threshold, Otsu or level set, with a Labels preview) and mesh → Surface layer."""

    what = "Segment and mesh"

    def __init__(self, napari_viewer):
        super().__init__(napari_viewer, labels=True)
        self.layer = self._layer_box("image", ("image", "labels"))
        self.method = ComboBox(label="method", choices=list(s.SEGMENT_METHODS), value="threshold")
        self.otsu = CheckBox(text="Otsu threshold", value=True)
        self.threshold = FloatSpinBox(label="threshold", value=0.5, min=-1e9, max=1e9, step=0.05)
        self.sigma = FloatSpinBox(label="smoothing σ µm", value=2.0, min=0.0, max=50.0, step=0.5)
        self.surface_kind = ComboBox(label="surface", choices=list(s.SURFACE_KINDS), value="solid")
        self.closing = FloatSpinBox(label="closing µm", value=0.0, min=0.0, max=100.0, step=0.5)
        self.downsample = SpinBox(label="downsample", value=1, min=1, max=16)
        self.smooth_iterations = SpinBox(label="Taubin iterations", value=10, min=0, max=1000)
        self.edge_length = FloatSpinBox(label="remesh edge µm (0: off)", value=0.0, min=0.0, max=1e4, step=0.5)
        self.in_place = CheckBox(text="replace the earlier result (same name)", value=False)
        self.preview_button = PushButton(text="Preview segmentation")
        self.mesh_button = PushButton(text="Make mesh")
        self.preview_button.changed.connect(self.preview)
        self.mesh_button.changed.connect(self.make_mesh)
        self.otsu.changed.connect(self._otsu_changed)
        self._otsu_changed()
        self._busy_buttons = [self.preview_button, self.mesh_button]
        self.quality = status_label()
        self.extend([self.layer, self.method, self.otsu, self.threshold, self.sigma, self.surface_kind,
                     self.closing, self.downsample,
                     self.smooth_iterations, self.edge_length, self.in_place, self.preview_button, self.mesh_button,
                     self._cancel, self._status, self.quality])

    def _otsu_changed(self, _=None):
        # the threshold value is not used under Otsu: greyed out, not silently ignored
        self.threshold.enabled = not self.otsu.value

    def _seg_kwargs(self):
        thr = None if self.otsu.value else self.threshold.value
        return dict(method=self.method.value, threshold=thr, sigma=self.sigma.value, channel=0,
                    downsample=self.downsample.value, surface=self.surface_kind.value, closing=self.closing.value)

    def _chosen_volume(self, missing: str):
        """(layer, Volume) of the chosen layer, or (layer, None) after a notification."""
        lay = self.layer.value
        try:
            if lay is None:
                raise InputError(missing)
            return lay, layers_to_volume(lay)
        except InputError as exc:
            self._fail(exc)
            return lay, None

    def _name(self, name: str) -> str:
        """The layer name of a result: a new one ("… 2") unless "replace the earlier result"
        is ticked (then a layer of that name is updated in place)."""
        return name if self.in_place.value else new_name(self.viewer, name)

    def preview(self, _=None):
        lay, vol = self._chosen_volume("image: no Image layer chosen")
        if vol is None:
            return None
        name = self._name(f"{lay.name} segmentation")
        return self._run(s.segment_step, vol, **self._seg_kwargs(), name=name,
                         history=api._history([lay]), inputs=[lay.name], on_done=self._add, total=1, what="Segment")

    def make_mesh(self, _=None):
        lay, vol = self._chosen_volume("image: no Image or Labels layer chosen")
        if vol is None:
            return None
        is_mask = layer_kind(lay) == "labels"
        edge = self.edge_length.value or None
        name = self._name(lay.name.replace(" segmentation", "") + " surface")

        def done(tuples):
            self._add(tuples)
            self.quality.value = s.mesh_quality_text(tuples[0][1]["metadata"].get("ntc_quality"))

        return self._run(s.mesh_step, vol, **self._seg_kwargs(), smooth_iterations=self.smooth_iterations.value,
                         target_edge_length=edge, is_mask=is_mask, name=name, history=api._history([lay]),
                         inputs=[lay.name], on_done=done, total=5)


# -- UV map -------------------------------------------------------------------------------


class UVWidget(_StepWidget):
    """Give a surface a UV map: import from OBJ, or compute (automatic, disk, cylinder, sphere,
    axis, or a seam through points picked on the surface); area distortion as vertex colours."""

    what = "UV map"

    def __init__(self, napari_viewer):
        super().__init__(napari_viewer, labels=True)
        self.surface = self._layer_box("surface", ("surface",))
        self.method = ComboBox(label="method", choices=list(s.UV_METHODS), value="automatic")
        self.obj_path = FileEdit(label="OBJ file", mode="r", filter="*.obj")
        self.axis = ComboBox(label="axis", choices=list(_AXES), value="Y (1)")
        self.points = self._layer_box("seam points", ("points",), optional=True)
        self.add_points_button = PushButton(text="Add seam points layer (pick in 3D)")
        self.compute_button = PushButton(text="Compute UV map")
        self.quality = status_label()
        self.add_points_button.changed.connect(self.add_points)
        self.compute_button.changed.connect(self.compute)
        self.method.changed.connect(self._method_changed)
        self._busy_buttons = [self.compute_button]
        self.extend([self.surface, self.method, self.obj_path, self.axis, self.points, self.add_points_button,
                     self.compute_button, self._cancel, self._status, self.quality])
        self._method_changed()

    def _method_changed(self, _=None):
        m = self.method.value
        self.obj_path.visible = m == "import OBJ"
        self.axis.visible = m in ("cylinder", "sphere", "axis")
        self.points.visible = m == "seam from points"
        self.add_points_button.visible = m == "seam from points"

    def add_points(self, _=None):
        """Add the seam points layer for the chosen surface (refused, with a notification,
        when no surface is chosen: the layer could not pick anything)."""
        if self.surface.value is None:
            self._fail(InputError("surface: choose the Surface layer to pick the seam points on first"))
            return None
        lay = api.add_seam_points_layer(self.viewer, self.surface.value)
        hide_volumes(self.viewer, self)
        self.reset_choices()
        self.points.value = lay
        return lay

    def compute(self, _=None):
        lay = self.surface.value
        try:
            mesh = surface_to_mesh(lay)
            pts = None
            if self.method.value == "seam from points":
                pl = self.points.value
                if pl is None:
                    raise InputError("seam points: choose (or add) a Points layer and pick points on the surface")
                pts = api._points_world(pl)
            obj = None
            if self.method.value == "import OBJ":
                obj = str(self.obj_path.value)
                if obj in ("", "."):  # FileEdit's empty value
                    raise InputError("OBJ file: choose the OBJ file whose UV map to import")
        except InputError as exc:
            self._fail(exc)
            return None
        meta = {k: v for k, v in (lay.metadata or {}).items() if k not in (MESH_KEY, NEW_TO_OLD_KEY)}

        def done(tuples):
            api.add_uv_layers(self.viewer, tuples)
            q = tuples[0][1]["metadata"].get("ntc_uv_quality")
            self.quality.value = s.uv_quality_text(q)
            hide_volumes(self.viewer, self)  # the distortion colours show only without the volumes

        return self._run(s.uv_step, mesh, method=self.method.value, obj_path=obj, axis=_AXES[self.axis.value],
                         points=pts, name=lay.name, metadata=meta, on_done=done, total=2)


def _quality_text(q) -> str:
    if q is None:
        return ""
    if isinstance(q, dict):
        items = list(q.items())
    elif hasattr(q, "_asdict"):
        items = list(q._asdict().items())
    elif hasattr(q, "__dict__"):
        items = list(vars(q).items())
    else:
        return str(q)[:300]
    parts = []
    for k, v in items:
        if isinstance(v, (int, float, np.integer, np.floating)):
            parts.append(f"{k}: {v:.3g}" if isinstance(v, (float, np.floating)) else f"{k}: {v}")
    return "\n".join(parts[:8])


# -- project ------------------------------------------------------------------------------


class ProjectWidget(_StepWidget):
    """Project volume channels onto a surface's UV map: (L, H, W) layers per channel, positions,
    normals, and the projection as a texture on the 3D surface."""

    what = "Project"

    def __init__(self, napari_viewer):
        super().__init__(napari_viewer, labels=True)

        def image_choices(_w=None):
            return [(lay.name, lay) for lay in self.viewer.layers
                    if layer_kind(lay) == "image" and PROJECTION_KEY not in (lay.metadata or {})]

        self.channels = Select(label="channels", choices=image_choices)
        self.channels.native.setMaximumHeight(110)  # a few rows; it scrolls
        self.surface = self._layer_box("surface", ("surface",))
        self.size = SpinBox(label="size (px)", value=256, min=8, max=8192, step=64)
        self.offsets = LineEdit(label="offsets µm", value="0")
        self.grid = ComboBox(label="grid", choices=["center", "btc"], value="center")
        self.texture = CheckBox(text="show as texture on the surface", value=True)
        self.name = LineEdit(label="name", value="projection")
        self.in_place = CheckBox(text="replace the earlier projection (same name)", value=False)
        self.project_button = PushButton(text="Project")
        self.project_button.changed.connect(self.project)
        self._busy_buttons = [self.project_button]
        self.extend([self.channels, self.surface, self.size, self.offsets, self.grid, self.texture, self.name,
                     self.in_place, self.project_button, self._cancel, self._status])

    def project(self, _=None):
        lay = self.surface.value
        chans = list(self.channels.value or [])
        try:
            if not chans:
                raise InputError("channels: select at least one Image layer to project")
            vol = layers_to_volume(chans)
            mesh = surface_to_mesh(lay, require_uv=True)
            offs = s.parse_offsets(self.offsets.value)
        except InputError as exc:
            self._fail(exc)
            return None
        meta = {k: v for k, v in (lay.metadata or {}).items() if k not in (MESH_KEY, NEW_TO_OLD_KEY)}
        name = self.name.value or "projection"
        if not self.in_place.value:  # "projection 2 <channel>", ...: another run's layers stay
            name = new_base_name(self.viewer, name, [*vol.channel_names, "positions", "normals"])

        def done(tuples):
            self._add(tuples)
            api.show_projection_layer(self.viewer, tuples)
            if self.texture.value:
                hide_volumes(self.viewer, self)  # the texture shows only without the volumes

        return self._run(s.project_step, vol, mesh, size=int(self.size.value), offsets=offs, grid=self.grid.value,
                         texture=self.texture.value, texture_channels=None, name=name,
                         surface_name=lay.name, surface_metadata=meta, history=api._history([*chans, lay]),
                         images=[c.name for c in chans], on_done=done, total=2)


# -- vertex shading -----------------------------------------------------------------------


#: live slider steps of meshes up to this many vertices are sampled on the GUI thread (about
#: a millisecond per 10k vertices); bigger meshes go through a worker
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


class SaveWidget(_StepWidget):
    """Save the mesh (OBJ with UV), the projection (ImageJ tif + sidecar) and a session JSON."""

    what = "Save"

    def __init__(self, napari_viewer):
        super().__init__(napari_viewer, labels=True)
        self.surface = self._layer_box("surface", ("surface",), optional=True)
        self.projection = self._layer_box("projection", ("image",), optional=True,
                                          pred=lambda lay: PROJECTION_KEY in (lay.metadata or {})
                                          and not (lay.metadata or {}).get("ntc_field"))
        self.folder = FileEdit(label="folder", mode="d")
        self.basename = LineEdit(label="base name", value="tissue")
        self.overwrite = CheckBox(text="overwrite", value=False)
        self.save_button = PushButton(text="Save")
        self.save_button.changed.connect(self.save)
        self._busy_buttons = [self.save_button]
        self.written: list[str] = []
        self.extend([self.surface, self.projection, self.folder, self.basename, self.overwrite, self.save_button,
                     self._cancel, self._status])

    def save(self, _=None):
        surf, pl = self.surface.value, self.projection.value
        try:
            mesh = surface_to_mesh(surf) if surf is not None else None
            proj = layer_projection(pl) if pl is not None else None
            if mesh is None and proj is None:
                raise InputError("save: choose a surface and/or a projection layer")
            if not str(self.folder.value) or str(self.folder.value) == ".":
                raise InputError("folder: choose an output folder")
        except InputError as exc:
            self._fail(exc)
            return None
        meta = {}
        for lay in (surf, pl):
            if lay is not None:
                meta[lay.name] = {k: v for k, v in (lay.metadata or {}).items()
                                  if k.startswith("ntc_") and k not in (MESH_KEY, NEW_TO_OLD_KEY, PROJECTION_KEY)}

        def done(paths):
            self.written = list(paths)
            show_info("saved: " + ", ".join(Path(p).name for p in paths))

        history = api._history([lay for lay in (surf, pl) if lay is not None])
        return self._run(s.save_step, Path(self.folder.value), basename=self.basename.value, mesh=mesh, projection=proj,
                         overwrite=self.overwrite.value, metadata=meta, history=history, on_done=done, total=3)
