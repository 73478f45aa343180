"""Save a mesh, its projection and the session.

A thin widget over :mod:`._steps` (see :mod:`._base`)."""

from __future__ import annotations

from pathlib import Path

from magicgui.widgets import (
    CheckBox,
    ComboBox,
    FileEdit,
    LineEdit,
    PushButton,
)
from napari.utils.notifications import show_info

from ..errors import InputError
from . import _api as api
from . import _steps as s
from ._base import _StepWidget
from ._layers import (
    MESH_KEY,
    NEW_TO_OLD_KEY,
    PROJECTION_KEY,
    layer_projection,
    surface_to_mesh,
)


class SaveWidget(_StepWidget):
    """Save the mesh (OBJ with UV), the projection (ImageJ tif + sidecar; optionally PNG textures
    for Blender) and a session JSON."""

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
        self.png = CheckBox(text="PNG textures for Blender", value=False)
        self.png_bits = ComboBox(label="PNG bits", choices=[8, 16], value=8)
        self.save_button = PushButton(text="Save")
        self.save_button.changed.connect(self.save)
        self._busy_buttons = [self.save_button]
        self.written: list[str] = []
        self.extend([self.surface, self.projection, self.folder, self.basename, self.overwrite, self.png,
                     self.png_bits, self.save_button,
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
                         overwrite=self.overwrite.value, metadata=meta, history=history, png=self.png.value,
                         png_bits=int(self.png_bits.value), on_done=done, total=3)
