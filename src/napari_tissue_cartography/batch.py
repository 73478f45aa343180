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


def _load_volume(item, name, spacing) -> Volume:
    if isinstance(item, Volume):
        return as_volume(item, spacing)
    if isinstance(item, (str, Path)):
        from .io import read_volume

        try:
            return read_volume(item, spacing=spacing)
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
    """

    index: int
    projection: Projection | None
    mesh: Mesh | None
    qc: dict
    files: list = field(default_factory=list)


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
    """

    data: np.ndarray | None
    qc: Any
    meshes: list
    files: list
    cancelled: bool = False
    offsets: np.ndarray | None = None
    metadata: dict = field(default_factory=dict)


def _report(progress, done, total, message):
    if progress is not None:
        progress(done, total, message)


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
    overwrite: bool = False,
    write_meshes: bool = True,
    direction: str = "both",
    transfer_options: dict | None = None,
    qc_thresholds: dict | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    cancel=None,
    _summary: dict | None = None,
    _stack: bool = False,
) -> Iterator[FrameResult]:
    """Project a movie frame by frame, yielding one :class:`FrameResult` per frame.

    Parameters
    ----------
    volumes : glob str, folder, list of paths / Volume / arrays, or (T, [C,] Z, Y, X) array
        One volume per frame (tif/h5 via :func:`~napari_tissue_cartography.read_volume`).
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
    overwrite : bool
        Replace existing outputs (otherwise an existing file is an error, checked before
        any work starts).
    direction, transfer_options, qc_thresholds
        Passed to :func:`~napari_tissue_cartography.transfer.propagate_uv`.
    progress : callable, optional
        ``progress(done, total, message)``; ``total`` counts meshing, transfer and
        projection steps.
    cancel : threading.Event or callable, optional
        Checked between frames; the generator stops early (frames not reached are not
        yielded; ``_summary["cancelled"]`` is set).

    Yields
    ------
    FrameResult
        In frame order. A failed frame (transfer refused, QC failure with no mesh, a
        projection error) is yielded with ``projection=None`` and the reason in ``qc``.

    Raises
    ------
    InputError
        Before any frame is read, meshed or written: a bad ``size`` / ``offsets`` / ``grid`` /
        ``channels`` / ``method`` / ``key_frame``, a projection larger than the memory left,
        frame lists of different lengths, a reference without UVs, an ``out_dir`` that is a file
        or already holds outputs (without ``overwrite``). Missing files:
        :class:`~napari_tissue_cartography.InputFileNotFoundError`.
    """
    from ._project import project

    summary = _summary if _summary is not None else {}
    summary.update(cancelled=False, files=[], meshes=[], qc=None)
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
    _check_projection_args(size, offsets, grid, channels, n, _stack)
    out = _check_out_dir(out_dir)
    ref = None
    if reference is not None:
        ref = _load_mesh(reference, "reference")
        if not ref.has_uv:
            raise InputError("reference: the mesh has no (complete) UV map to carry through the movie")
    if out is not None:
        if not overwrite and out.is_dir():
            clash = [p for p in out.glob("projection_*.tif")] + [p for p in (out / "qc.csv", out / "qc.svg")
                                                                 if p.exists()]
            if clash:
                raise InputError(
                    f"out_dir: {out} already holds outputs ({clash[0].name}, ...); pass overwrite=True"
                )
        out.mkdir(parents=True, exist_ok=True)
    n_mesh_steps = n if mesh_items is None else 0
    total = n_mesh_steps + (n if ref is not None else 0) + n
    done = 0

    # 1. one surface per frame (read, or made from the volume by the recipe)
    frame_meshes: list[Mesh] = []
    for i in range(n):
        if _cancelled(cancel):
            summary["cancelled"] = True
            return
        if mesh_items is not None:
            frame_meshes.append(_load_mesh(mesh_items[i], f"meshes[{i}]"))
        else:
            vol = _load_volume(vols[i], f"volumes[{i}]", spacing)
            frame_meshes.append(_mesh_from_recipe(vol, recipe))
            del vol
            done += 1
            _report(progress, done, total, f"meshed frame {i + 1}/{n}")

    # 2. the UV map through the movie
    if ref is not None:
        base = done

        def tick(d, tot, row):
            _report(progress, base + d, total, f"transferred frame {row['frame']} ({'ok' if row['ok'] else 'FAILED'})")

        tmeshes, table = propagate_uv(
            ref,
            k,
            frame_meshes,
            method,
            direction=direction,
            qc_thresholds=qc_thresholds,
            progress=tick,
            cancel=cancel,
            **(transfer_options or {}),
        )
        done = base + n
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

    # 3. project frame by frame
    for i in range(n):
        if _cancelled(cancel):
            summary["cancelled"] = True
            # the QC table (and qc.csv) must not call frames without a projection ok
            for r in rows[i:]:
                r["ok"] = False
                r["reason"] = "cancelled (not projected)" + (f"; {r['reason']}" if r.get("reason") else "")
            break
        row = rows[i]
        m = tmeshes[i]
        files: list[Path] = []
        proj = None
        if m is None or (ref is None and not row["ok"]):
            row.setdefault("reason", "no mesh")
        else:
            try:
                vol = _load_volume(vols[i], f"volumes[{i}]", spacing)
                proj = project(vol, m, size, offsets=offsets, grid=grid, channels=channels)
                del vol
                proj.metadata.update(frame=i, qc_ok=bool(row["ok"]), qc_reason=row.get("reason", ""))
                if out is not None:
                    from .io import write_obj, write_projection

                    written = write_projection(proj, out / f"projection_{i:04d}.tif", overwrite=overwrite)
                    if isinstance(written, dict):
                        written = list(written.values())
                    elif not isinstance(written, (list, tuple)):
                        written = [written]
                    files += [Path(p) for p in written]
                    if write_meshes:
                        (out / "meshes").mkdir(exist_ok=True)
                        files.append(Path(write_obj(m, out / "meshes" / f"frame_{i:04d}.obj", overwrite=overwrite)))
            except EXPECTED_ERRORS as e:  # bad input, a file problem, a failed solver: this frame fails
                row["ok"] = False
                reason = f"projection failed: {type(e).__name__}: {e}"
                row["reason"] = f"{row['reason']}; {reason}" if row.get("reason") else reason
                warnings.warn(f"batch: frame {i}: {reason}", RuntimeWarning, stacklevel=2)
                proj = None
        summary["files"] += files
        done += 1
        _report(progress, done, total, f"projected frame {i + 1}/{n}")
        yield FrameResult(i, proj, m, row, files)

    table = qc_table(rows)
    summary["qc"] = table
    if out is not None:
        summary["files"].append(write_table(table, out / "qc.csv", overwrite=overwrite))
        if ref is not None:
            summary["files"].append(plot_qc(table, out / "qc.svg", overwrite=overwrite))


