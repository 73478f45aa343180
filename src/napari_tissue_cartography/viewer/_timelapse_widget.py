"""Time-lapse dock widget: carry a reference UV map through a movie and project every frame.

The widget only translates layers: the reference Surface layer becomes a
:class:`~napari_tissue_cartography.Mesh`, the frame meshes come from files (a glob) or from
Surface layers, the volumes from a 4D Image layer (T, Z, Y, X) (one channel) or files; the
work is :func:`napari_tissue_cartography.batch.iter_batch_projection`, run in a napari
``thread_worker`` (progress bar in the activity dock; Cancel stops between frames). The
result is one time-lapse Image layer per channel, ``(T, L, H, W)`` (sliders for time and
layer), and the per-frame QC table shown in the widget (failing frames flagged); with an
output folder, one tif per frame, the transferred meshes, ``qc.csv`` and ``qc.svg``.
"""

from __future__ import annotations

import threading

import numpy as np
from magicgui.widgets import ComboBox, FileEdit, Label, LineEdit, PushButton, Select, SpinBox, Table

from ..transfer import METHODS
from ..errors import Cancelled, InputError
from ._layers import layer_kind, surface_to_mesh
from ._widgets import _StepWidget

__all__ = ["TimelapseWidget", "timelapse_step"]

#: What this widget uses of the private ``_StepWidget`` base (``viewer/_widgets.py``):
#: ``__init__(viewer, **container_kwargs)`` setting ``viewer``, ``worker``, ``_status``,
#: ``_cancel`` and ``_busy_buttons``; ``_layer_box(label, kinds)``; ``_run(step, *args,
#: on_done=..., total=..., **kwargs)``; ``_fail(exc)``; ``_add(tuples)``; ``cancel()``.
#: tests/test_batch.py::test_timelapse_widget_step_widget_coupling checks each of them.
_STEP_WIDGET_API = ("__init__", "_layer_box", "_run", "_fail", "_add", "cancel")

_QC_SHOWN = ["frame", "ok", "mean_distance", "hausdorff", "inverted", "conformal_p99", "reason"]


def timelapse_step(volumes, meshes, reference, *, spacing=None, key_frame=0, size=256, offsets=(0.0,),
                   method="shrinkwrap", grid="center", out_dir=None, overwrite=False, cancel=None,
                   name="timelapse", z_range=None):
    """Step generator: yields progress messages, returns ``(layer tuples, qc table)``.

    Parameters are those of :func:`~napari_tissue_cartography.batch.iter_batch_projection`.
    The movie is returned as one Image layer tuple per channel, data ``(L, T, 1, H, W)``
    float32 (NaN where a frame failed), a movie projection
    (:func:`~._layers.movie_to_layer_tuples`: every frame's Projection travels with it, so
    Measure, Distortion and Save take the frame the time slider shows).
    """
    from ..batch import iter_batch_projection
    from ..transfer import qc_table

    from ._layers import movie_to_layer_tuples

    rows: list[dict] = []
    messages: list[str] = []
    yield "carrying the UV map through the frames"
    projections: list = []
    n = None
    for fr in iter_batch_projection(
        volumes, meshes, reference, key_frame=key_frame, size=size, offsets=offsets, grid=grid, method=method,
        spacing=spacing, out_dir=out_dir, overwrite=overwrite, cancel=cancel,
        progress=lambda d, t, m: messages.append(m),
    ):
        rows.append(fr.qc)
        if n is None:
            n = fr.n_frames
            projections = [None] * n
        if fr.projection is not None:
            projections[fr.index] = fr.projection
        yield f"frame {fr.index + 1}/{n}" + ("" if fr.qc.get("ok") else " (flagged)")
    table = qc_table(rows) if rows else None
    if n is None or len(rows) < n:
        raise Cancelled("time-lapse: cancelled before the end; nothing was added")
    yield "making layers"
    tuples = []
    if any(p is not None for p in projections):
        tuples = movie_to_layer_tuples(projections, name=name, z_range=z_range, key_frame=key_frame,
                                       extra_metadata={"ntc_qc": table})
    return tuples, table


