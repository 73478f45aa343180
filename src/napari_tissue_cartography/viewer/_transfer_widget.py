"""Align and transfer dock widget: carry a UV map between Surface layers, no volume needed.

Cross-sample alignment (an atlas or one embryo's map onto others) and mesh-only time-lapse
work: the reference Surface layer (with its UV map) is transferred onto target Surface
layers, either **one-to-all** (the reference onto each target independently:
:func:`~napari_tissue_cartography.transfer.transfer_to_each`) or as a **chain** through the
targets in order, forward / backward from the key frame the reference lies on
(:func:`~napari_tissue_cartography.transfer.propagate_uv`). A single Surface layer with 4D
vertices (T, Z, Y, X) is a T-stack: its frames are the targets.

Landmarks: one Points layer per surface, named ``"<surface name> landmarks"`` (the *add
landmark layers* button makes them, picking on the surface in 3D); the k-th point of each
layer is the same anatomical place. They constrain the alignment of every method.

The widget only reads its inputs and runs :func:`._transfer.mesh_transfer_step` (the step,
also behind :func:`napari_tissue_cartography.viewer.transfer_surfaces`) in a worker (progress,
cancel); the QC is shown in words per target and as a table, and the results are Surface
layers ``"<target> (UV)"`` with the UV map and the QC row in their metadata, visible.
"""

from __future__ import annotations

import threading

import numpy as np
from magicgui.widgets import CheckBox, ComboBox, Label, PushButton, Select, SpinBox, Table, TextEdit

from ..errors import InputError
from ..transfer import METHODS
from ._base import _StepWidget
from ._layers import layer_kind
from ._transfer import (  # noqa: F401 -- the step and its helpers, re-exported for the widget's users
    DIRECTIONS,
    TRANSFER_MODES,
    landmark_layer_name,
    mesh_transfer_step,
    split_time_surface,
    transfer_inputs,
    uv_checker,
)

__all__ = ["TransferWidget", "mesh_transfer_step", "TRANSFER_MODES", "landmark_layer_name"]

_QC_SHOWN = ["target", "ok", "mean_distance", "hausdorff", "inverted", "sliding_mean", "distortion_change",
             "landmark_error_mean", "reason"]

