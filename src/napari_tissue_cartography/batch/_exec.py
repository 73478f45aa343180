"""How a batch job runs: the per-frame task, the scheduler (local or dask.distributed), progress.

:mod:`.batch` decides *what* a movie job does (frames, meshes, the UV chain, the store);
this module runs the per-frame projections either in this process, one after another, or
on a dask.distributed cluster (one task per frame: read the volume, project, write the
frame into the movie store, return the small QC row). The workers write the store
themselves, so neither the volumes nor the projections travel back to the client.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from ..errors import EXPECTED_ERRORS, InputError

__all__ = ["project_frame", "open_scheduler", "Progress", "console_progress"]


def _timing_free(row: dict) -> dict:
    """The QC row as the store keeps it: without wall-clock timings (a resumed run and an
    uninterrupted one must leave the same store)."""
    return {k: v for k, v in row.items() if k != "seconds"}


def project_frame(i, vol_item, mesh, row, *, spacing, size, offsets, grid, channels, own_uv,
                  store_path=None, out_dir=None, write_meshes=True, overwrite=False, keep=True):
    """Project frame ``i`` and write it (movie store and/or tif folder).

    Runs in the client (``scheduler=None``) or on a dask worker. Expected errors (bad input,
    a file problem, a failed solver) fail the frame; anything else is a bug and propagates.

    Returns
    -------
    (i, row, projection or None, files, failure reason or "")
    """
    from .. import _project
    from ._inputs import _load_volume

    row = dict(row)
    proj = None
    files: list[Path] = []
    failure = ""
    if mesh is None or (own_uv and not row["ok"]):
        row.setdefault("reason", "no mesh")
    else:
        try:
            vol = _load_volume(vol_item, f"volumes[{i}]", spacing)
            proj = _project.project(vol, mesh, size, offsets=offsets, grid=grid, channels=channels)
            del vol
            proj.metadata.update(frame=i, qc_ok=bool(row["ok"]), qc_reason=row.get("reason", ""))
            if out_dir is not None:
                from ..io import write_obj, write_projection

                out = Path(out_dir)
                written = write_projection(proj, out / f"projection_{i:04d}.tif", overwrite=overwrite)
                if isinstance(written, dict):
                    written = list(written.values())
                elif not isinstance(written, (list, tuple)):
                    written = [written]
                files += [Path(p) for p in written]
                if write_meshes:
                    (out / "meshes").mkdir(exist_ok=True)
                    files.append(Path(write_obj(mesh, out / "meshes" / f"frame_{i:04d}.obj", overwrite=overwrite)))
        except EXPECTED_ERRORS as e:  # this frame fails
            failure = f"projection failed: {type(e).__name__}: {e}"
            proj = None
    if failure:
        row["ok"] = False
        row["reason"] = f"{row['reason']}; {failure}" if row.get("reason") else failure
    if store_path is not None:
        from ..io.zarr import MovieStore

        store = MovieStore(store_path, "r+")
        if proj is not None and proj.data.shape != store.shape[1:]:
            failure = (f"projection failed: InputError: shape {proj.data.shape} (C, L, H, W) differs from the "
                       f"store's {store.shape[1:]} (another channel count than frame 0?)")
            row["ok"] = False
            row["reason"] = f"{row['reason']}; {failure}" if row.get("reason") else failure
            proj = None
        store.write_frame(i, proj, mesh, _timing_free(row))
    return i, row, (proj if keep else None), files, failure


def mesh_frame(i, vol_item, recipe, spacing):
    """Mesh frame ``i`` by the recipe (a task of the meshing phase)."""
    from ._inputs import _load_volume, _mesh_from_recipe

    vol = _load_volume(vol_item, f"volumes[{i}]", spacing)
    return _mesh_from_recipe(vol, recipe)


def open_scheduler(scheduler):
    """``(client, close)`` for ``scheduler``: None runs here (client None), an int starts a
    LocalCluster of that many one-thread worker processes, a ``distributed.Client`` is used as
    it is, a string is a scheduler address. ``close()`` ends what this call started."""
    if scheduler is None:
        return None, lambda: None
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as e:
        raise InputError("scheduler: needs dask.distributed (pip install 'dask[distributed]')") from e
    if isinstance(scheduler, Client):
        return scheduler, lambda: None
    if isinstance(scheduler, (bool, np.bool_)) or not isinstance(scheduler, (int, np.integer, str)):
        raise InputError(
            f"scheduler: expected None, a number of local workers, a dask.distributed Client or a scheduler "
            f"address, got {scheduler!r}"
        )
    if isinstance(scheduler, str):
        try:
            client = Client(scheduler, timeout="30s")
        except OSError as e:
            raise InputError(f"scheduler: cannot connect to {scheduler!r} ({e})") from e
        return client, client.close
    n = int(scheduler)
    if n < 1:
        raise InputError(f"scheduler: expected at least 1 worker, got {n}")
    # one thread per worker: the projection kernel holds a lock per process, so processes
    # (not threads) give the parallelism; no dashboard (a port per test run is noise)
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster)

    def close():
        client.close()
        cluster.close()

    return client, close


class Progress:
    """Counts a batch job's steps per phase and writes the messages ``progress`` receives.

    ``progress(done, total, message)`` keeps its meaning (``total`` counts the meshing,
    transfer and projection steps); ``message`` reads e.g. ``"project 7/20: frame 9 ok
    (done 6, failed 1, skipped 3; ETA 42 s)"``.
    """

    def __init__(self, callback, total: int):
        self.callback = callback
        self.total = int(total)
        self.done = 0
        self.counts = {"done": 0, "failed": 0, "skipped": 0}
        self._phase = None
        self._t0 = time.perf_counter()
        self._n_phase = 0
        self._k = 0
        self._worked = 0

    def phase(self, name: str, n: int) -> None:
        self._phase, self._n_phase, self._k, self._worked = name, int(n), 0, 0
        self._t0 = time.perf_counter()

    def eta(self) -> float | None:
        """Seconds left in this phase, from the mean time of its steps that did work."""
        if not self._worked:
            return None
        per = (time.perf_counter() - self._t0) / self._worked
        return per * (self._n_phase - self._k)

    def step(self, message: str, status: str | None = None) -> None:
        self.done += 1
        self._k += 1
        if status in self.counts:
            self.counts[status] += 1
        if status != "skipped":
            self._worked += 1
        if self.callback is None:
            return
        eta = self.eta()
        c = self.counts
        tail = f"done {c['done']}, failed {c['failed']}, skipped {c['skipped']}"
        if eta is not None and self._k < self._n_phase:
            tail += f"; ETA {eta:.0f} s"
        self.callback(self.done, self.total, f"{self._phase} {self._k}/{self._n_phase}: {message} ({tail})")


def console_progress(stream=None, quiet: bool = False):
    """A ``progress`` callback for the command line: one line per step on ``stream``
    (stderr by default), ``[done/total] message``; on a terminal the line is rewritten in
    place. ``quiet=True`` returns None (no progress)."""
    if quiet:
        return None
    stream = sys.stderr if stream is None else stream
    tty = bool(getattr(stream, "isatty", lambda: False)())

    def show(done, total, message):
        line = f"[{done}/{total}] {message}"
        if tty:
            stream.write("\r\x1b[K" + line + ("\n" if done >= total else ""))
        else:
            stream.write(line + "\n")
        stream.flush()

    return show
