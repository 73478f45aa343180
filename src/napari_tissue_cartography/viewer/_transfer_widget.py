"""Align & transfer dock widget: carry a UV map between Surface layers, no volume needed.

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

The widget only reads its inputs and runs :func:`mesh_transfer_step` in a worker (progress,
cancel); the QC is shown in words per target and as a table, and the results are Surface
layers ``"<target> (UV)"`` with the UV map and the QC row in their metadata, visible.
"""

from __future__ import annotations

import threading

import numpy as np
from magicgui.widgets import CheckBox, ComboBox, Label, PushButton, Select, SpinBox, Table, TextEdit

from ..errors import Cancelled, InputError
from ..transfer import METHODS
from ._base import _StepWidget
from ._layers import layer_kind, surface_to_mesh

__all__ = ["TransferWidget", "mesh_transfer_step", "TRANSFER_MODES", "landmark_layer_name"]

TRANSFER_MODES = ("one-to-all", "chain")
DIRECTIONS = ("both", "forward", "backward")
_QC_SHOWN = ["target", "ok", "mean_distance", "hausdorff", "inverted", "sliding_mean", "distortion_change",
             "landmark_error_mean", "reason"]


def landmark_layer_name(surface_name: str) -> str:
    """The name of the Points layer holding the landmarks of a surface."""
    return f"{surface_name} landmarks"


