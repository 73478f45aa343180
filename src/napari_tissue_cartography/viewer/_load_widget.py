"""Load a volume (tif, h5, ilastik maps) as image layers.

A thin widget over :mod:`._steps` (see :mod:`._base`)."""

from __future__ import annotations

from pathlib import Path

from magicgui.widgets import (
    CheckBox,
    ComboBox,
    FileEdit,
    FloatSpinBox,
    PushButton,
)

from ..errors import InputError
from . import _api as api
from . import _steps as s
from ._base import _StepWidget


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


