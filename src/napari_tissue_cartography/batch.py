"""Movies frame by frame: UV transfer through a time-lapse and batch projection.

From a list of frames (volume files or arrays, plus either one mesh per frame or a
segmentation recipe) to the projected movie ``(T, C, L, H, W)``: the reference UV map is
carried through the frames (:func:`~napari_tissue_cartography.transfer.propagate_uv`), then
each frame's volume is read, projected and written (one tif per frame through
:func:`~napari_tissue_cartography.io.write_projection`), one frame at a time so that memory
stays bounded by one volume plus the output. Progress is reported through a callback and a
job can be cancelled (a ``threading.Event`` or a callable).

The command line (``ntc batch``, ``ntc transfer``) lives in :mod:`.cli`.
"""

from __future__ import annotations

import glob as _glob
import re
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from .io import write_table
from .errors import EXPECTED_ERRORS, InputError, InputFileNotFoundError
from .transfer import METHODS, plot_qc, propagate_uv, qc_table
from .transfer.propagate import _cancelled
from .types import Mesh, Projection, Volume, as_volume

__all__ = [
    "expand_paths",
    "FrameResult",
    "BatchResult",
    "iter_batch_projection",
    "batch_project",
    "transfer_meshes",
    "console_progress",
]


# ----------------------------------------------------------------------------------------
# inputs
# ----------------------------------------------------------------------------------------
def _natural_key(p: Path):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", str(p))]


def expand_paths(spec, name: str = "paths", must_exist: bool = True) -> list[Path]:
    """Expand a glob pattern, a folder, or a list of paths/patterns to a naturally sorted list.

    ``frame_2.tif`` sorts before ``frame_10.tif``. A pattern that matches nothing, a missing
    file or an empty result is an :class:`~napari_tissue_cartography.InputError` naming
    ``name``.
    """
    if isinstance(spec, (str, Path)):
        spec = [spec]
    out: list[Path] = []
    for s in spec:
        s = str(s)
        if any(ch in s for ch in "*?["):
            hits = sorted((Path(h) for h in _glob.glob(s)), key=_natural_key)
            if not hits:
                raise InputError(f"{name}: the pattern {s!r} matches no file")
            out += hits
        else:
            p = Path(s)
            if p.is_dir():
                hits = sorted((q for q in p.iterdir() if q.is_file() and not q.name.startswith(".")), key=_natural_key)
                if not hits:
                    raise InputError(f"{name}: the folder {p} is empty")
                out += hits
            elif must_exist and not p.exists():
                raise InputFileNotFoundError(f"{name}: file not found: {p}", p)
            elif must_exist and not p.is_file():
                raise InputError(f"{name}: {p} is not a regular file")
            else:
                out.append(p)
    if not out:
        raise InputError(f"{name}: no file given")
    return out


def _frame_list(spec, name, kind):
    """Paths or in-memory objects of one kind (Mesh / Volume) as a list."""
    if spec is None:
        return None
    if kind is Volume and isinstance(spec, (str, Path)) and not any(ch in str(spec) for ch in "*?["):
        frames = _movie_frames(Path(spec))  # one movie file: its frames
        if frames is not None:
            return frames
    if isinstance(spec, (str, Path)):
        return expand_paths(spec, name)
    if kind is Volume and hasattr(spec, "ndim") and not isinstance(spec, Volume):
        arr = spec
        if arr.ndim not in (4, 5):
            raise InputError(f"{name}: expected a (T, Z, Y, X) or (T, C, Z, Y, X) array, got shape {arr.shape}")
        return [arr[t] for t in range(arr.shape[0])]
    items = list(spec)
    if not items:
        raise InputError(f"{name}: the list is empty")
    out = []
    for i, it in enumerate(items):
        if isinstance(it, (str, Path)):
            p = Path(it)
            if any(ch in str(it) for ch in "*?["):
                out += expand_paths(str(it), f"{name}[{i}]")
                continue
            if not p.exists():
                raise InputFileNotFoundError(f"{name}[{i}]: file not found: {p}", p)
            if not p.is_file():
                raise InputError(f"{name}[{i}]: {p} is not a regular file")
            out.append(p)
        else:
            out.append(it)
    return out


def _load_mesh(item, name) -> Mesh:
    if isinstance(item, Mesh):
        return item
    from .io import read_obj

    if not isinstance(item, (str, Path)):
        raise InputError(f"{name}: expected a Mesh or the path of an OBJ file, got {type(item).__name__}")
    try:
        return read_obj(item)
    except FileNotFoundError as e:
        raise InputFileNotFoundError(f"{name}: file not found: {item}", item) from e


