"""Time-lapse dock widget: carry a reference UV map through a movie (and project every frame).

The widget only translates layers: the reference Surface layer becomes a
:class:`~napari_tissue_cartography.Mesh`, the frame meshes come from OBJ files (a glob), from
Surface layers, or from segmenting each frame (a
:class:`~napari_tissue_cartography.pipeline.MeshRecipe`: threshold and smoothing), the volumes from a 4D Image layer (T, Z, Y, X) (one channel) or files.
Two jobs:

* **project movie**: :func:`napari_tissue_cartography.batch.iter_batch_projection` (``chain``:
  the map goes k → k±1 → …; ``direct``: the reference is transferred onto every frame with
  :func:`~napari_tissue_cartography.batch.transfer_meshes`, then each frame is projected with
  its own map). The result is one time-lapse Image layer per channel, ``(L, T, 1, H, W)``
  (sliders for offset and time); with a movie store (``NAME.ome.zarr``) the frames are
  written there as they are done and the layers are read back lazily from the store; a
  cancelled or interrupted run is resumed by running again with *resume* ticked.
* **transfer meshes only** (like ``ntc transfer``): the transferred meshes come back as
  Surface layers, one per frame (the key frame's shown); with an output folder also
  ``<name>_uv.obj`` per frame, ``qc.csv`` and ``qc.svg``. No volume is read.

Both run in a napari ``thread_worker``; the library job itself runs in a helper thread whose
progress messages (``"transfer 3/20: …"``, ``"project 7/20: …"``, one per meshing, transfer and
projection step) are yielded one by one: each reaches the widget's status line and advances
napari's progress bar. Cancel stops between frames. Every QC row is shown in the widget's
table (failing frames flagged, with the reason).
"""

from __future__ import annotations

import queue
import threading
from pathlib import Path

import numpy as np
from magicgui.widgets import (
    CheckBox,
    ComboBox,
    FileEdit,
    FloatSpinBox,
    Label,
    LineEdit,
    PushButton,
    Select,
    SpinBox,
    Table,
)

from ..errors import Cancelled, InputError
from ..transfer import METHODS
from ._layers import layer_kind, surface_to_mesh
from ._base import _StepWidget

__all__ = ["TimelapseWidget", "timelapse_step", "transfer_step", "JOBS", "MODES", "DIRECTIONS"]

#: What this widget uses of the private ``_StepWidget`` base (``viewer/_base.py``):
#: ``__init__(viewer, **container_kwargs)`` setting ``viewer``, ``worker``, ``_status``,
#: ``_cancel`` and ``_busy_buttons``; ``_layer_box(label, kinds)``; ``_run(step, *args,
#: on_done=..., total=..., **kwargs)``; ``_fail(exc)``; ``_add(tuples)``; ``cancel()``.
#: tests/test_batch.py::test_timelapse_widget_step_widget_coupling checks each of them.
_STEP_WIDGET_API = ("__init__", "_layer_box", "_run", "_fail", "_add", "cancel")

_QC_SHOWN = ["frame", "ok", "status", "source_frame", "mean_distance", "hausdorff", "inverted", "conformal_p99",
             "reason"]

JOBS = ("project movie", "transfer meshes only")
MESH_SOURCES = ("files (glob)", "Surface layers", "segment each frame")
MODES = ("chain", "direct")
DIRECTIONS = ("both", "forward", "backward")


