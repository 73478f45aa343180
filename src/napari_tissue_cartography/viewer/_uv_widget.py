"""Compute, import or design a UV map for a surface layer.

A thin widget over :mod:`._steps` / :mod:`._uv_steps` (see :mod:`._base`); the seam layers,
their live preview and the checker toggle are in :mod:`._uv_view`."""

from __future__ import annotations

from magicgui.widgets import (
    CheckBox,
    ComboBox,
    Container,
    FileEdit,
    PushButton,
    Select,
)

from ..errors import InputError
from . import _api as api
from . import _steps as s
from . import _uv_view as view
from ._base import _StepWidget, hide_volumes, new_name, status_label
from ._layers import (
    MESH_KEY,
    NEW_TO_OLD_KEY,
    layer_kind,
    surface_to_mesh,
)
from ._uv_steps import design_text, uv_design_step

_AXES = {"Z (0)": 0, "Y (1)": 1, "X (2)": 2}
_DISK = ("disk", "seam from points")


class UVWidget(_StepWidget):
    """Give a surface a UV map: import from OBJ, or compute (automatic, disk, cylinder, sphere,
    axis, or seams through points picked on the surface) with a choice of solver and boundary;
    area distortion or a checker as the surface's colours; the map shown beside the surface."""

    what = "UV map"

    def __init__(self, napari_viewer):
        super().__init__(napari_viewer, labels=True)
        self.surface = self._layer_box("surface", ("surface",),
                                       pred=lambda lay: not (lay.metadata or {}).get("ntc_uv_map_of"))
        self.method = ComboBox(label="method", choices=list(s.UV_METHODS), value="automatic")
        self.obj_path = FileEdit(label="OBJ file", mode="r", filter="*.obj")
        self.axis = ComboBox(label="axis", choices=list(_AXES), value="Y (1)")
        self.solver = ComboBox(label="solver", choices=list(s.UV_SOLVERS), value="lscm")
        self.boundary = ComboBox(label="boundary", choices=list(s.UV_BOUNDARIES), value="free")
        self.seams = Select(label="seams", choices=self._points_choices)
        self.seams.native.setMaximumHeight(90)
        # the seam being picked or edited (its layer is made active, so clicks go to it)
        self.points = self._layer_box("edit seam", ("points",), optional=True,
                                      pred=lambda lay: not (lay.metadata or {}).get("ntc_seam"))
        self.add_points_button = PushButton(text="Add seam (pick in 3D)")
        self.remove_seam_button = PushButton(text="Remove seam")
        self.join = CheckBox(text="join seams into one cut", value=True)
        self.checker = CheckBox(text="checker preview", value=False)
        self.beside = CheckBox(text="show the map beside the surface", value=True)
        self.compute_button = PushButton(text="Compute UV map")
        self.quality = status_label()
        self._seam_row = Container(widgets=[self.add_points_button, self.remove_seam_button], layout="horizontal",
                                   labels=False)
        self.add_points_button.changed.connect(self.add_points)
        self.remove_seam_button.changed.connect(self.remove_seam)
        self.compute_button.changed.connect(self.compute)
        self.method.changed.connect(self._method_changed)
        self.points.changed.connect(self._edit_seam)
        self.join.changed.connect(lambda _=None: self.preview())
        self.checker.changed.connect(self._checker_changed)
        self._busy_buttons = [self.compute_button]
        self.extend([self.surface, self.method, self.obj_path, self.axis, self.solver, self.boundary, self.seams,
                     self.points, self._seam_row, self.join, self.checker, self.beside, self.compute_button,
                     self._cancel, self._status, self.quality])
        self._method_changed()

    def _points_choices(self, _w=None):
        return [(lay.name, lay) for lay in self.viewer.layers if layer_kind(lay) == "points"
                and not (lay.metadata or {}).get("ntc_seam")]

    def _method_changed(self, _=None):
        m = self.method.value
        self.obj_path.visible = m == "import OBJ"
        self.axis.visible = m in ("cylinder", "sphere", "axis")
        self.solver.visible = self.boundary.visible = m in _DISK
        seams = m == "seam from points"
        for w in (self.seams, self.points, self._seam_row, self.join):
            w.visible = seams

    # seams ------------------------------------------------------------------------------------
    def add_points(self, _=None):
        """Add a seam: a Points layer for the chosen surface, picked by clicking on it in 3D
        (refused, with a notification, when no surface is chosen)."""
        surf = self.surface.value
        if surf is None:
            self._fail(InputError("surface: choose the Surface layer to pick the seam points on first"))
            return None
        k = view.next_seam_id(self.viewer, surf)
        lay = api.add_seam_points_layer(self.viewer, surf, name=new_name(self.viewer, f"{surf.name} seam {k + 1}"),
                                        seam_id=k)
        lay.events.data.connect(lambda _=None: self.preview())
        hide_volumes(self.viewer, self)
        self.reset_choices()
        self.seams.value = list(self.seams.value) + [lay]
        self.points.value = lay
        self._status.value = f"seam {k + 1}: click on the surface to add points, in order along the seam"
        return lay

    add_seam = add_points

    def remove_seam(self, _=None):
        """Remove the seam being edited (its Points layer)."""
        lay = self.points.value
        if lay is None:
            self._fail(InputError("edit seam: choose the seam to remove"))
            return
        self.viewer.layers.remove(lay)
        self.reset_choices()
        self.preview()

    def _edit_seam(self, lay=None):
        if lay is not None and lay in self.viewer.layers:
            self.viewer.layers.selection.active = lay

    def chosen_seams(self) -> list:
        return [lay for lay in self.seams.value if lay in self.viewer.layers]

    def preview(self):
        """Show the paths the chosen seams will cut along (on every change of their points)."""
        try:
            msg = view.preview_seams(self.viewer, self.surface.value, self.chosen_seams(), join=self.join.value)
        except InputError as exc:
            msg = str(exc)
        if msg:
            self._status.value = msg[:300]

    def _checker_changed(self, on):
        if not view.show_checker(self.viewer, self.surface.value, bool(on)) and on:
            self._status.value = "checker preview: compute a UV map first"

    # compute ----------------------------------------------------------------------------------
    def compute(self, _=None):
        lay = self.surface.value
        m = self.method.value
        try:
            mesh = surface_to_mesh(lay)
            seams = ids = None
            if m == "seam from points":
                chosen = self.chosen_seams()
                if not chosen:
                    raise InputError("seams: add a seam (Add seam) and pick points on the surface, or choose "
                                     "Points layers in the seams list")
                seams = [api._points_world(pl) for pl in chosen]
                ids = [view.seam_id(pl, k) for k, pl in enumerate(chosen)]
            obj = None
            if m == "import OBJ":
                obj = str(self.obj_path.value)
                if obj in ("", "."):  # FileEdit's empty value
                    raise InputError("OBJ file: choose the OBJ file whose UV map to import")
        except InputError as exc:
            self._fail(exc)
            return None
        meta = {k: v for k, v in (lay.metadata or {}).items() if k not in (MESH_KEY, NEW_TO_OLD_KEY)}
        solver = self.solver.value if m in _DISK else None
        boundary = self.boundary.value if m in _DISK else None

        def done(tuples):
            api.add_uv_layers(self.viewer, tuples)
            q = tuples[0][1]["metadata"].get("ntc_uv_quality")
            self.quality.value = design_text(q, solver, boundary, len(seams or ()))
            hide_volumes(self.viewer, self)  # the colours show only without the volumes
            if self.beside.value:
                view.frame_all(self.viewer)
            if lay in self.viewer.layers:
                self.viewer.layers.selection.active = lay  # its controls, not the last helper layer's

        return self._run(uv_design_step, mesh, method=m, obj_path=obj, axis=_AXES[self.axis.value], seams=seams,
                         solver=solver, boundary=boundary, join=self.join.value, checker=self.checker.value,
                         beside=self.beside.value, name=lay.name, metadata=meta, seam_ids=ids, on_done=done, total=3)