def _movie_frames(p: Path) -> list | None:
    """``[(path, t), ...]`` for a single file or OME-Zarr image with a time axis, else None."""
    from .io import n_frames
    from .io.zarr import is_ome_zarr

    if not (is_ome_zarr(p) or p.is_file()):
        return None
    try:
        nt = n_frames(p)
    except InputError:
        return None  # read_volume says what is wrong when the frame is read
    return [(p, t) for t in range(nt)] if (nt > 1 or is_ome_zarr(p)) else None


def _load_volume(item, name, spacing, lazy=None) -> Volume:
    if isinstance(item, Volume):
        return as_volume(item, spacing)
    if isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], (str, Path)):
        from .io import read_volume  # frame t of a movie file (only that frame is read)

        return read_volume(item[0], spacing=spacing, t=item[1], lazy=lazy)
    if isinstance(item, (str, Path)):
        from .io import read_volume

        try:
            return read_volume(item, spacing=spacing, lazy=lazy)
        except FileNotFoundError as e:
            raise InputFileNotFoundError(f"{name}: file not found: {item}", item) from e
    return as_volume(np.asarray(item) if not hasattr(item, "ndim") else item, spacing)


# keys of the old recipe form {"segment": {...}, "marching_cubes": {...}} -> MeshRecipe fields
_OLD_SEGMENT_KEYS = {"channel": "channel", "threshold": "threshold", "sigma": "sigma", "inside": "inside",
                     "fill_holes": "fill_holes", "largest_component": "largest_component", "opening": "opening",
                     "closing": "closing", "method": "method", "iterations": "level_set_iterations",
                     "smoothing": "level_set_smoothing", "balloon": "balloon", "downsample": "downsample"}
_OLD_MC_KEYS = {"level": "level", "step_size": "step_size", "largest_component": "largest_mesh_component"}


def _recipe_from_old_form(recipe: dict):
    """The MeshRecipe of the old form: :func:`~napari_tissue_cartography.segment`'s and
    :func:`~napari_tissue_cartography.surface.marching_cubes`' own defaults (no smoothing
    sigma, no Taubin, no remeshing, the largest mesh component), as that form always meant."""
    from .pipeline import MeshRecipe

    unknown = set(recipe) - {"segment", "marching_cubes"}
    if unknown:
        raise InputError(f"recipe: unknown keys {sorted(unknown)}; expected 'segment' and 'marching_cubes'")
    kw = dict(sigma=0.0, smooth_iterations=0, target_edge_length=None, largest_mesh_component=True)
    for part, keys in (("segment", _OLD_SEGMENT_KEYS), ("marching_cubes", _OLD_MC_KEYS)):
        sub = recipe.get(part, {})
        if not isinstance(sub, dict):
            raise InputError(f"recipe[{part!r}]: expected a dict of keyword arguments, got {type(sub).__name__}")
        bad = sorted(set(sub) - set(keys))
        if bad:
            raise InputError(f"recipe[{part!r}]: unsupported keys {bad}; supported: {sorted(keys)} "
                             "(or give a MeshRecipe dict, or a callable)")
        kw.update({keys[k]: v for k, v in sub.items()})
    if kw.get("level") is None:
        kw.pop("level", None)
    return MeshRecipe(**kw)


def _mesh_from_recipe(vol: Volume, recipe) -> Mesh:
    """Segment a volume and mesh it with :func:`~napari_tissue_cartography.pipeline.mesh_from_volume`.

    ``recipe``: a :class:`~napari_tissue_cartography.pipeline.MeshRecipe` or its dict
    (:meth:`~napari_tissue_cartography.pipeline.MeshRecipe.to_dict`, the napari widget's
    defaults for missing keys), the old form ``{"segment": {...}, "marching_cubes": {...}}``
    (keyword arguments of :func:`~napari_tissue_cartography.segment` and
    :func:`~napari_tissue_cartography.surface.marching_cubes`, read with their own defaults),
    or a callable ``recipe(volume) -> Mesh``."""
    from .pipeline import MeshRecipe, mesh_from_volume

    if callable(recipe) and not isinstance(recipe, MeshRecipe):
        m = recipe(vol)
        if not isinstance(m, Mesh):
            raise InputError(f"recipe: the callable returned {type(m).__name__}, expected a Mesh")
        return m
    if isinstance(recipe, dict) and ("segment" in recipe or "marching_cubes" in recipe):
        recipe = _recipe_from_old_form(recipe)
    elif not isinstance(recipe, (dict, MeshRecipe)):
        raise InputError(f"recipe: expected a MeshRecipe, a dict or a callable, got {type(recipe).__name__}")
    return mesh_from_volume(vol, MeshRecipe.from_dict(recipe))


