"""Segment a volume and mesh the surface of interest.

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
)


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


