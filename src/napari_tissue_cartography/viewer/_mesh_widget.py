"""Segment a volume and mesh the surface of interest, or take a height map of a flat-ish sheet;
optionally leave the surface open at the volume border and snap it onto the signal.

A thin widget over :mod:`._steps` (see :mod:`._base`)."""

from __future__ import annotations

from magicgui.widgets import (
    CheckBox,
    ComboBox,
    FloatSpinBox,
    PushButton,
    SpinBox,
)

from ..errors import InputError
from . import _api as api
from . import _steps as s
from ._base import _StepWidget, new_name, status_label
from ._layers import (
    layer_kind,
    layers_to_volume,
    surface_to_mesh,
)


#: where the surface comes from
SOURCES = ("segmentation", "height map")


class MeshWidget(_StepWidget):
    """Segment (threshold, Otsu or level set, with a Labels preview) and mesh → Surface layer;
    or a height map (with a preview of the height field) → an open Surface layer with a UV
    map; "snap to the signal" moves a new or an existing surface onto the intensity."""

    what = "Segment and mesh"

    def __init__(self, napari_viewer):
        super().__init__(napari_viewer, labels=True)
        self.layer = self._layer_box("image", ("image", "labels"))
        self.source = ComboBox(label="surface from", choices=list(SOURCES), value="segmentation")
        self.method = ComboBox(label="method", choices=list(s.SEGMENT_METHODS), value="threshold")
        self.otsu = CheckBox(text="Otsu threshold", value=True)
        self.threshold = FloatSpinBox(label="threshold", value=0.5, min=-1e9, max=1e9, step=0.05)
        self.sigma = FloatSpinBox(label="smoothing σ µm", value=2.0, min=0.0, max=50.0, step=0.5)
        self.surface_kind = ComboBox(label="surface", choices=list(s.SURFACE_KINDS), value="solid")
        self.closing = FloatSpinBox(label="closing µm", value=0.0, min=0.0, max=100.0, step=0.5)
        self.downsample = SpinBox(label="downsample", value=1, min=1, max=16)
        self.smooth_iterations = SpinBox(label="Taubin iterations", value=10, min=0, max=1000)
        self.edge_length = FloatSpinBox(label="remesh edge µm (0: off)", value=0.0, min=0.0, max=1e4, step=0.5)
        self.open_at_border = CheckBox(text="open at the border (no lid)", value=False)
        # height map (flat-ish sheets seen along one axis)
        self.axis = SpinBox(label="height axis (0 = Z)", value=0, min=0, max=2)
        self.h_method = ComboBox(label="height from", choices=list(s.HEIGHT_METHODS), value="local std maximum")
        self.h_sigma = FloatSpinBox(label="window σ µm (0: 1 voxel)", value=0.0, min=0.0, max=50.0, step=0.5)
        self.h_threshold = FloatSpinBox(label="crossing level", value=0.0, min=-1e9, max=1e9, step=0.05)
        self.h_auto_threshold = CheckBox(text="automatic crossing level", value=True)
        self.h_bin = SpinBox(label="binning (voxels)", value=1, min=1, max=64)
        self.h_median = SpinBox(label="median filter (px)", value=3, min=1, max=31, step=2)
        self.h_smoothness = FloatSpinBox(label="smoothness λ", value=0.0, min=0.0, max=1e6, step=1.0)
        self.h_min_contrast = FloatSpinBox(label="min contrast (0-1)", value=0.0, min=0.0, max=0.99, step=0.05)
        self.h_facing = ComboBox(label="normals towards", choices=["+", "-"], value="+")
        self.height_button = PushButton(text="Preview height field")
        self.height_button.changed.connect(self.preview_height)
        # snap to the signal (the new mesh, or an existing surface layer)
        self.snap = CheckBox(text="snap the new mesh to the signal", value=False)
        self.snap_surface = self._layer_box("surface to snap", ("surface",), optional=True)
        self.snap_search = FloatSpinBox(label="search ± µm", value=3.0, min=0.01, max=1e3, step=0.5)
        self.snap_target = ComboBox(label="target", choices=list(s.REFINE_TARGETS), value="intensity maximum")
        self.snap_smoothness = FloatSpinBox(label="regularisation λ", value=2.0, min=0.0, max=1e6, step=0.5)
        self.snap_iterations = SpinBox(label="rounds", value=2, min=1, max=20)
        self.snap_button = PushButton(text="Snap surface to signal")
        self.snap_button.changed.connect(self.snap_to_signal)
        self.in_place = CheckBox(text="replace the earlier result (same name)", value=False)
        self.preview_button = PushButton(text="Preview segmentation")
        self.mesh_button = PushButton(text="Make mesh")
        self.preview_button.changed.connect(self.preview)
        self.mesh_button.changed.connect(self.make_mesh)
        self.otsu.changed.connect(self._otsu_changed)
        self.h_auto_threshold.changed.connect(self._otsu_changed)
        self.source.changed.connect(self._source_changed)
        self.h_method.changed.connect(self._source_changed)
        self._busy_buttons = [self.preview_button, self.mesh_button, self.height_button, self.snap_button]
        self.quality = status_label()
        self._seg_widgets = [self.method, self.otsu, self.threshold, self.sigma, self.surface_kind, self.closing,
                             self.downsample, self.smooth_iterations, self.edge_length, self.open_at_border,
                             self.preview_button]
        self._height_widgets = [self.axis, self.h_method, self.h_sigma, self.h_auto_threshold, self.h_threshold,
                                self.h_bin, self.h_median, self.h_smoothness, self.h_min_contrast, self.h_facing,
                                self.height_button]
        self.extend([self.layer, self.source, *self._seg_widgets, *self._height_widgets, self.in_place,
                     self.mesh_button, self.snap, self.snap_surface, self.snap_search, self.snap_target,
                     self.snap_smoothness, self.snap_iterations, self.snap_button,
                     self._cancel, self._status, self.quality])
        self._otsu_changed()
        self._source_changed()

    def _source_changed(self, _=None):
        height = self.source.value == "height map"
        for w in self._seg_widgets:
            w.visible = not height
        crossing = self.h_method.value == "threshold crossing"
        for w in self._height_widgets:
            w.visible = height and (crossing or w not in (self.h_auto_threshold, self.h_threshold))

    def _otsu_changed(self, _=None):
        # the threshold value is not used under Otsu: greyed out, not silently ignored
        self.threshold.enabled = not self.otsu.value
        self.h_threshold.enabled = not self.h_auto_threshold.value

    def _height_kwargs(self):
        return dict(method=self.h_method.value, axis=int(self.axis.value), channel=0,
                    sigma_um=self.h_sigma.value or None, bin=int(self.h_bin.value), median=int(self.h_median.value),
                    smoothness=float(self.h_smoothness.value),
                    threshold=None if self.h_auto_threshold.value else float(self.h_threshold.value),
                    min_contrast=float(self.h_min_contrast.value))

    def _snap_kwargs(self):
        return dict(search_um=float(self.snap_search.value), target=self.snap_target.value,
                    smoothness=float(self.snap_smoothness.value), iterations=int(self.snap_iterations.value))

    def _seg_kwargs(self):
        thr = None if self.otsu.value else self.threshold.value
        return dict(method=self.method.value, threshold=thr, sigma=self.sigma.value, channel=0,
                    downsample=self.downsample.value, surface=self.surface_kind.value, closing=self.closing.value)

    def preview_height(self, _=None):
        """The height field as an Image layer (µm along the axis) before meshing."""
        lay, vol = self._chosen_volume("image: no Image layer chosen")
        if vol is None:
            return None
        name = self._name(f"{lay.name} height field")

        def done(tuples):
            self._add(tuples)
            kept = tuples[0][1]["metadata"]["ntc_kept_fraction"]
            self.quality.value = f"height field: {tuples[0][0].shape[0]} × {tuples[0][0].shape[1]} columns, " \
                                 f"{100 * kept:.0f}% with signal"

        return self._run(s.height_preview_step, vol, **self._height_kwargs(), name=name, on_done=done, total=1,
                         what="Height field")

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
        height = self.source.value == "height map"
        name = self._name(lay.name.replace(" segmentation", "") + (" height map" if height else " surface"))

        def done(tuples):
            layers = self._add(tuples)
            self.quality.value = s.mesh_quality_text(tuples[0][1]["metadata"].get("ntc_quality"))
            if self.snap.value and layers:
                from qtpy.QtCore import QTimer

                # after this run has finished (its worker released): then the snap step
                QTimer.singleShot(0, lambda: self._snap_layer(layers[0], lay, vol))

        if height:
            return self._run(s.height_mesh_step, vol, **self._height_kwargs(), facing=self.h_facing.value, name=name,
                             history=api._history([lay]), inputs=[lay.name], on_done=done, total=2,
                             what="Height map")
        return self._run(s.mesh_step, vol, **self._seg_kwargs(), smooth_iterations=self.smooth_iterations.value,
                         target_edge_length=edge, is_mask=is_mask, name=name, history=api._history([lay]),
                         inputs=[lay.name], open_at_border=self.open_at_border.value, on_done=done, total=5)

    def snap_to_signal(self, _=None):
        """Snap the chosen surface layer (or the newest one) onto the chosen image's signal."""
        lay, vol = self._chosen_volume("image: no Image layer chosen to snap to")
        if vol is None:
            return None
        surf = self.snap_surface.value
        if surf is None:
            self._fail(InputError("surface to snap: no Surface layer chosen"))
            return None
        return self._snap_layer(surf, lay, vol)

    def _snap_layer(self, surf, lay, vol):
        try:
            mesh = surface_to_mesh(surf)
        except InputError as exc:
            self._fail(exc)
            return None
        name = self._name(f"{surf.name} snapped")

        def done(tuples):
            self._add(tuples)
            meta = tuples[0][1]["metadata"]
            self.quality.value = meta["ntc_refine_text"] + "\n" + s.mesh_quality_text(meta.get("ntc_quality"))

        return self._run(s.refine_step, mesh, vol, **self._snap_kwargs(), name=name, metadata=surf.metadata,
                         surface_name=surf.name, images=[lay.name], on_done=done, total=2, what="Snap to signal")


# -- UV map -------------------------------------------------------------------------------