def _check_out_dir(out_dir) -> Path | None:
    """``out_dir`` as a Path that is a folder or can become one (checked before any work)."""
    if out_dir is None:
        return None
    try:
        out = Path(out_dir)
    except TypeError:
        raise InputError(f"out_dir: expected a folder path, got {type(out_dir).__name__}") from None
    if out.exists() and not out.is_dir():
        raise InputError(f"out_dir: {out} exists and is not a folder; expected a folder to write into")
    parent = next((q for q in out.parents if q.exists()), None)
    if parent is not None and not parent.is_dir():
        raise InputError(f"out_dir: {parent} is a file, so the folder {out} cannot be made")
    return out


def _check_projection_args(size, offsets, grid, channels, n_frames: int, stack: bool):
    """The projection arguments of a batch job, checked before any frame is read or meshed:
    the same checks as :func:`~napari_tissue_cartography.project`, plus the memory of one frame
    and (with ``stack``) of the whole movie (at least one channel per frame)."""
    from ._project import _check_grid, _check_memory, _check_offsets, _check_size

    grid = _check_grid(grid)
    h, w = _check_size(size, grid)
    offs = _check_offsets(offsets)
    if channels is not None and not isinstance(channels, (str, int, np.integer)):
        try:
            n_ch = len(channels)
        except TypeError:
            raise InputError(f"channels: expected an index, a name or a sequence of them, got {channels!r}") from None
        if n_ch == 0:
            raise InputError("channels: expected at least one channel")
    else:
        n_ch = 1
    _check_memory(h * w * (4 * n_ch * len(offs) + 36), f"a {n_ch}×{len(offs)}×{h}×{w} projection per frame",
                  "size, offsets")
    if stack:
        _check_memory(n_frames * n_ch * len(offs) * h * w * 4,
                      f"the stacked movie of {n_frames} frames × {n_ch}×{len(offs)}×{h}×{w} (stack=False keeps "
                      "only the files)", "size, offsets")


# ----------------------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------------------
@dataclass
class FrameResult:
    """One frame of a batch job.

    Attributes
    ----------
    index : int
    projection : Projection or None
        None when the frame failed (see ``qc["reason"]``).
    mesh : Mesh or None
        The transferred mesh of this frame.
    qc : dict
        The frame's QC row (``ok``, ``reason``, distances in µm, ...).
    files : list of Path
        Files written for this frame.
    status : {"done", "failed", "skipped"}
        "skipped": already complete in a resumed movie store.
    n_frames : int
        Frames in the movie (a cancelled job yields fewer).
    """

    index: int
    projection: Projection | None
    mesh: Mesh | None
    qc: dict
    files: list = field(default_factory=list)
    status: str = "done"
    n_frames: int = 0


@dataclass
class BatchResult:
    """A whole batch job.

    Attributes
    ----------
    data : (T, C, L, H, W) float32 array or None
        The projected movie (NaN frames where a frame failed); None with ``stack=False``.
    qc : pandas.DataFrame
        One row per frame.
    meshes : list of Mesh or None
    files : list of Path
        Everything written (projections, meshes, ``qc.csv``, ``qc.svg``).
    cancelled : bool
    offsets : (L,) float
    metadata : dict
        ``seconds``, ``counts`` (frames done / failed / skipped), channel names, spacing, grid.
    store : Path or None
        The movie store (``out=``).
    positions, normals : (T, 3, H, W) float32 or None
        The per-frame geometry with ``stack=True`` (NaN where a frame failed).
    """

    data: Any
    qc: Any
    meshes: list
    files: list
    cancelled: bool = False
    offsets: np.ndarray | None = None
    metadata: dict = field(default_factory=dict)
    store: Path | None = None
    positions: np.ndarray | None = None
    normals: np.ndarray | None = None

    def projection(self, t: int) -> Projection:
        """Frame ``t`` as a :class:`Projection` with its own positions and normals (from the
        store, or from the stacked arrays)."""
        if self.store is not None:
            from .io.zarr import open_movie

            return open_movie(self.store).projection(t)
        if self.data is None or self.positions is None:
            raise InputError("projection: this result kept no frames (stack=False and no out=)")
        if not np.isfinite(self.positions[t]).any():
            raise InputError(f"projection: frame {t} failed (see qc)")
        return Projection(self.data[t], self.positions[t], self.normals[t], self.offsets,
                          grid=self.metadata.get("grid", "center"), spacing=self.metadata.get("spacing"),
                          channel_names=self.metadata.get("channel_names"), metadata={"frame": int(t)})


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
        from .mesh import mesh_hash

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

    from .io.projection import _json_safe

    return json.loads(json.dumps(_json_safe(x), sort_keys=True, default=str))


