"""The batch job: the UV chain in order, then the frames projected here or on a dask cluster, into files or a movie store.

Part of :mod:`napari_tissue_cartography.batch`.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from ..io import write_table
from ..errors import InputError
from ..transfer import METHODS, plot_qc, propagate_uv, qc_table
from ..transfer.propagate import _cancelled
from ..types import Mesh, Projection, Volume
from ._inputs import _check_out_dir, _check_projection_args, _frame_list, _load_mesh, _load_volume
from ._results import BatchResult, FrameResult


def _report(progress, done, total, message):
    if progress is not None:
        progress(done, total, message)


def _item_json(item):
    """A frame input as the store's parameters record it."""
    if isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], (str, Path)):
        return f"{item[0]}[t={item[1]}]"
    if isinstance(item, (str, Path)):
        return str(item)
    if isinstance(item, Mesh):
        from ..mesh import mesh_hash

        return f"mesh {mesh_hash(item)}"
    data = getattr(item, "data", item)
    return f"array {tuple(getattr(data, 'shape', ()))} {getattr(data, 'dtype', '')}"


def _recipe_json(recipe):
    if recipe is None or isinstance(recipe, dict):
        return recipe
    if hasattr(recipe, "to_dict"):
        return recipe.to_dict()
    return f"callable {getattr(recipe, '__qualname__', type(recipe).__name__)}"


def _normalised(x):
    import json

    from ..io.projection import _json_safe

    return json.loads(json.dumps(_json_safe(x), sort_keys=True, default=str))


def _open_store(out, overwrite, resume, params, shape_of, offsets, grid):
    """Lock and open (resume) or create the movie store; returns (store, lock fd)."""
    import os

    from ..io.zarr import MovieStore, is_ome_zarr, lock_store, remove_store

    out = Path(out)
    if not out.name.endswith(".zarr"):
        raise InputError(f"out: expected a name ending in .ome.zarr (or .zarr), got {out.name!r}")
    if not out.parent.is_dir():
        raise InputError(f"out: the folder {out.parent} does not exist")
    fd = lock_store(out)
    try:
        store = None
        if out.exists():
            if overwrite:
                remove_store(out)
            elif not resume:
                from ..errors import OutputExistsError

                raise OutputExistsError(f"out: {out} exists; pass resume=True to go on with it or overwrite=True", out)
            else:
                if not is_ome_zarr(out):
                    raise InputError(f"out: {out} exists and is not a movie store; choose another name")
                store = MovieStore(out, "r+")
                old = _normalised(store.parameters)
                if old != params:
                    diff = sorted(k for k in set(old) | set(params) if old.get(k) != params.get(k))
                    raise InputError(
                        f"out: {out} was made with other parameters ({', '.join(diff)}); pass overwrite=True "
                        "to replace it, or another name"
                    )
                store.remove_partial_files()
        if store is None:
            shape, names = shape_of()
            store = MovieStore.create(out, shape, parameters=params, offsets=offsets, grid=grid,
                                      channel_names=names, ngff=params.get("ngff", "0.5"))
    except BaseException:
        os.close(fd)
        raise
    return store, fd