# -- the library job in a helper thread, its progress as yields ----------------------------------
def _pump(job, cancel):
    """Run ``job(put)`` in a helper thread; yield its progress messages (str) as they come.

    ``job`` calls ``put(message)`` for progress; its return value is this generator's. An
    exception of the job is raised here (its traceback kept). When this generator is closed
    early (the worker quit), ``cancel`` is set and the thread is waited for, so that nothing
    keeps writing after the step ended.
    """
    q: queue.Queue = queue.Queue()
    result: dict = {}

    def target():
        try:
            result["value"] = job(lambda m: q.put(("msg", str(m))))
        except BaseException as exc:  # handed to the worker thread, raised there
            result["error"] = exc
        finally:
            q.put(("end", None))

    th = threading.Thread(target=target, name="ntc-timelapse", daemon=True)
    th.start()
    try:
        while True:
            kind, msg = q.get()
            if kind == "end":
                break
            yield msg
    finally:
        if th.is_alive():
            if cancel is not None and hasattr(cancel, "set"):
                cancel.set()
            th.join()
    if "error" in result:
        raise result["error"]
    return result.get("value")


def _chosen(n: int, key_frame: int, direction: str) -> list[int]:
    if direction == "forward":
        return list(range(key_frame, n))
    if direction == "backward":
        return list(range(0, key_frame + 1))
    return list(range(n))


def _load_meshes(meshes) -> list:
    """A glob / folder / list of OBJ paths or Meshes → a list of Mesh."""
    from ..batch import expand_paths
    from ..io import read_obj

    if isinstance(meshes, (str, Path)):
        meshes = expand_paths(meshes, "meshes")
    return [m if not isinstance(m, (str, Path)) else read_obj(m) for m in meshes]


def _frame_items(meshes) -> list:
    """A glob / folder / list of OBJ paths or Meshes → a list of paths or Meshes (nothing read)."""
    from ..batch import expand_paths

    if isinstance(meshes, (str, Path)):
        return list(expand_paths(meshes, "meshes"))
    items = list(meshes)
    if not items:
        raise InputError("meshes: the list is empty")
    return items


def _direct_transfer(reference, meshes, *, key_frame, direction, method, cancel, put, out_dir=None,
                     overwrite=False):
    """The reference transferred onto every chosen frame independently (``transfer_meshes``
    with ``mode="direct"``; with ``out_dir`` its files): (the frame items, the transferred
    meshes or None where a transfer failed or a frame was not chosen, one QC row per frame)."""
    from ..batch import transfer_meshes

    items = _frame_items(meshes)
    n = len(items)
    k = key_frame + n if key_frame < 0 else key_frame
    if not 0 <= k < n:
        raise InputError(f"key_frame: {key_frame} is out of range for {n} frames")
    idx = _chosen(n, k, direction)

    def tick(d, tot, row):
        put(f"transfer {d}/{tot}: frame {idx[int(row['frame'])]} ({'ok' if row.get('ok') else 'FAILED'})")

    out, table, _ = transfer_meshes(reference, [items[i] for i in idx], mode="direct", method=method,
                                    cancel=cancel, progress=tick, out_dir=out_dir, overwrite=overwrite)
    rows = [{"frame": i, "ok": False, "reason": f"not computed (direction={direction})", "method": method}
            for i in range(n)]
    mapped = [None] * n
    for rec in table.to_dict("records"):
        j = int(rec["frame"])
        i = idx[j]
        rec["frame"] = i
        rec.pop("name", None)
        rows[i] = rec
        mapped[i] = out[j]
    if any(r.get("reason") == "cancelled" for r in rows):
        raise Cancelled("time-lapse: cancelled during the transfer")
    return items, mapped, rows


