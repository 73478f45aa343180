"""Inputs of a batch job: frame lists (globs, folders, movie files, arrays), meshes, volumes, recipes, output checks.

Part of :mod:`napari_tissue_cartography.batch`.
"""

from __future__ import annotations

import glob as _glob
import re
from pathlib import Path

import numpy as np

from ..errors import InputError, InputFileNotFoundError
from ..types import Mesh, Volume, as_volume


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
    from ..io import read_obj

    if not isinstance(item, (str, Path)):
        raise InputError(f"{name}: expected a Mesh or the path of an OBJ file, got {type(item).__name__}")
    try:
        return read_obj(item)
    except FileNotFoundError as e:
        raise InputFileNotFoundError(f"{name}: file not found: {item}", item) from e


def _movie_frames(p: Path) -> list | None:
    """``[(path, t), ...]`` for a single file or OME-Zarr image with a time axis, else None."""
    from ..io import n_frames
    from ..io.zarr import is_ome_zarr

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
        from ..io import read_volume  # frame t of a movie file (only that frame is read)

        return read_volume(item[0], spacing=spacing, t=item[1], lazy=lazy)
    if isinstance(item, (str, Path)):
        from ..io import read_volume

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
    from ..pipeline import MeshRecipe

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
    from ..pipeline import MeshRecipe, mesh_from_volume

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
    from .._project import _check_grid, _check_memory, _check_offsets, _check_size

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