# ----------------------------------------------------------------------------------------
# the job
# ----------------------------------------------------------------------------------------
def iter_batch_projection(
    volumes,
    meshes=None,
    reference=None,
    *,
    key_frame: int = 0,
    size=512,
    offsets=(0.0,),
    grid: str = "center",
    method: str = "shrinkwrap",
    recipe=None,
    spacing=None,
    channels=None,
    out_dir=None,
    out=None,
    scheduler=None,
    resume: bool = True,
    ngff: str = "0.5",
    overwrite: bool = False,
    write_meshes: bool = True,
    direction: str = "both",
    transfer_options: dict | None = None,
    qc_thresholds: dict | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    cancel=None,
    keep_projections: bool = True,
) -> Iterator[FrameResult]:
    """Project a movie frame by frame, yielding one :class:`FrameResult` per frame.

    Parameters
    ----------
    volumes : glob str, folder, movie file, list of paths / Volume / arrays, or (T, [C,] Z, Y, X) array
        One volume per frame (tif/h5/OME-Zarr via :func:`~napari_tissue_cartography.read_volume`).
        A single OME-Zarr image, tif hyperstack or h5 file with a time axis is the whole
        movie, read one frame at a time.
    meshes : glob str, folder or list of paths / Mesh, optional
        One surface per frame (µm, Z, Y, X). Without meshes, ``recipe`` makes them.
    reference : Mesh or path, optional
        The mesh with the UV map, lying on frame ``key_frame``; it is carried to every frame
        (:func:`~napari_tissue_cartography.transfer.propagate_uv`). Without a reference each
        frame's own mesh (which must have a UV map) is projected as is.
    key_frame : int
        Frame of the reference.
    size, offsets, grid, channels
        As for :func:`~napari_tissue_cartography.project` (offsets in µm along the normals).
    method : {"shrinkwrap", "rigid", "conformal"}
        Transfer method.
    recipe : MeshRecipe, dict or callable, optional
        A :class:`~napari_tissue_cartography.pipeline.MeshRecipe` or its dict (what
        ``ntc batch --recipe file.json`` reads), the old ``{"segment": {...},
        "marching_cubes": {...}}`` keyword arguments, or a callable ``volume -> Mesh``; used when ``meshes`` is None (the volumes are then read twice:
        once to mesh them, once to project them, one at a time).
    spacing : (3,) float, optional
        µm per voxel (Z, Y, X), overriding the files'.
    out_dir : str or Path, optional
        Where to write ``projection_{t:04d}.tif`` (+ sidecar) per frame, the transferred
        meshes ``meshes/frame_{t:04d}.obj`` (``write_meshes``), ``qc.csv`` and ``qc.svg``.
    out : str or Path, optional
        A movie store ``name.ome.zarr`` (see :mod:`napari_tissue_cartography.io.zarr`): the
        projection as an OME-Zarr image, per-frame positions, normals, meshes and QC rows,
        and the parameters. Read it with :func:`~napari_tissue_cartography.read_projection`
        ``(out, t=k)`` or :func:`~napari_tissue_cartography.open_movie`.
    scheduler : None, int, dask.distributed.Client or str
        Where the projections run: None here, one frame after another; an int starts a
        LocalCluster of that many worker processes; a Client (or a scheduler address) uses
        that cluster (the store must then lie on a file system the workers share). The UV
        chain always runs here, in order; the meshing (``recipe``) and projection of the
        frames run on the workers in parallel.
    resume : bool
        With ``out``: an existing store made with the same parameters is continued; frames
        already complete are skipped (failed frames are tried again). False: an existing
        store is an error unless ``overwrite``.
    ngff : {"0.5", "0.4"}
        NGFF version of a new store (0.5: zarr v3; 0.4: zarr v2).
    overwrite : bool
        Replace existing outputs (otherwise an existing file is an error, checked before
        any work starts).
    direction, transfer_options, qc_thresholds
        Passed to :func:`~napari_tissue_cartography.transfer.propagate_uv`.
    progress : callable, optional
        ``progress(done, total, message)``; ``total`` counts meshing, transfer and
        projection steps; the message names the phase and counts frames done / failed /
        skipped with an ETA (:func:`console_progress` prints them).
    cancel : threading.Event or callable, optional
        Checked between frames; the generator stops early (frames not reached are not
        yielded; :func:`batch_project` reports it as ``cancelled``). A cancelled store is resumable.
    keep_projections : bool
        Yield each frame's Projection (False: ``projection`` is None for frames written to
        ``out``, so that a cluster's workers send nothing big back).

    Yields
    ------
    FrameResult
        In frame order when run here; in completion order on a cluster. A failed frame
        (transfer refused, QC failure with no mesh, a projection error) is yielded with
        ``projection=None`` and the reason in ``qc``; ``status`` is "done", "failed" or
        "skipped" (complete in a resumed store).

    Raises
    ------
    InputError
        Before any frame is read, meshed or written: a bad ``size`` / ``offsets`` / ``grid`` /
        ``channels`` / ``method`` / ``key_frame``, a projection larger than the memory left,
        frame lists of different lengths, a reference without UVs, an ``out_dir`` that is a file
        or already holds outputs (without ``overwrite``). Missing files:
        :class:`~napari_tissue_cartography.InputFileNotFoundError`.
    """
    return _iter_batch_projection(summary={}, stack=False, **locals())


