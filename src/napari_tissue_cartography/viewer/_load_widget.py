"""Load a volume (tif, h5, ilastik maps) as image layers; export a volume layer for ilastik.

A thin widget over :mod:`._steps` (see :mod:`._base`)."""

from __future__ import annotations

from pathlib import Path

from magicgui.widgets import (
    CheckBox,
    ComboBox,
    FileEdit,
    FloatSpinBox,
    Label,
    PushButton,
)
from napari.utils.notifications import show_info

from ..errors import InputError
from ..types import Volume
from . import _api as api
from . import _steps as s
from ._base import _StepWidget
from ._layers import AXES_KEY, PROJECTION_KEY, TIME_AXES, _layer_spacing, layers_to_volume

#: the downsampling choices of the ilastik export (``export_for_ilastik(downsample=...)``)
ILASTIK_DOWNSAMPLE = ["1", "2", "3", "4", "isotropic"]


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
        # export for ilastik: one volume layer (a time-lapse layer: every frame) -> h5 with axistags
        self.ilastik_header = Label(value="<b>Export for ilastik</b>")
        self.ilastik_layer = self._layer_box("volume", ("image",), optional=True,
                                             pred=lambda lay: PROJECTION_KEY not in (lay.metadata or {})
                                             and getattr(lay, "ndim", 0) >= 3)
        self.ilastik_path = FileEdit(label="h5 file", mode="w", filter="*.h5 *.hdf5")
        self.ilastik_downsample = ComboBox(label="downsample", choices=ILASTIK_DOWNSAMPLE, value="1")
        self.ilastik_voxel = FloatSpinBox(label="voxel µm (0: coarsest)", value=0.0, min=0.0, max=1e4, step=0.1)
        self.ilastik_normalize = CheckBox(text="normalise 0.5-99.5 %", value=False)
        self.ilastik_dtype = ComboBox(label="type", choices=["float32", "uint8", "uint16"], value="float32")
        self.ilastik_overwrite = CheckBox(text="overwrite", value=False)
        self.ilastik_button = PushButton(text="Export for ilastik")
        self.ilastik_button.changed.connect(self.export_ilastik)
        self.exported: list[str] = []
        self._busy_buttons = [self.load_button, self.sample_button, self.ilastik_button]
        self.extend([self.path, self.kind, self.use_spacing, self.spacing_z, self.spacing_y, self.spacing_x,
                     self.channel_axis, self.load_button, self.sample_button,
                     self.ilastik_header, self.ilastik_layer, self.ilastik_path, self.ilastik_downsample,
                     self.ilastik_voxel, self.ilastik_normalize, self.ilastik_dtype, self.ilastik_overwrite,
                     self.ilastik_button, self._cancel, self._status])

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

    def export_ilastik(self, _=None):
        """Write the chosen volume layer as an ilastik h5 (see ``export_for_ilastik``)."""
        lay = self.ilastik_layer.value
        try:
            if lay is None:
                raise InputError("volume: choose a volume layer to export")
            if not str(self.ilastik_path.value) or str(self.ilastik_path.value) == ".":
                raise InputError("h5 file: choose a file name to write")
            if (lay.metadata or {}).get(AXES_KEY) == TIME_AXES:  # a movie: every frame (lazy if dask)
                sp = _layer_spacing(lay)
                volume = [Volume(lay.data[t][None], sp) for t in range(lay.data.shape[0])]
            else:
                volume = layers_to_volume([lay])
        except InputError as exc:
            self._fail(exc)
            return None
        down = self.ilastik_downsample.value
        down = down if down == "isotropic" else int(down)
        voxel = self.ilastik_voxel.value if down == "isotropic" and self.ilastik_voxel.value > 0 else None
        norm = self.ilastik_normalize.value

        def done(path):
            self.exported = [str(path)]
            show_info(f"exported for ilastik: {path}")

        return self._run(s.export_ilastik_step, volume, Path(self.ilastik_path.value), downsample=down,
                         normalize=True if norm else None, dtype=self.ilastik_dtype.value if norm else None,
                         voxel_size=voxel, overwrite=self.ilastik_overwrite.value, on_done=done,
                         what="Export for ilastik")


# -- segment and mesh ---------------------------------------------------------------------


