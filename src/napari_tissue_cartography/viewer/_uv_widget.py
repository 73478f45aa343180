"""Compute or import a UV map for a surface layer.

A thin widget over :mod:`._steps` (see :mod:`._base`)."""

from __future__ import annotations

from magicgui.widgets import (
    ComboBox,
    FileEdit,
    PushButton,
)

from ..errors import InputError
from . import _api as api
from . import _steps as s
from ._base import _StepWidget, hide_volumes, status_label
from ._layers import (
    MESH_KEY,
    NEW_TO_OLD_KEY,
    surface_to_mesh,
)

_AXES = {"Z (0)": 0, "Y (1)": 1, "X (2)": 2}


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