def _iter_batch_projection(volumes, meshes, reference, summary: dict, stack: bool, *, key_frame, size, offsets, grid, method,
                           recipe, spacing, channels, out_dir, out, scheduler, resume, ngff, overwrite,
                           write_meshes, direction, transfer_options, qc_thresholds, progress, cancel,
                           keep_projections) -> Iterator[FrameResult]:
    """:func:`iter_batch_projection`, filling ``summary`` (cancelled, files, meshes, qc, store,
    counts) for :func:`batch_project`; ``stack``: the caller keeps the whole movie in memory
    (its size is checked up front)."""
    from ._exec import Progress, mesh_frame, open_scheduler, project_frame

    summary.update(cancelled=False, files=[], meshes=[], qc=None, store=None, counts={})
    if method not in METHODS:
        raise InputError(f"method: expected one of {METHODS}, got {method!r}")
    vols = _frame_list(volumes, "volumes", Volume)
    if vols is None:
        raise InputError("volumes: required (one volume per frame)")
    n = len(vols)
    mesh_items = _frame_list(meshes, "meshes", Mesh)
    if mesh_items is None and recipe is None:
        raise InputError("meshes: give one mesh per frame, or a segmentation recipe (recipe=...)")
    if mesh_items is not None and len(mesh_items) != n:
        raise InputError(
            f"meshes: {len(mesh_items)} meshes for {n} volumes; the frame lists must have the same length"
        )
    k = int(key_frame)
    if k < 0:
        k += n
    if not 0 <= k < n:
        raise InputError(f"key_frame: {key_frame} is out of range for {n} frames")
    _check_projection_args(size, offsets, grid, channels, n, stack)
    ref = None
    if reference is not None:
        ref = _load_mesh(reference, "reference")
        if not ref.has_uv:
            raise InputError("reference: the mesh has no (complete) UV map to carry through the movie")
    outd = _check_out_dir(out_dir)
    if outd is not None:
        if not overwrite and outd.is_dir():
            clash = [p for p in outd.glob("projection_*.tif")] + [p for p in (outd / "qc.csv", outd / "qc.svg")
                                                                  if p.exists()]
            if clash:
                raise InputError(
                    f"out_dir: {outd} already holds outputs ({clash[0].name}, ...); pass overwrite=True"
                )
        outd.mkdir(parents=True, exist_ok=True)
    store = fd = None
    if out is not None:
        from .._project import _channel_indices, _check_offsets, _check_size

        h, w = _check_size(size, grid)
        offs = _check_offsets(offsets)
        params = _normalised({
            "n_frames": n, "size": [h, w], "offsets_um": offs.tolist(), "grid": grid, "method": method,
            "key_frame": k, "spacing": spacing, "channels": channels, "direction": direction,
            "transfer_options": transfer_options or {}, "qc_thresholds": qc_thresholds or {},
            "recipe": _recipe_json(recipe), "volumes": [_item_json(v) for v in vols],
            "meshes": None if mesh_items is None else [_item_json(m) for m in mesh_items],
            "reference": None if reference is None else _item_json(reference if isinstance(reference, (str, Path)) else ref),
            "ngff": ngff,
        })

        def shape_of():  # frame 0 read lazily: its channel count and names
            v0 = _load_volume(vols[0], "volumes[0]", spacing, lazy=True)
            ch = _channel_indices(v0, channels)
            return (n, len(ch), len(offs), h, w), [v0.channel_names[c] for c in ch]

        store, fd = _open_store(out, overwrite, resume, params, shape_of, offs, grid)
        summary["store"] = store.path
    client, close = (None, lambda: None)
    try:
        client, close = open_scheduler(scheduler)
        yield from _run(vols, mesh_items, ref, k, n, recipe, spacing, method, direction, transfer_options,
                        qc_thresholds, progress, cancel, size, offsets, grid, channels, outd, write_meshes,
                        overwrite, store, client, keep_projections, summary, Progress, mesh_frame, project_frame)
    finally:
        close()
        if fd is not None:
            import os

            os.close(fd)