def timelapse_step(volumes, meshes, reference, *, spacing=None, key_frame=0, size=256, offsets=(0.0,),
                   method="shrinkwrap", mode="chain", direction="both", grid="center", out_dir=None, out=None,
                   resume=True, overwrite=False, cancel=None, name="timelapse", z_range=None, recipe=None):
    """Step generator of the *project movie* job: yields progress messages, returns
    ``(layer tuples, qc table)``.

    Parameters are those of :func:`~napari_tissue_cartography.batch.iter_batch_projection`;
    ``mode="direct"`` transfers the reference onto each frame independently (then projects
    every frame with its own map); ``out`` is a movie store ``NAME.ome.zarr`` (``resume``
    goes on with an interrupted one); ``meshes=None`` with a ``recipe``
    (:class:`~napari_tissue_cartography.pipeline.MeshRecipe`) segments and meshes every frame
    (chain mode). The movie is returned as one Image layer tuple per
    channel, data ``(L, T, 1, H, W)`` float32 (NaN where a frame failed), a movie projection
    (:func:`~._layers.movie_to_layer_tuples`, or :func:`~._movie.store_to_layer_tuples`
    read lazily from the store): every frame's Projection travels with it, so Measure,
    Distortion and Save take the frame the time slider shows.

    Raises
    ------
    Cancelled
        ``cancel`` was set before the end: nothing is returned; a movie store keeps the
        frames done (resumable).
    """
    from ..batch import iter_batch_projection
    from ..transfer import qc_table

    from ._layers import movie_to_layer_tuples
    from ._movie import store_to_layer_tuples

    if mode not in MODES:
        raise InputError(f"mode: expected one of {MODES}, got {mode!r}")
    if direction not in DIRECTIONS:
        raise InputError(f"direction: expected one of {DIRECTIONS}, got {direction!r}")
    if meshes is None and mode == "direct":
        raise InputError("mode: 'direct' needs the frame meshes; segmenting each frame works with 'chain'")
    out = None if out in (None, "") else str(out)
    yield "carrying the UV map through the frames"

    def job(put):
        transfer_rows = None
        vols, ms, ref = volumes, meshes, reference
        if mode == "direct":
            from ..types import Mesh

            items, mapped, transfer_rows = _direct_transfer(reference, meshes, key_frame=key_frame,
                                                            direction=direction, method=method, cancel=cancel,
                                                            put=put)
            # a frame without a map is projected with its bare mesh: batch marks it failed (no UV map)
            ms = []
            for m, it in zip(mapped, items):
                if m is None:
                    bare = _load_meshes([it])[0]
                    m = Mesh(bare.vertices, bare.faces)
                ms.append(m)
            ref = None
        results = []
        for fr in iter_batch_projection(
            vols, ms, ref, key_frame=key_frame, size=size, offsets=offsets, grid=grid, method=method,
            direction=direction, spacing=spacing, out_dir=out_dir, out=out, resume=resume, overwrite=overwrite,
            cancel=cancel, keep_projections=out is None, progress=lambda d, t, m: put(m), recipe=recipe,
        ):
            results.append(fr)
        return results, transfer_rows

    results, transfer_rows = yield from _pump(job, cancel)
    n = results[0].n_frames if results else None
    if n is None or len(results) < n:
        where = f"; the movie store {out} keeps the frames done: run again with resume" if out else ""
        raise Cancelled(f"time-lapse: cancelled before the end; nothing was added{where}")
    rows = []
    projections = [None] * n
    for fr in sorted(results, key=lambda r: r.index):
        row = dict(fr.qc)
        if transfer_rows is not None:  # direct: the transfer's QC, the projection's outcome
            row = dict(transfer_rows[fr.index], **{k: v for k, v in row.items() if k not in transfer_rows[fr.index]})
            if fr.status == "failed":
                row["ok"] = False
        row["frame"] = fr.index
        row["status"] = fr.status
        rows.append(row)
        projections[fr.index] = fr.projection
    table = qc_table(rows)
    yield "making layers"
    tuples = []
    if out is not None:
        tuples = store_to_layer_tuples(out, name=name, key_frame=int(key_frame), z_range=z_range,
                                       extra_metadata={"ntc_qc": table})
    elif any(p is not None for p in projections):
        tuples = movie_to_layer_tuples(projections, name=name, z_range=z_range, key_frame=key_frame,
                                       extra_metadata={"ntc_qc": table})
    return tuples, table