def split_time_surface(vertices, faces):
    """A T-stack (vertices (N, 4) with the frame index first) → one (vertices (V, 3), faces)
    per frame, in frame order."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    out = []
    for t in np.unique(v[:, 0]):
        sel = v[:, 0] == t
        new = np.full(len(v), -1, np.int64)
        new[sel] = np.arange(int(sel.sum()))
        ff = f[sel[f].all(1)]
        out.append((v[sel, 1:], new[ff]))
    return out


def uv_checker(squares: int = 8, size: int = 256) -> np.ndarray:
    """An RGB checker texture (size, size, 3) in [0, 1] whose hue runs along u and brightness
    along v: on a surface it shows where the UV map lies, and which way round."""
    import colorsys

    u = (np.arange(size) + 0.5) / size
    cu = np.floor(u * squares).astype(int)
    hue = np.array([colorsys.hsv_to_rgb(k / squares, 0.65, 1.0) for k in range(squares)])[cu]  # (W, 3)
    on = ((cu[None, :] + cu[:, None]) % 2 == 0)[..., None]  # rows are v (row 0 at v = 1)
    shade = np.linspace(1.0, 0.55, size)[:, None, None]
    return np.where(on, hue[None] * shade, 0.15 + 0.1 * shade).astype(np.float32)


def mesh_transfer_step(reference, targets, *, names, mode="one-to-all", key_frame=0, direction="both",
                       method="affine", scale=True, reference_landmarks=None, landmarks=None, cancel=None,
                       checker=True):
    """Step generator of the widget: yields progress messages, returns ``(layer tuples, qc table, words)``.

    ``targets`` are Meshes named by ``names``; ``landmarks`` one (K, 3) array or None per
    target. One-to-all: :func:`~napari_tissue_cartography.transfer.transfer_to_each`; chain:
    :func:`~napari_tissue_cartography.transfer.propagate_uv` from ``targets[key_frame]``
    (the reference's own landmarks are those of the key frame when the key target has none).
    Each result is a Surface layer tuple ``"<name> (UV)"`` with ``metadata["ntc_qc_row"]``
    (and the mesh with its UV map in ``metadata["ntc_mesh"]``), textured with
    :func:`uv_checker` when ``checker``.

    Raises
    ------
    Cancelled
        ``cancel`` was set before the end (nothing is returned).
    """
    from ..transfer import propagate_uv, qc_in_words, transfer_to_each
    from ._layers import mesh_to_surface_tuple
    from ._timelapse_widget import _pump

    if mode not in TRANSFER_MODES:
        raise InputError(f"mode: expected one of {TRANSFER_MODES}, got {mode!r}")
    if direction not in DIRECTIONS:
        raise InputError(f"direction: expected one of {DIRECTIONS}, got {direction!r}")
    n = len(targets)
    yield f"transferring onto {n} surface{'s' if n != 1 else ''} ({mode}, {method})"

    def job(put):
        def tick(d, tot, row):
            i = int(row["frame"])
            put(f"transfer {d}/{tot}: {names[i]} ({'ok' if row.get('ok') else 'FAILED'})")

        if mode == "one-to-all":
            return transfer_to_each(reference, targets, method, reference_landmarks=reference_landmarks,
                                    landmarks=landmarks, progress=tick, cancel=cancel, scale=scale)
        lms = landmarks
        if lms is not None and reference_landmarks is not None and lms[key_frame] is None:
            lms = list(lms)
            lms[key_frame] = reference_landmarks
        return propagate_uv(reference, key_frame, targets, method, direction=direction, landmarks=lms,
                            progress=tick, cancel=cancel, scale=scale)

    meshes, table = yield from _pump(job, cancel)
    if (table["reason"].astype(str) == "cancelled").any():
        raise Cancelled("align & transfer: cancelled; nothing was added")
    yield "making layers"
    table.insert(1, "target", [names[int(i)] for i in table["frame"]])
    rows = table.to_dict("records")
    words = [qc_in_words(r, names[int(r["frame"])]) for r in rows]
    tuples = []
    for i, m in enumerate(meshes):
        if m is None or (mode == "chain" and i == key_frame):
            continue  # the key frame's map is the reference itself
        data, kw, lt = mesh_to_surface_tuple(m, f"{names[i]} (UV)", metadata={"ntc_qc_row": rows[i]},
                                             texture=uv_checker() if checker else None)
        kw["visible"] = True
        tuples.append((data, kw, lt))
    return tuples, table, words


class TransferWidget(_StepWidget):
    """Carry a UV map from a reference Surface layer onto other Surface layers (no volumes)."""

    what = "Align & transfer"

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
        """The chosen reference and the targets in layer order: [(layer, name, vertices, faces)]."""
        lays = [lay for lay in self.viewer.layers if lay in list(self.targets.value or [])]
        if not lays:
            raise InputError("targets: select the Surface layers to transfer onto")
        if self.reference.value is None:
            raise InputError("reference: choose the Surface layer with the UV map")
        return lays

    def _landmarks(self, name):
        from ._api import _points_world

        if not self.use_landmarks.value:
            return None
        lname = landmark_layer_name(name)
        if lname not in self.viewer.layers:
            return None
        pts = _points_world(self.viewer.layers[lname])
        return pts if len(pts) else None

    def _inputs(self):
        lays = self._surfaces()
        ref = surface_to_mesh(self.reference.value, require_uv=True)
        targets, names, lms = [], [], []
        if len(lays) == 1 and np.asarray(lays[0].data[0]).shape[1] == 4:  # a T-stack of surfaces
            from ..types import Mesh

            base = lays[0].name
            lm_all = self._landmarks(base)
            for t, (v, f) in enumerate(split_time_surface(lays[0].data[0], lays[0].data[1])):
                v = v * np.asarray(lays[0].scale)[-3:] + np.asarray(lays[0].translate)[-3:]
                targets.append(Mesh(v, f, name=f"{base} t={t}"))
                names.append(f"{base} t={t}")
                lms.append(self._landmarks(f"{base} t={t}") if lm_all is None else None)
        else:
            for lay in lays:
                targets.append(surface_to_mesh(lay))
                names.append(lay.name)
                lms.append(self._landmarks(lay.name))
        ref_lm = self._landmarks(self.reference.value.name)
        if all(lm is None for lm in lms):  # no target has landmarks: the reference's alone pair with nothing
            lms, ref_lm = None, None
        k = int(self.key_frame.value)
        if self.mode.value == "chain" and not 0 <= k < len(targets):
            raise InputError(f"key frame: {k} is out of range for {len(targets)} targets")
        return ref, targets, names, lms, ref_lm

    def add_landmark_layers(self, _=None):
        """Add an empty landmark Points layer for the reference and each target that has none
        (click on the surface in 3D to pick; the k-th point of each layer must be the same place)."""
        from ._api import add_seam_points_layer

        try:
            lays = [self.reference.value] + self._surfaces()
        except InputError as exc:
            self._fail(exc)
            return []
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