def _run(vols, mesh_items, ref, k, n, recipe, spacing, method, direction, transfer_options, qc_thresholds,
         progress, cancel, size, offsets, grid, channels, outd, write_meshes, overwrite, store, client,
         keep_projections, summary, Progress, mesh_frame, project_frame):
    n_mesh_steps = n if mesh_items is None else 0
    prog = Progress(progress, n_mesh_steps + (n if ref is not None else 0) + n)

    # 1. one surface per frame (read, or made from the volume by the recipe)
    frame_meshes: list[Mesh] = []
    if mesh_items is not None:
        for i in range(n):
            if _cancelled(cancel):
                summary["cancelled"] = True
                return
            frame_meshes.append(_load_mesh(mesh_items[i], f"meshes[{i}]"))
    elif client is not None:
        prog.phase("mesh", n)
        futs = [client.submit(mesh_frame, i, vols[i], recipe, spacing, pure=False) for i in range(n)]
        try:
            for i, f in enumerate(futs):
                while not f.done():
                    if _cancelled(cancel):
                        summary["cancelled"] = True
                        return
                    time.sleep(0.05)
                frame_meshes.append(f.result())
                prog.step(f"meshed frame {i}", "done")
        finally:
            client.cancel([f for f in futs if not f.done()])
    else:
        prog.phase("mesh", n)
        for i in range(n):
            if _cancelled(cancel):
                summary["cancelled"] = True
                return
            frame_meshes.append(mesh_frame(i, vols[i], recipe, spacing))
            prog.step(f"meshed frame {i}", "done")

    # 2. the UV map through the movie (in order, here)
    if ref is not None:
        prog.phase("transfer", n)

        def tick(d, tot, row):
            prog.step(f"transferred frame {row['frame']} ({'ok' if row['ok'] else 'FAILED'})",
                      "done" if row["ok"] else "failed")

        tmeshes, table = propagate_uv(
            ref, k, frame_meshes, method, direction=direction, qc_thresholds=qc_thresholds,
            progress=tick, cancel=cancel, **(transfer_options or {}),
        )
        rows = table.to_dict("records")
        if any(r.get("reason") == "cancelled" for r in rows):
            summary["cancelled"] = True
            summary["qc"] = table
            return
    else:
        tmeshes = frame_meshes
        rows = []
        for i, m in enumerate(frame_meshes):
            ok = m.has_uv
            rows.append(
                {"frame": i, "ok": ok, "reason": "" if ok else "the frame's mesh has no UV map", "method": "own UV"}
            )
    del frame_meshes
    summary["meshes"] = tmeshes

    # 3. project frame by frame (here) or all at once (on the cluster's workers)
    prog.phase("project", n)
    prog.counts = {"done": 0, "failed": 0, "skipped": 0}
    status = store.status() if store is not None else np.zeros(n, np.uint8)
    from ..io.zarr import COMPLETE

    kw = dict(spacing=spacing, size=size, offsets=offsets, grid=grid, channels=channels, own_uv=ref is None,
              store_path=None if store is None else str(store.path), out_dir=None if outd is None else str(outd),
              write_meshes=write_meshes, overwrite=overwrite)
    todo = []
    for i in range(n):
        if status[i] == COMPLETE:  # resumed: already in the store
            fa = store._frame_attrs(i)
            rows[i] = dict(fa.get("qc") or rows[i])
            proj = store.projection(i) if keep_projections else None
            prog.step(f"frame {i} already complete", "skipped")
            yield FrameResult(i, proj, tmeshes[i], rows[i], [], status="skipped", n_frames=n)
        else:
            todo.append(i)

    def finished(res):
        i, row, proj, files, failure = res
        rows[i] = row
        summary["files"] += files
        if failure:
            warnings.warn(f"batch: frame {i}: {failure}", RuntimeWarning, stacklevel=3)
        st = "done" if (proj is not None or (store is not None and not failure and tmeshes[i] is not None
                                              and not (ref is None and not row["ok"]))) else "failed"
        prog.step(f"projected frame {i} ({'ok' if st == 'done' and row['ok'] else 'FLAGGED' if st == 'done' else 'FAILED'})", st)
        return FrameResult(i, proj, tmeshes[i], row, files, status=st, n_frames=n)

    stopped_at = None
    if client is None:
        for j, i in enumerate(todo):
            if _cancelled(cancel):
                stopped_at = todo[j:]
                break
            yield finished(project_frame(i, vols[i], tmeshes[i], rows[i], keep=keep_projections or store is None, **kw))
    else:
        from dask.distributed import as_completed

        # the meshes go to the workers once each; nothing big comes back unless asked
        futs = {client.submit(project_frame, i, vols[i], tmeshes[i], rows[i], pure=False,
                              keep=keep_projections, **kw): i for i in todo}
        left = set(todo)
        try:
            ac = as_completed(list(futs))
            while True:
                if _cancelled(cancel):
                    stopped_at = sorted(left)
                    break
                batch = ac.next_batch(block=False)
                if not batch:
                    if ac.is_empty():
                        break
                    time.sleep(0.05)
                    continue
                for f in batch:
                    res = f.result()  # a bug in a task re-raises here, with its traceback
                    left.discard(res[0])
                    yield finished(res)
        finally:
            client.cancel([f for f in futs if not f.done()])
    if stopped_at is not None:
        summary["cancelled"] = True
        # the QC table (and qc.csv) must not call frames without a projection ok
        for i in stopped_at:
            r = rows[i]
            r["ok"] = False
            r["reason"] = "cancelled (not projected)" + (f"; {r['reason']}" if r.get("reason") else "")

    table = qc_table(rows)
    summary["qc"] = table
    summary["counts"] = dict(prog.counts)
    if store is not None and stopped_at is None:
        store.finish()
    if outd is not None:
        summary["files"].append(write_table(table, outd / "qc.csv", overwrite=overwrite))
        if ref is not None:
            summary["files"].append(plot_qc(table, outd / "qc.svg", overwrite=overwrite))