def transfer_step(reference, meshes, *, key_frame=0, mode="chain", direction="both", method="shrinkwrap",
                  out_dir=None, overwrite=False, cancel=None, name="transferred"):
    """Step generator of the *transfer meshes only* job (:func:`~napari_tissue_cartography.batch.transfer_meshes`,
    like ``ntc transfer``): yields progress messages, returns ``(surface layer tuples, qc table)``.

    One Surface layer tuple per frame whose transfer gave a mesh, named ``"<name> <t>"``
    (the key frame's visible, the others hidden), each with its QC row in
    ``metadata["ntc_qc_row"]``.
    """
    from ..batch import transfer_meshes

    from ._layers import mesh_to_surface_tuple

    if mode not in MODES:
        raise InputError(f"mode: expected one of {MODES}, got {mode!r}")
    if direction not in DIRECTIONS:
        raise InputError(f"direction: expected one of {DIRECTIONS}, got {direction!r}")
    yield "transferring the UV map"

    def job(put):
        if mode == "direct":
            from ..transfer import qc_table

            _, ms, rows = _direct_transfer(reference, meshes, key_frame=key_frame, direction=direction,
                                           method=method, cancel=cancel, put=put, out_dir=out_dir,
                                           overwrite=overwrite)
            return ms, qc_table(rows)

        def tick(d, tot, row):
            put(f"transfer {d}/{tot}: frame {row['frame']} ({'ok' if row.get('ok') else 'FAILED'})")

        ms, table, _ = transfer_meshes(reference, meshes, key_frame=key_frame, mode="chain", method=method,
                                       out_dir=out_dir, overwrite=overwrite, cancel=cancel, progress=tick,
                                       direction=direction)
        if (table["reason"].astype(str) == "cancelled").any():
            raise Cancelled("time-lapse: cancelled during the transfer")
        return ms, table

    ms, table = yield from _pump(job, cancel)
    yield "making layers"
    n = len(ms)
    k = key_frame + n if key_frame < 0 else key_frame
    rows = table.set_index("frame").to_dict("index") if "frame" in table else {}
    tuples = []
    for t, m in enumerate(ms):
        if m is None:
            continue
        meta = {"ntc_frame": t, "ntc_qc_row": rows.get(t)}
        data, kw, lt = mesh_to_surface_tuple(m, f"{name} {t}", metadata=meta)
        kw["visible"] = t == k
        tuples.append((data, kw, lt))
    return tuples, table