class TimelapseWidget(_StepWidget):
    """Project a movie: a reference UV mesh carried through every frame, one tif per frame."""

    what = "Time-lapse"

    def __init__(self, napari_viewer):
        super().__init__(napari_viewer, labels=True)
        self.reference = self._layer_box("reference (UV)", ("surface",))
        self.mesh_source = ComboBox(label="frame meshes", choices=["files (glob)", "Surface layers"],
                                    value="files (glob)")
        self.mesh_glob = LineEdit(label="mesh files", value="meshes/*.obj")

        def surface_choices(_w=None):
            return [(lay.name, lay) for lay in self.viewer.layers if layer_kind(lay) == "surface"]

        self.mesh_layers = Select(label="mesh layers", choices=surface_choices)
        self.volume_source = ComboBox(label="volumes", choices=["4D Image layer", "files (glob)"],
                                      value="4D Image layer")

        def movie_choices(_w=None):
            return [(lay.name, lay) for lay in self.viewer.layers
                    if layer_kind(lay) == "image" and getattr(lay, "ndim", 0) == 4]

        self.volume_layer = ComboBox(label="4D image (T,Z,Y,X)", choices=movie_choices, nullable=True)
        self.volume_glob = LineEdit(label="volume files", value="frames/*.tif")
        self.key_frame = SpinBox(label="key frame", value=0, min=0, max=100000)
        self.size = SpinBox(label="size (px)", value=256, min=8, max=8192, step=64)
        self.offsets = LineEdit(label="offsets µm", value="0")
        self.method = ComboBox(label="method", choices=list(METHODS), value="shrinkwrap")
        self.grid = ComboBox(label="grid", choices=["center", "btc"], value="center")
        self.out_dir = FileEdit(label="output folder", mode="d", value="")
        self.name = LineEdit(label="name", value="timelapse")
        self.run_button = PushButton(text="Run")
        self.run_button.changed.connect(self.run)
        self.qc_label = Label(value="")
        self.qc_view = Table(value={c: [] for c in _QC_SHOWN})
        self.qc_view.native.setMinimumHeight(160)  # several rows visible; it scrolls
        self._busy_buttons = [self.run_button]
        self._event = None
        self.qc_table = None
        self.extend([self.reference, self.mesh_source, self.mesh_glob, self.mesh_layers, self.volume_source,
                     self.volume_layer, self.volume_glob, self.key_frame, self.size, self.offsets, self.method,
                     self.grid, self.out_dir, self.name, self.run_button, self._cancel, self._status,
                     self.qc_label, self.qc_view])
        self.mesh_source.changed.connect(self._sources_changed)
        self.volume_source.changed.connect(self._sources_changed)
        self._sources_changed()

    def _sources_changed(self, _=None):
        files = self.mesh_source.value == "files (glob)"
        self.mesh_glob.visible = files
        self.mesh_layers.visible = not files
        vfiles = self.volume_source.value == "files (glob)"
        self.volume_glob.visible = vfiles
        self.volume_layer.visible = not vfiles

    # inputs -----------------------------------------------------------------------------
    def _inputs(self):
        from ._layers import _layer_spacing
        from ._steps import parse_offsets

        ref = surface_to_mesh(self.reference.value, require_uv=True)
        if self.mesh_source.value == "files (glob)":
            meshes = self.mesh_glob.value.strip()
            if not meshes:
                raise InputError("mesh files: give a glob pattern such as 'meshes/*.obj'")
        else:
            lays = list(self.mesh_layers.value or [])
            if not lays:
                raise InputError("mesh layers: select one Surface layer per frame (in frame order)")
            meshes = [surface_to_mesh(lay) for lay in lays]
        spacing = None
        if self.volume_source.value == "4D Image layer":
            lay = self.volume_layer.value
            if lay is None:
                raise InputError("4D image: choose an Image layer with axes (T, Z, Y, X)")
            volumes = lay.data
            spacing = _layer_spacing(lay)
            nz = int(volumes.shape[1])
            self._z_range = (-spacing[0] / 2, (nz - 1) * spacing[0] + spacing[0] / 2)
        else:
            volumes = self.volume_glob.value.strip()
            if not volumes:
                raise InputError("volume files: give a glob pattern such as 'frames/*.tif'")
        offs = tuple(float(o) for o in parse_offsets(self.offsets.value))
        out = str(self.out_dir.value).strip()
        out_dir = None if out in ("", ".") else out
        return volumes, meshes, ref, spacing, offs, out_dir

    # running ----------------------------------------------------------------------------
    def run(self, _=None):
        """Start the job in a thread worker (returns the worker, or None on bad input)."""
        self._z_range = None
        try:
            volumes, meshes, ref, spacing, offs, out_dir = self._inputs()
            n = volumes.shape[0] if hasattr(volumes, "shape") else None
        except InputError as exc:
            self._fail(exc)
            return None
        self._event = threading.Event()
        return self._run(
            timelapse_step, volumes, meshes, ref, spacing=spacing, key_frame=int(self.key_frame.value),
            size=int(self.size.value), offsets=offs, method=self.method.value, grid=self.grid.value,
            out_dir=out_dir, cancel=self._event, name=self.name.value or "timelapse", z_range=self._z_range,
            on_done=self._done, total=(n + 1) if n else 0,
        )

    def cancel(self, _=None):
        """Stop after the current frame; nothing is added."""
        if self._event is not None:
            self._event.set()
        super().cancel()

    def _done(self, result):
        tuples, table = result
        self.qc_table = table
        if table is not None:
            self.qc_view.value = {c: [(v if not isinstance(v, float) else round(v, 4)) for v in table[c]]
                                  for c in _QC_SHOWN if c in table.columns}
            bad = int((~table["ok"].astype(bool)).sum())
            self.qc_label.value = f"{len(table)} frames, {bad} flagged" + (" (see the reason column)" if bad else "")
            self.qc_view.native.resizeRowsToContents()
        self._add(tuples)
        from ._api import show_projection_layer

        show_projection_layer(self.viewer, tuples)