def _open_store(out, overwrite, resume, params, shape_of, offsets, grid):
    """Lock and open (resume) or create the movie store; returns (store, lock fd)."""
    import os

    from .io.zarr import MovieStore, is_ome_zarr, lock_store, remove_store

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
                from .errors import OutputExistsError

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
    from ._batch_exec import Progress, mesh_frame, open_scheduler, project_frame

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
        from ._project import _channel_indices, _check_offsets, _check_size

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
    from .io.zarr import COMPLETE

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
        from .io.zarr import open_movie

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
    from ._batch_exec import console_progress as cp

    return cp(stream, quiet)


def transfer_meshes(
    reference,
    targets,
    *,
    key_frame: int = 0,
    mode: str = "chain",
    method: str = "shrinkwrap",
    out_dir=None,
    overwrite: bool = False,
    qc_thresholds: dict | None = None,
    progress=None,
    cancel=None,
    **options,
):
    """Transfer a reference UV mesh onto a list of target meshes; optionally write OBJs + QC.

    Parameters
    ----------
    reference : Mesh or path
    targets : glob str, folder, or list of paths / Mesh
    key_frame : int
        ``mode="chain"``: the target the reference lies on; the map is carried k → k±1 → ….
    mode : {"chain", "direct"}
        ``"direct"`` transfers the reference onto every target independently (for targets
        that are all close to the reference).
    method, qc_thresholds, progress, cancel, **options
        See :func:`~napari_tissue_cartography.transfer.propagate_uv`.
    out_dir : path, optional
        Writes ``<target stem>_uv.obj`` per target, ``qc.csv`` and ``qc.svg``.

    Returns
    -------
    meshes : list of Mesh or None
    table : pandas.DataFrame
    files : list of Path
    """
    from .transfer import transfer_qc, transfer_with_report

    if mode not in ("chain", "direct"):
        raise InputError(f"mode: expected 'chain' or 'direct', got {mode!r}")
    if method not in METHODS:
        raise InputError(f"method: expected one of {METHODS}, got {method!r}")
    out = _check_out_dir(out_dir)
    ref = _load_mesh(reference, "reference")
    if not ref.has_uv:
        raise InputError("reference: the mesh has no (complete) UV map to transfer")
    items = _frame_list(targets, "targets", Mesh)
    if items is None:
        raise InputError("targets: required (one mesh per frame)")
    tg = [_load_mesh(it, f"targets[{i}]") for i, it in enumerate(items)]
    names = [
        Path(it).stem if isinstance(it, (str, Path)) else (it.name or f"frame_{i:04d}") for i, it in enumerate(items)
    ]
    if len(set(names)) < len(names):  # same file names in different folders: keep them apart
        names = [f"{i:04d}_{nm}" for i, nm in enumerate(names)]
    if out is not None:
        if not overwrite:
            for p in [out / f"{nm}_uv.obj" for nm in names] + [out / "qc.csv", out / "qc.svg"]:
                if p.exists():
                    raise InputError(f"out_dir: {p} exists; pass overwrite=True")
        out.mkdir(parents=True, exist_ok=True)
    if mode == "chain":
        meshes, table = propagate_uv(
            ref, key_frame, tg, method, qc_thresholds=qc_thresholds, progress=progress, cancel=cancel, **options
        )
    elif mode == "direct":
        meshes, rows = [], []
        for i, t in enumerate(tg):
            if _cancelled(cancel):
                meshes.append(None)
                rows.append({"frame": i, "ok": False, "reason": "cancelled", "method": method})
                continue
            t0 = time.perf_counter()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    m, rep = transfer_with_report(ref, t, method=method, **options)
                row = transfer_qc(m, t, ref, thresholds=qc_thresholds)
                row.update(frame=i, source_frame=-1, method=method, rigid_scale=rep["rigid_scale"],
                           rigid_mean_distance=rep["rigid_mean_distance"],
                           inverted_repaired=rep["inverted_found"] - rep["inverted_remaining"])
            except EXPECTED_ERRORS as e:  # bad input, a file problem, a failed solver: this frame fails
                m = None
                row = {"frame": i, "ok": False, "reason": f"{type(e).__name__}: {e}", "method": method}
            row["seconds"] = time.perf_counter() - t0
            meshes.append(m)
            rows.append(row)
            if progress is not None:
                progress(i + 1, len(tg), row)
        table = qc_table(rows)
    else:
        raise InputError(f"mode: expected 'chain' or 'direct', got {mode!r}")
    table.insert(1, "name", [names[int(f)] for f in table["frame"]])
    files: list[Path] = []
    if out is not None:
        from .io import write_obj

        for nm, m in zip(names, meshes):
            if m is not None:
                files.append(Path(write_obj(m, out / f"{nm}_uv.obj", overwrite=overwrite)))
        files.append(write_table(table, out / "qc.csv", overwrite=overwrite))
        files.append(plot_qc(table, out / "qc.svg", overwrite=overwrite))
    return meshes, table, files