def batch_project(volumes, meshes=None, reference=None, *, stack: bool = True, **kwargs) -> BatchResult:
    """Run :func:`iter_batch_projection` to the end and collect the movie.

    Parameters
    ----------
    volumes, meshes, reference, **kwargs
        See :func:`iter_batch_projection`.
    stack : bool
        Keep the projected movie in memory as one ``(T, C, L, H, W)`` float32 array (failed
        frames NaN). With ``stack=False`` only the files are written (bounded memory for
        long movies).

    Returns
    -------
    BatchResult
    """
    summary: dict = {}
    data = None
    first: Projection | None = None
    n_frames = None
    t0 = time.perf_counter()
    for fr in iter_batch_projection(volumes, meshes, reference, _summary=summary, _stack=stack, **kwargs):
        if n_frames is None:
            n_frames = len(summary.get("meshes") or [])
        if fr.projection is not None and stack:
            if data is None:
                first = fr.projection
                data = np.full((n_frames,) + fr.projection.data.shape, np.nan, dtype=np.float32)
            data[fr.index] = fr.projection.data
        elif fr.projection is not None and first is None:
            first = fr.projection
    meta = {"seconds": time.perf_counter() - t0}
    if first is not None:
        meta.update(channel_names=first.channel_names, spacing=first.spacing, grid=first.grid)
    return BatchResult(
        data=data,
        qc=summary.get("qc"),
        meshes=summary.get("meshes", []),
        files=summary.get("files", []),
        cancelled=bool(summary.get("cancelled")),
        offsets=None if first is None else first.offsets,
        metadata=meta,
    )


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