def batch_project(
    volumes,
    meshes=None,
    reference=None,
    *,
    size,
    offsets=(0.0,),
    grid: str = "center",
    out=None,
    scheduler=None,
    resume: bool = True,
    stack: bool | None = None,
    **kwargs,
) -> BatchResult:
    """Run :func:`iter_batch_projection` to the end and collect the movie.

    Parameters
    ----------
    volumes, meshes, reference, size, offsets, grid, out, scheduler, resume, **kwargs
        See :func:`iter_batch_projection` (``out="name.ome.zarr"`` writes the movie store;
        ``scheduler`` runs the frames on a dask.distributed cluster; ``resume`` goes on with
        an interrupted store).
    stack : bool, optional
        Keep the projected movie in memory as one ``(T, C, L, H, W)`` float32 array (failed
        frames NaN), with the per-frame geometry. Default: True without ``out``; with ``out``
        False (memory bounded by the frame size and the number of workers, not by T), and
        ``data`` is then a lazy dask array over the store.

    Returns
    -------
    BatchResult
    """
    if stack is None:
        stack = out is None
    summary: dict = {}
    data = positions = normals = None
    first: Projection | None = None
    n_frames = None
    t0 = time.perf_counter()
    import inspect

    args = inspect.signature(iter_batch_projection).bind(
        volumes, meshes, reference, size=size, offsets=offsets, grid=grid, out=out, scheduler=scheduler,
        resume=resume, keep_projections=stack or out is None, **kwargs)
    args.apply_defaults()
    for fr in _iter_batch_projection(summary=summary, stack=stack, **args.arguments):
        if n_frames is None:
            n_frames = len(summary.get("meshes") or [])
        if fr.projection is not None and stack:
            if data is None:
                first = fr.projection
                data = np.full((n_frames,) + fr.projection.data.shape, np.nan, dtype=np.float32)
                positions = np.full((n_frames, 3) + fr.projection.shape, np.nan, dtype=np.float32)
                normals = np.full((n_frames, 3) + fr.projection.shape, np.nan, dtype=np.float32)
            data[fr.index] = fr.projection.data
            positions[fr.index] = fr.projection.positions
            normals[fr.index] = fr.projection.normals
        elif fr.projection is not None and first is None:
            first = fr.projection
    meta = {"seconds": time.perf_counter() - t0, "counts": summary.get("counts", {})}
    store = summary.get("store")
    if first is not None:
        meta.update(channel_names=first.channel_names, spacing=first.spacing, grid=first.grid)
    offs = None if first is None else first.offsets
    if store is not None:
        from ..io.zarr import open_movie

        mv = open_movie(store)
        if data is None:
            data = mv.data()
        offs = np.asarray(mv._ntc["offsets_um"])
        meta.setdefault("channel_names", list(mv._ntc["channel_names"]))
        meta.setdefault("grid", mv._ntc["grid"])
    return BatchResult(
        data=data,
        qc=summary.get("qc"),
        meshes=summary.get("meshes", []),
        files=summary.get("files", []),
        cancelled=bool(summary.get("cancelled")),
        offsets=offs,
        metadata=meta,
        store=store,
        positions=positions,
        normals=normals,
    )


def console_progress(stream=None, quiet: bool = False):
    """A ``progress`` callback for the command line (see ``_batch_exec.console_progress``):
    one ``[done/total] phase k/n: message (done d, failed f, skipped s; ETA e s)`` line per step
    on ``stream`` (stderr by default), rewritten in place on a terminal; None with ``quiet``."""
    from ._exec import console_progress as cp

    return cp(stream, quiet)
