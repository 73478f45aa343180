"""Project a volume onto the UV plane of a surface layer.

A thin widget over :mod:`._steps` (see :mod:`._base`)."""

from __future__ import annotations

from magicgui.widgets import (
    CheckBox,
    ComboBox,
    LineEdit,
    PushButton,
    Select,
    SpinBox,
)

from ..errors import InputError
from . import _api as api
from . import _steps as s
from ._base import _StepWidget, hide_volumes, new_base_name
from ._layers import (
    MESH_KEY,
    NEW_TO_OLD_KEY,
    PROJECTION_KEY,
    layer_kind,
    layers_to_volume,
    surface_to_mesh,
)

# -- project ------------------------------------------------------------------------------

#: the "combine layers" choices → ``project(reduce=...)``
REDUCE_CHOICES = {"none (keep each)": None, "max": "max", "mean": "mean", "sum": "sum", "best focus": "best_focus"}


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
        # onion aggregation: collapse the offset layers into one (widget words → project's reduce)
        self.reduce = ComboBox(label="combine layers", choices=list(REDUCE_CHOICES), value="none (keep each)")
        self.texture = CheckBox(text="show as texture on the surface", value=True)
        self.name = LineEdit(label="name", value="projection")
        self.in_place = CheckBox(text="replace the earlier projection (same name)", value=False)
        self.project_button = PushButton(text="Project")
        self.project_button.changed.connect(self.project)
        self._busy_buttons = [self.project_button]
        self.extend([self.channels, self.surface, self.size, self.offsets, self.grid, self.reduce, self.texture, self.name,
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
        reduce = REDUCE_CHOICES[self.reduce.value]
        if not self.in_place.value:  # "projection 2 <channel>", ...: another run's layers stay
            name = new_base_name(self.viewer, name, [*vol.channel_names, "positions", "normals", "best focus"])

        def done(tuples):
            self._add(tuples)
            api.show_projection_layer(self.viewer, tuples)
            if self.texture.value:
                hide_volumes(self.viewer, self)  # the texture shows only without the volumes

        return self._run(s.project_step, vol, mesh, size=int(self.size.value), offsets=offs, grid=self.grid.value,
                         texture=self.texture.value, texture_channels=None, name=name,
                         surface_name=lay.name, surface_metadata=meta, history=api._history([*chans, lay]),
                         images=[c.name for c in chans], reduce=reduce, on_done=done, total=2)


# -- vertex shading -----------------------------------------------------------------------


#: live slider steps of meshes up to this many vertices are sampled on the GUI thread (about
#: a millisecond per 10k vertices); bigger meshes go through a worker