class TransferWidget(_StepWidget):
    """Carry a UV map from a reference Surface layer onto other Surface layers (no volumes)."""

    what = "Align and transfer"

    def __init__(self, napari_viewer):
        super().__init__(napari_viewer, labels=True)
        self.reference = self._layer_box("reference (UV)", ("surface",))

        def surface_choices(_w=None):
            return [(lay.name, lay) for lay in self.viewer.layers if layer_kind(lay) == "surface"]

        self.targets = Select(label="targets (in order)", choices=surface_choices)
        self.mode = ComboBox(label="mode", choices=list(TRANSFER_MODES), value="one-to-all",
                             tooltip="one-to-all: the reference onto each target; chain: key frame → its "
                                     "neighbours → … through the targets in order")
        self.key_frame = SpinBox(label="key frame", value=0, min=0, max=100000,
                                 tooltip="chain: the target (index in order) the reference lies on")
        self.direction = ComboBox(label="direction", choices=list(DIRECTIONS), value="both")
        self.method = ComboBox(label="method", choices=list(METHODS), value="affine",
                               tooltip="affine: anisotropic scale + shear, then shrink-wrap (other samples); "
                                       "shrinkwrap / conformal: similarity first; rigid: the similarity alone")
        self.scale = CheckBox(value=True, text="uniform scale (similarity)")
        self.checker = CheckBox(value=True, text="checker texture on the results (shows the map)")
        self.use_landmarks = CheckBox(value=True, text="use landmark layers ('<surface> landmarks')")
        self.add_landmarks_button = PushButton(text="Add landmark layers (pick in 3D)")
        self.add_landmarks_button.changed.connect(self.add_landmark_layers)
        self.run_button = PushButton(text="Align and transfer")
        self.run_button.changed.connect(self.run)
        self.qc_label = Label(value="")
        #: the QC in words, one fact per line (read only)
        self.qc_text = TextEdit(value="")
        self.qc_text.native.setReadOnly(True)
        self.qc_text.native.setMinimumHeight(120)
        self.qc_view = Table(value={c: [] for c in _QC_SHOWN})
        self.qc_view.native.setMinimumHeight(140)
        self._busy_buttons = [self.run_button]
        self._event = None
        self.qc_table = None
        self.qc_words: list[str] = []
        self.messages: list[str] = []
        self.extend([self.reference, self.targets, self.mode, self.key_frame, self.direction, self.method,
                     self.scale, self.checker, self.use_landmarks, self.add_landmarks_button, self.run_button, self._cancel,
                     self._status, self.qc_label, self.qc_text, self.qc_view])
        self.mode.changed.connect(self._mode_changed)
        self._mode_changed()

    def _mode_changed(self, _=None):
        chain = self.mode.value == "chain"
        self.key_frame.visible = self.direction.visible = chain

    # inputs -----------------------------------------------------------------------------
    def _surfaces(self):
        """The chosen target layers in layer-list order."""
        chosen = list(self.targets.value or [])
        return [lay for lay in self.viewer.layers if lay in chosen]

    def _inputs(self):
        return transfer_inputs(self.viewer, self.reference.value, self._surfaces(),
                               use_landmarks=bool(self.use_landmarks.value), mode=self.mode.value,
                               key_frame=int(self.key_frame.value))

    def add_landmark_layers(self, _=None):
        """Add an empty landmark Points layer for the reference and each target that has none
        (click on the surface in 3D to pick; the k-th point of each layer must be the same place)."""
        from ._api import add_seam_points_layer

        lays = self._surfaces()
        if self.reference.value is None or not lays:
            self._fail(InputError("targets: choose the reference and select the target Surface layers first"))
            return []
        lays = [self.reference.value] + lays
        added = []
        for lay in dict.fromkeys(lays):
            name = landmark_layer_name(lay.name)
            if name not in self.viewer.layers:
                added.append(add_seam_points_layer(self.viewer, lay, name=name))
        return added

    # running ----------------------------------------------------------------------------
    def run(self, _=None):
        """Start the transfer in a worker (returns it, or None on bad input)."""
        try:
            ref, targets, names, lms, ref_lm = self._inputs()
        except InputError as exc:
            self._fail(exc)
            return None
        self._event = threading.Event()
        self.messages = []
        worker = self._run(mesh_transfer_step, ref, targets, names=names, mode=self.mode.value,
                           key_frame=int(self.key_frame.value), direction=self.direction.value,
                           method=self.method.value, scale=bool(self.scale.value), reference_landmarks=ref_lm,
                           landmarks=lms, cancel=self._event, checker=bool(self.checker.value), on_done=self._done,
                           total=len(targets) + 2)
        if worker is not None:
            worker.yielded.connect(lambda m: self.messages.append(m) if isinstance(m, str) else None)
        return worker

    def cancel(self, _=None):
        """Stop after the current target; nothing is added."""
        if self._event is not None:
            self._event.set()
        super().cancel()

    def _show_qc(self, table, words):
        self.qc_table = table
        self.qc_words = words

        def cell(v):
            if isinstance(v, (float, np.floating)):
                return round(float(v), 3)
            return v if isinstance(v, (int, bool, str, np.integer, np.bool_)) else str(v)

        self.qc_view.value = {c: [cell(v) for v in table[c]] for c in _QC_SHOWN if c in table.columns}
        bad = int((~table["ok"].astype(bool)).sum())
        head = f"{len(table)} surface{'s' if len(table) != 1 else ''}, {bad} failed QC"
        # one fact per line: the dock is narrow, and a wrapped QLabel in a form row does not grow
        lines = [ln for w in words[:8] for ln in w.replace(": OK: ", ": OK\n  ").replace("; ", "\n  ").split("\n")]
        self.qc_label.value = head
        self.qc_text.value = "\n".join(lines)
        tv = self.qc_view.native
        tv.resizeColumnsToContents()
        tv.resizeRowsToContents()

    def _done(self, result):
        tuples, table, words = result
        self._show_qc(table, words)
        self._add(tuples)