class TimelapseWidget(_StepWidget):
    """Carry a reference UV mesh through a movie: project every frame, or transfer the meshes only."""

    what = "Time-lapse"

    def __init__(self, napari_viewer):
        super().__init__(napari_viewer, labels=True)
        self.job = ComboBox(label="job", choices=list(JOBS), value=JOBS[0])
        self.reference = self._layer_box("reference (UV)", ("surface",))
        self.mesh_source = ComboBox(label="frame meshes", choices=list(MESH_SOURCES), value="files (glob)")
        self.threshold = LineEdit(label="threshold", value="otsu",
                                  tooltip="segmentation of each frame: 'otsu', 'li', ... or a number")
        self.sigma = FloatSpinBox(label="smoothing σ (px)", value=2.0, min=0.0, max=50.0, step=0.5)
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
        self.mode = ComboBox(label="transfer", choices=list(MODES), value="chain",
                             tooltip="chain: key frame → its neighbours → …; direct: the reference onto every frame")
        self.direction = ComboBox(label="direction", choices=list(DIRECTIONS), value="both")
        self.method = ComboBox(label="method", choices=list(METHODS), value="shrinkwrap")
        self.size = SpinBox(label="size (px)", value=256, min=8, max=8192, step=64)
        self.offsets = LineEdit(label="offsets µm", value="0")
        self.grid = ComboBox(label="grid", choices=["center", "btc"], value="center")
        self.store = LineEdit(label="movie store", value="",
                              tooltip="NAME.ome.zarr: the frames are written there as they are done (resumable)")
        self.resume = CheckBox(value=True, text="resume an interrupted store")
        self.out_dir = FileEdit(label="output folder", mode="d", value="")
        self.overwrite = CheckBox(value=False, text="overwrite")
        self.name = LineEdit(label="name", value="timelapse")
        self.run_button = PushButton(text="Run")
        self.run_button.changed.connect(self.run)
        self.qc_label = Label(value="")
        self.qc_view = Table(value={c: [] for c in _QC_SHOWN})
        self.qc_view.native.setMinimumHeight(160)  # grows with the rows (see _show_qc)
        self._busy_buttons = [self.run_button]
        self._event = None
        self.qc_table = None
        self._z_range = None
        #: the progress messages of the last run, in order (each also went to the status line
        #: and advanced napari's progress bar)
        self.messages: list[str] = []
        self.extend([self.job, self.reference, self.mesh_source, self.mesh_glob, self.mesh_layers, self.threshold,
                     self.sigma,
                     self.volume_source, self.volume_layer, self.volume_glob, self.key_frame, self.mode,
                     self.direction, self.method, self.size, self.offsets, self.grid, self.store, self.resume,
                     self.out_dir, self.overwrite, self.name, self.run_button, self._cancel, self._status,
                     self.qc_label, self.qc_view])
        for w in (self.job, self.mesh_source, self.volume_source):
            w.changed.connect(self._sources_changed)
        self._sources_changed()

    def _sources_changed(self, _=None):
        project = self.job.value == JOBS[0]
        files = self.mesh_source.value == "files (glob)"
        segment = self.mesh_source.value == "segment each frame"
        self.mesh_glob.visible = files
        self.mesh_layers.visible = self.mesh_source.value == "Surface layers"
        self.threshold.visible = self.sigma.visible = segment and project
        vfiles = self.volume_source.value == "files (glob)"
        for w in (self.volume_source, self.size, self.offsets, self.grid, self.store, self.resume):
            w.visible = project
        self.volume_glob.visible = project and vfiles
        self.volume_layer.visible = project and not vfiles

    # inputs -----------------------------------------------------------------------------
    def _meshes(self):
        if self.mesh_source.value == "segment each frame":
            if self.job.value == JOBS[1]:
                raise InputError("frame meshes: 'transfer meshes only' needs meshes (OBJ files or Surface layers)")
            return None
        if self.mesh_source.value == "files (glob)":
            meshes = self.mesh_glob.value.strip()
            if not meshes:
                raise InputError("mesh files: give a glob pattern such as 'meshes/*.obj'")
            return meshes
        lays = list(self.mesh_layers.value or [])
        if not lays:
            raise InputError("mesh layers: select one Surface layer per frame (in frame order)")
        return [surface_to_mesh(lay) for lay in lays]

    def _out_dir(self):
        out = str(self.out_dir.value).strip()
        return None if out in ("", ".") else out

    def _inputs(self):
        from ._layers import _layer_spacing
        from ._steps import parse_offsets

        ref = surface_to_mesh(self.reference.value, require_uv=True)
        meshes = self._meshes()
        spacing = None
        if self.volume_source.value == "4D Image layer":
            lay = self.volume_layer.value
            if lay is None:
                raise InputError("4D image: choose an Image layer with axes (T, Z, Y, X)")
            volumes = lay.data
            spacing = _layer_spacing(lay)
            nz = int(volumes.shape[1])
            self._z_range = (-spacing[0] / 2, (nz - 1) * spacing[0] + spacing[0] / 2)
            spacing = tuple(float(s) for s in spacing)
        else:
            volumes = self.volume_glob.value.strip()
            if not volumes:
                raise InputError("volume files: give a glob pattern such as 'frames/*.tif'")
        offs = tuple(float(o) for o in parse_offsets(self.offsets.value))
        store = self.store.value.strip() or None
        if store is not None and not store.rstrip("/").endswith(".zarr"):
            raise InputError(f"movie store: expected a name ending in .ome.zarr, got {store!r}")
        return volumes, meshes, ref, spacing, offs, store

    # running ----------------------------------------------------------------------------
    def run(self, _=None):
        """Start the job in a thread worker (returns the worker, or None on bad input)."""
        worker = self._start()
        if worker is not None:
            self.messages = []
            worker.yielded.connect(lambda m: self.messages.append(m) if isinstance(m, str) else None)
        return worker

    def _start(self):
        self._z_range = None
        common = dict(key_frame=int(self.key_frame.value), mode=self.mode.value, direction=self.direction.value,
                      method=self.method.value, out_dir=self._out_dir(), overwrite=bool(self.overwrite.value))
        try:
            if self.job.value == JOBS[1]:
                ref = surface_to_mesh(self.reference.value, require_uv=True)
                meshes = self._meshes()
                n = len(meshes) if isinstance(meshes, list) else None
                self._event = threading.Event()
                return self._run(transfer_step, ref, meshes, cancel=self._event,
                                 name=self.name.value or "transferred", on_done=self._transfer_done,
                                 total=(n + 2) if n else 0, **common)
            volumes, meshes, ref, spacing, offs, store = self._inputs()
            n = volumes.shape[0] if hasattr(volumes, "shape") else (len(meshes) if isinstance(meshes, list) else None)
            recipe = None
            if meshes is None:
                from ..pipeline import MeshRecipe

                th = self.threshold.value.strip() or "otsu"
                try:
                    th = float(th)
                except ValueError:
                    pass
                recipe = MeshRecipe(threshold=th, sigma=float(self.sigma.value))
        except InputError as exc:
            self._fail(exc)
            return None
        self._event = threading.Event()
        return self._run(
            timelapse_step, volumes, meshes, ref, spacing=spacing, size=int(self.size.value), offsets=offs,
            grid=self.grid.value, out=store, resume=bool(self.resume.value), cancel=self._event,
            name=self.name.value or "timelapse", z_range=self._z_range, on_done=self._done, recipe=recipe,
            total=((3 if recipe is not None else 2) * n + 2) if n else 0, **common,
        )

    def cancel(self, _=None):
        """Stop after the current frame; nothing is added (a movie store keeps the frames done)."""
        running = self.worker is not None
        if self._event is not None:
            self._event.set()
        super().cancel()
        store = self.store.value.strip()
        if running and store and self.job.value == JOBS[0]:
            from napari.utils.notifications import show_info

            show_info(f"Time-lapse: the movie store {store} keeps the frames done; Run again with "
                      "'resume' ticked to finish it")

    def _show_qc(self, table):
        self.qc_table = table
        if table is None:
            return
        def cell(v):
            if isinstance(v, (float, np.floating)):
                return round(float(v), 4)
            return v if isinstance(v, (int, bool, str, np.integer, np.bool_)) else str(v)

        self.qc_view.value = {c: [cell(v) for v in table[c]] for c in _QC_SHOWN if c in table.columns}
        bad = int((~table["ok"].astype(bool)).sum())
        self.qc_label.value = f"{len(table)} frames, {bad} flagged" + (" (see the reason column)" if bad else "")
        tv = self.qc_view.native
        tv.resizeRowsToContents()
        tv.resizeColumnsToContents()
        # every row visible (up to 25; beyond, the table scrolls)
        rows_h = sum(tv.rowHeight(i) for i in range(min(len(table), 25)))
        tv.setMinimumHeight(min(max(160, rows_h + tv.horizontalHeader().height() + 24), 720))

    def _done(self, result):
        tuples, table = result
        self._show_qc(table)
        self._add(tuples)
        from ._api import show_projection_layer

        show_projection_layer(self.viewer, tuples)

    def _transfer_done(self, result):
        tuples, table = result
        self._show_qc(table)
        self._add(tuples)
