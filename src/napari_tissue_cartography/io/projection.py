"""Projection files: ImageJ hyperstack tifs with a JSON sidecar, and btc's layout.

:func:`write_projection` writes four files for ``path = "out/embryo.tif"``:

``out/embryo.tif``
    The intensities, an ImageJ hyperstack float32 (L, C, H, W), axes ``ZCYX``: ImageJ's
    *slices* are the layers (normal offsets), its *channels* the channels. Rows go down the
    UV plane (row 0 is v = 1), columns along u. NaN outside the layout / the volume.
``out/embryo_positions.tif``, ``out/embryo_normals.tif``
    (3, H, W) float32, ImageJ axes ``CYX``: channel k is the mesh coordinate k, in µm and in
    the (Z, Y, X) order of the volume (same convention as the mesh vertices). NaN outside.
``out/embryo_best_focus_layer.tif``, ``out/embryo_<map>.tif`` (only when the projection has them)
    Per-pixel maps of the projection, each its own float32 tif (integer maps: their own integer type) on the (H, W) grid:
    the chosen layer of a ``reduce="best_focus"`` projection (``metadata["best_focus_layer"]``,
    (C, H, W), -1 where no layer had data) and the images of ``metadata["maps"]`` (name → (H, W)
    or (k, H, W), e.g. curvature and thickness maps). The sidecar lists them under
    ``"arrays"``; :func:`read_projection` puts them back where they were in ``metadata``.
``out/embryo.json``
    The sidecar: grid size and convention, offsets (µm), volume spacing (µm, Z Y X), axis
    orders, channel names, mesh hash, software version, calibration and the projection's
    metadata. :func:`read_projection` reads the four files back into a Projection.

Calibration. A UV pixel has no fixed size in µm (the map stretches the surface unevenly), so
the tifs carry a *nominal* pixel size: ``sqrt`` of the mean 3D area of one pixel of the
layout, in micron (from the positions: the cross product of the finite differences along
rows and columns). ImageJ measurements in µm are therefore averages, exact only where the map
is area-preserving; per-pixel areas come from ``area_factor``. The slice spacing is the
offset step in µm when the offsets are evenly spaced (else 1, and the sidecar lists the true
offsets). The sidecar records both, plus the UV step per pixel.

With ``png=True`` :func:`write_projection` also writes one grey PNG per channel and layer,
``out/embryo_<channel>[_l<k>].png``, oriented as Blender reads a UV texture (row 0 at v = 1)
with the intensity scaling recorded in the sidecar (:mod:`._texture`, docs/formats.md).

:func:`write_projection_btc` writes btc's layout for users who migrate:
``<stem>_projected.tif`` (layers, channels, H, W) float32, ImageJ ``ZCYX``, and
``<stem>_3d_coordinates.tif`` / ``<stem>_normals.tif`` (3, H, W) float32, ImageJ ``CYX``,
µm, array-axis order, NaN outside -- as btc's ``save_for_imageJ`` writes them.

All writers refuse to replace existing files unless ``overwrite=True`` (raising
:class:`~napari_tissue_cartography.io.obj.OutputExistsError`, a ``FileExistsError``) and
write atomically: each file goes to a temporary name beside its target and is moved into
place (one atomic rename or link, never over an existing file without ``overwrite``) only
after every file of the set was written.
"""

from __future__ import annotations

import json
import os
import secrets
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..types import Projection
from ..errors import OutputExistsError
from ._files import _move_into_place

__all__ = ["write_projection", "write_projection_btc", "read_projection", "projection_paths", "projection_arrays"]

FORMAT = "napari-tissue-cartography projection"
FORMAT_VERSION = 1

_GRID_TEXT = {
    "center": "pixel centres: pixel (i, j) is u = (j + 0.5)/W, v = 1 - (i + 0.5)/H; unit normals",
    "btc": (
        "btc (blender-tissue-cartography): pixel (i, j) is u = j/(W-1), v = 1 - i/(H-1); points within "
        "0.01 UV of the layout take the closest boundary value; normals are the un-normalised "
        "barycentric mix of the vertex normals"
    ),
}


def _stem(path) -> Path:
    try:
        p = Path(os.fspath(path))
    except TypeError:
        raise InputError(f"path: expected a file path (str or os.PathLike), got {type(path).__name__}") from None
    if p.suffix.lower() in (".tif", ".tiff", ".json"):
        p = p.with_suffix("")
    if p.name == "":
        raise InputError(f"path: {path!r} names no file")
    return p


def projection_paths(path, projection: Projection | None = None) -> dict[str, Path]:
    """The files of :func:`write_projection` for ``path`` (``.tif`` optional): the four
    always written, plus (given ``projection``) one per map of :func:`projection_arrays`."""
    s = _stem(path)
    out = {
        "data": s.with_name(s.name + ".tif"),
        "positions": s.with_name(s.name + "_positions.tif"),
        "normals": s.with_name(s.name + "_normals.tif"),
        "sidecar": s.with_name(s.name + ".json"),
    }
    if projection is not None:
        for key in projection_arrays(projection):
            out[key] = s.with_name(f"{s.name}_{key.split('/')[-1]}.tif")
    return out


def projection_arrays(projection: Projection) -> dict[str, np.ndarray]:
    """The per-pixel maps a projection carries in its metadata, written as tifs of their own:
    ``"best_focus_layer"`` and ``"maps/<name>"`` (arrays whose last two axes are the grid's)."""
    hw = tuple(projection.data.shape[-2:])
    meta = projection.metadata or {}
    out = {}
    a = meta.get("best_focus_layer")
    if isinstance(a, np.ndarray) and a.shape[-2:] == hw:
        out["best_focus_layer"] = a
    maps = meta.get("maps")
    if isinstance(maps, dict):
        for name, arr in maps.items():
            name = str(name)
            if not name or any(c in name for c in "/\\:*?<>|\0") or name in ("positions", "normals", "best_focus_layer"):
                raise InputError(f"projection: metadata['maps'] name {name!r} is not usable as a file name part")
            arr = np.asarray(arr)
            if arr.dtype.kind not in "biuf":  # a tif of complex / object values would drop or garble them
                raise InputError(f"projection: metadata['maps'][{name!r}] has dtype {arr.dtype}; expected real numbers")
            if arr.ndim not in (2, 3) or arr.shape[-2:] != hw:
                raise InputError(f"projection: metadata['maps'][{name!r}] has shape {arr.shape}; expected (H, W) or "
                                 f"(k, H, W) with (H, W) = {hw}")
            out[f"maps/{name}"] = arr
    return out


def _meta_without_arrays(meta: dict, keys) -> dict:
    """The projection's metadata without the maps written as tifs (the sidecar names them)."""
    out = dict(meta)
    if "best_focus_layer" in keys:
        out.pop("best_focus_layer", None)
    if any(k.startswith("maps/") for k in keys):
        rest = {k: v for k, v in (out.get("maps") or {}).items() if f"maps/{k}" not in keys}
        if rest:
            out["maps"] = rest
        else:
            out.pop("maps", None)
    return out


def _btc_paths(path) -> dict[str, Path]:
    s = _stem(path)
    if s.name.endswith("_projected"):
        s = s.with_name(s.name[: -len("_projected")])
    return {
        "data": s.with_name(s.name + "_projected.tif"),
        "positions": s.with_name(s.name + "_3d_coordinates.tif"),
        "normals": s.with_name(s.name + "_normals.tif"),
    }


def _check_targets(paths: dict[str, Path], overwrite: bool) -> None:
    for p in paths.values():
        if not p.parent.is_dir():
            raise InputError(f"{p}: the folder {p.parent} does not exist")
        if p.is_dir():
            raise InputError(f"{p}: is a directory, expected a file name to write")
        if p.exists() and not overwrite:
            # (no err.filename: OSError.__str__ would then drop the message)
            raise OutputExistsError(f"{p}: file exists; pass overwrite=True to replace it")


def _atomic_set(writers: dict[Path, object], overwrite: bool) -> None:
    """Write every file to a temporary name, then move them all into place."""
    tmps: dict[Path, Path] = {}
    try:
        for target, write in writers.items():
            tmp = target.parent / f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
            tmps[target] = tmp
            write(tmp)
        placed: list[Path] = []
        try:
            for target, tmp in tmps.items():
                # never replaces a file that appeared after _check_targets unless overwrite=True
                _move_into_place(tmp, target, overwrite)
                placed.append(target)
        except OutputExistsError:
            for target in placed:  # new files of this set only (overwrite=False): no half set
                target.unlink()
            raise
    finally:
        for tmp in tmps.values():
            if tmp.exists():
                tmp.unlink()


def _check_projection(projection) -> Projection:
    if not isinstance(projection, Projection):
        raise InputError(
            f"projection: expected a napari_tissue_cartography.Projection, got {type(projection).__name__}"
        )
    return projection


def nominal_pixel_size(positions: np.ndarray) -> float | None:
    """sqrt of the mean 3D area (µm²) of one pixel, from (3, H, W) positions; None if unknown."""
    p = np.asarray(positions, dtype=np.float64)
    if p.shape[1] < 2 or p.shape[2] < 2:
        return None
    di = p[:, 1:, :-1] - p[:, :-1, :-1]
    dj = p[:, :-1, 1:] - p[:, :-1, :-1]
    area = np.linalg.norm(np.cross(di, dj, axis=0), axis=0)
    area = area[np.isfinite(area)]
    if area.size == 0 or not np.isfinite(area.mean()) or area.mean() <= 0:
        return None
    return float(np.sqrt(area.mean()))


def _layer_step(offsets: np.ndarray) -> float | None:
    if len(offsets) < 2:
        return None
    d = np.diff(offsets)
    if np.allclose(d, d[0], rtol=1e-6, atol=1e-9) and d[0] > 0:
        return float(d[0])
    return None


def _json_safe(x):
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return _json_safe(x.tolist())
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, float) and not np.isfinite(x):
        return None
    if x is None or isinstance(x, (str, int, float, bool)):
        return x
    return repr(x)


def _version() -> str:
    # imported lazily: the package's __init__ imports this module
    from .. import __version__

    return __version__


def _imagej_write(path, data, axes, px, z_step, labels=None, info=None) -> None:
    import tifffile

    meta = {"axes": axes, "unit": "micron"}
    if z_step is not None:
        meta["spacing"] = z_step
    if labels is not None:
        meta["Labels"] = labels
    if info is not None:
        meta["Info"] = info
    kw = {}
    if px is not None:
        kw["resolution"] = (1.0 / px, 1.0 / px)
    tifffile.imwrite(path, np.ascontiguousarray(data, dtype=np.float32), imagej=True, metadata=meta, **kw)


def write_projection(projection: Projection, path, overwrite: bool = False, *, png: bool = False,
                     png_bits: int = 8, png_percentiles=(0.5, 99.5), png_limits=None) -> dict[str, Path | list[Path]]:
    """Write a projection as ImageJ tifs (data, positions, normals) plus a JSON sidecar, and
    optionally PNG textures for Blender.

    Parameters
    ----------
    projection : Projection
    path : str or Path
        The data tif, e.g. ``"out/embryo.tif"`` (the suffix is optional); the other files are
        named after it (see the module docstring). The folder must exist.
    overwrite : bool, default False
        Replace existing files; otherwise an existing target raises ``OutputExistsError``.
    png : bool, default False
        Also write one grey PNG per channel and layer, ``<stem>_<channel>.png`` (one layer) or
        ``<stem>_<channel>_l<k>.png``, oriented as Blender reads a UV texture (row 0 at
        v = 1; :mod:`napari_tissue_cartography.io._texture`). The sidecar's ``png_textures``
        lists each file with its channel, offset and intensity scaling.
    png_bits : {8, 16}
    png_percentiles : (lo, hi), default (0.5, 99.5)
        Per channel (all layers together), the percentiles mapped to 0 and ``2**bits - 1``.
    png_limits : (vmin, vmax), optional
        Fixed intensities mapped to 0 and ``2**bits - 1`` instead (every channel).

    Returns
    -------
    dict
        ``{"data", "positions", "normals", "sidecar"}`` → Path written, and ``"png"`` → list
        of the PNG paths when ``png=True``.
    """
    proj = _check_projection(projection)
    arrays = projection_arrays(proj)
    paths = projection_paths(path, proj)
    textures = []
    if png:
        from ._texture import SCALING, texture_images

        textures = texture_images(proj, _stem(path), bits=png_bits, percentiles=png_percentiles, limits=png_limits)
    _check_targets({**paths, **{str(t["path"]): t["path"] for t in textures}}, overwrite)
    c, nl, h, w = proj.data.shape
    px = nominal_pixel_size(proj.positions)
    step = _layer_step(proj.offsets)
    grid = proj.grid
    au = 1.0 / w if grid == "center" else 1.0 / max(w - 1, 1)
    av = 1.0 / h if grid == "center" else 1.0 / max(h - 1, 1)
    meta = _meta_without_arrays(proj.metadata, arrays)
    sidecar = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "software": "napari-tissue-cartography",
        "software_version": _version(),
        "files": {k: p.name for k, p in paths.items() if k != "sidecar" and k not in arrays},
        "arrays": {k: {"file": paths[k].name, "dtype": str(np.asarray(a).dtype), "shape": list(np.shape(a))}
                   for k, a in arrays.items()},
        "axes": {
            "data": "ZCYX: Z = layer (normal offset), C = channel, Y = row (down the v axis), X = column (u)",
            "positions": "CYX: C = mesh coordinate (Z, Y, X) in µm",
            "normals": "CYX: C = normal component (Z, Y, X)",
            "in_memory": "Projection.data is (C, L, H, W); positions and normals (3, H, W)",
        },
        "shape": {"channels": c, "layers": nl, "height": h, "width": w},
        "size": [h, w],
        "grid": grid,
        "grid_convention": _GRID_TEXT[grid],
        "offsets_um": proj.offsets.tolist(),
        "spacing_um_zyx": None if proj.spacing is None else proj.spacing.tolist(),
        "channel_names": list(proj.channel_names),
        "mesh_hash": meta.get("mesh_hash"),
        "calibration": {
            "pixel_unit": "micron",
            "nominal_pixel_size_um": px,
            "nominal_pixel_size_note": (
                "sqrt of the mean 3D area of one pixel of the layout; UV pixels have no fixed µm size, "
                "use area_factor for per-pixel areas"
            ),
            "uv_per_pixel": [au, av],
            "slice_spacing_um": step,
            "slice_spacing_note": "offset step of the layers (None: one layer or uneven offsets, see offsets_um)",
        },
        "metadata": _json_safe(meta),
    }
    if textures:
        sidecar["png_textures"] = {
            "scaling": SCALING,
            "files": [{"file": t["path"].name, "channel": t["channel"], "layer": t["layer"],
                       "offset_um": t["offset_um"], "bits": t["bits"], "vmin": t["vmin"], "vmax": t["vmax"]}
                      for t in textures],
        }
    text = json.dumps(_json_safe(sidecar), indent=2)
    labels = [f"{name} @ {o:+g} µm" for o in proj.offsets for name in proj.channel_names]
    data = np.moveaxis(proj.data, 1, 0)  # (L, C, H, W)

    def write_sidecar(tmp):
        Path(tmp).write_text(text + "\n", encoding="utf-8")

    writers = {
        paths["data"]: lambda tmp: _imagej_write(tmp, data, "ZCYX", px, step, labels, text),
        paths["positions"]: lambda tmp: _imagej_write(tmp, proj.positions, "CYX", px, None),
        paths["normals"]: lambda tmp: _imagej_write(tmp, proj.normals, "CYX", px, None),
    }
    for key, arr in arrays.items():
        writers[paths[key]] = _map_writer(arr, px)
    if textures:
        from ._texture import write_png

        for t in textures:
            writers[t["path"]] = lambda tmp, img=t["image"]: write_png(tmp, img)
    # the sidecar last: it marks the set complete
    writers[paths["sidecar"]] = write_sidecar
    _atomic_set(writers, overwrite)
    if textures:
        return {**paths, "png": [t["path"] for t in textures]}
    return paths


def _map_writer(arr: np.ndarray, px):
    """A writer of one map: ImageJ float32 (YX or CYX), or a plain tif of the map's own integer
    type (int16 for the layer choice; a cast to int16 would wrap larger labels)."""
    import tifffile

    a = np.asarray(arr)
    if a.dtype.kind in "iu":
        return lambda tmp: tifffile.imwrite(tmp, np.ascontiguousarray(a, dtype=a.dtype.newbyteorder("=")))
    return lambda tmp: _imagej_write(tmp, a, "YX" if a.ndim == 2 else "CYX", px, None)


def write_projection_btc(projection: Projection, path, overwrite: bool = False) -> dict[str, Path]:
    """Write a projection in blender-tissue-cartography's layout.

    ``<stem>_projected.tif`` (layers, channels, H, W) float32 (ImageJ ``ZCYX``),
    ``<stem>_3d_coordinates.tif`` and ``<stem>_normals.tif`` (3, H, W) float32 (ImageJ
    ``CYX``, µm, array-axis order), NaN outside, as btc writes them. For files that btc's
    tools read the same way as btc's own, project with ``grid="btc"``.

    Parameters
    ----------
    projection : Projection
    path : str or Path
        The stem, e.g. ``"out/Drosophila"`` (a ``.tif`` suffix or ``_projected`` is stripped).
    overwrite : bool, default False

    Returns
    -------
    dict
        ``{"data", "positions", "normals"}`` → Path written.
    """
    proj = _check_projection(projection)
    paths = _btc_paths(path)
    _check_targets(paths, overwrite)
    import tifffile

    def w(arr, axes):
        return lambda tmp: tifffile.imwrite(
            tmp, np.ascontiguousarray(arr, dtype=np.float32), metadata={"axes": axes}, imagej=True
        )

    _atomic_set(
        {
            paths["data"]: w(np.moveaxis(proj.data, 1, 0), "ZCYX"),
            paths["positions"]: w(proj.positions, "CYX"),
            paths["normals"]: w(proj.normals, "CYX"),
        },
        overwrite,
    )
    return paths


def read_projection(path, t: int | None = None) -> Projection:
    """Read the files of :func:`write_projection` back into a :class:`Projection`, or frame
    ``t`` of a movie store.

    Parameters
    ----------
    path : str or Path
        The data tif or the sidecar (``.json``), or their common stem; or a movie store
        ``name.ome.zarr`` written by :func:`~napari_tissue_cartography.batch_project`.
    t : int, optional
        Frame of a movie store (required when it has more than one frame); the Projection
        carries that frame's own positions and normals, its QC row in ``metadata["qc"]``.

    Raises
    ------
    InputFileNotFoundError
        None of the projection's files exist.
    InputError
        One of the four files is missing, a tif that does not read, a sidecar that is not a
        JSON object of this format or lacks a field (the message names the file and the field),
        arrays whose shapes disagree with the sidecar.
    """
    import tifffile

    from ..errors import InputFileNotFoundError
    from .zarr import is_ome_zarr, open_movie

    if is_ome_zarr(path):
        return open_movie(path).projection(t)
    if t is not None:
        raise InputError(f"t: {path} is a single projection, not a movie store")

    paths = projection_paths(path)
    if not any(p.exists() for p in paths.values()):
        raise InputFileNotFoundError(
            f"{paths['data']}: no such file (the projection's data tif and its sidecar {paths['sidecar'].name} are missing)", paths["data"]
        )
    for key, p in paths.items():
        if not p.is_file():
            raise InputError(f"{p}: missing {key} file of the projection written to {paths['data']}")
    sc = paths["sidecar"]
    try:
        side = json.loads(sc.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise InputError(f"{sc}: not a readable JSON sidecar ({e})") from None
    if not isinstance(side, dict):
        raise InputError(f"{sc}: the JSON sidecar must be an object (a dict), got a {type(side).__name__}")
    if side.get("format") != FORMAT:
        raise InputError(f"{sc}: field 'format' is {side.get('format')!r}, expected {FORMAT!r}")

    def field(obj, key, where, kind):
        if not isinstance(obj, dict) or key not in obj:
            raise InputError(f"{sc}: the sidecar has no field '{where}{key}' (missing key)")
        val = obj[key]
        if kind == "size":
            if isinstance(val, bool) or not isinstance(val, int) or val < 1:
                raise InputError(f"{sc}: field '{where}{key}' must be a positive integer, got {val!r}")
        elif kind == "offsets":
            try:
                val = np.asarray(val, dtype=np.float64).reshape(-1)
            except (TypeError, ValueError):
                raise InputError(f"{sc}: field {key!r} must be a list of numbers (µm), got {val!r}") from None
            if val.size == 0 or not np.all(np.isfinite(val)):
                raise InputError(f"{sc}: field {key!r} must be a non-empty list of finite numbers (µm), got {obj[key]!r}")
        return val

    shp = field(side, "shape", "", None)
    c, nl, h, w = (field(shp, k, "shape.", "size") for k in ("channels", "layers", "height", "width"))
    offsets = field(side, "offsets_um", "", "offsets")
    grid = field(side, "grid", "", None)
    if len(offsets) != nl:
        raise InputError(f"{sc}: field 'offsets_um' has {len(offsets)} offsets for {nl} layers")

    def imread(p):
        try:
            return tifffile.imread(p)
        except Exception as e:  # tifffile raises several types for broken files
            raise InputError(f"{p}: not a readable tif ({type(e).__name__}: {e})") from None

    data = imread(paths["data"])
    try:
        data = np.asarray(data, np.float32).reshape(nl, c, h, w)
    except ValueError:
        raise InputError(
            f"{paths['data']}: shape {data.shape} does not match the sidecar's (layers, channels, H, W) = "
            f"{(nl, c, h, w)}"
        ) from None
    arrays = {}
    for key in ("positions", "normals"):
        a = imread(paths[key])
        if a.shape != (3, h, w) and a.size == 3 * h * w:
            a = a.reshape(3, h, w)  # tifffile drops a length-1 X axis (width 1)
        if a.shape != (3, h, w):
            raise InputError(f"{paths[key]}: shape {a.shape}, expected (3, {h}, {w})")
        arrays[key] = a
    meta = side.get("metadata") or {}
    meta = dict(meta) if isinstance(meta, dict) else {}
    meta.setdefault("software_version", side.get("software_version"))
    _read_arrays(side, sc, paths["data"], (h, w), meta, imread)
    try:
        return Projection(
            data=np.moveaxis(data, 0, 1),
            positions=arrays["positions"],
            normals=arrays["normals"],
            offsets=offsets,
            grid=grid,
            spacing=side.get("spacing_um_zyx"),
            channel_names=side.get("channel_names"),
            metadata=meta,
        )
    except InputError as e:
        raise InputError(f"{sc}: {e}") from None


def _read_arrays(side: dict, sc: Path, data_path: Path, hw, meta: dict, imread) -> None:
    """Put the maps the sidecar lists under ``"arrays"`` back into ``meta``."""
    arrays = side.get("arrays") or {}
    if not isinstance(arrays, dict):
        raise InputError(f"{sc}: field 'arrays' must be an object, got {type(arrays).__name__}")
    for key, rec in arrays.items():
        fname = rec.get("file") if isinstance(rec, dict) else None
        if not isinstance(fname, str) or Path(fname).name != fname:
            raise InputError(f"{sc}: field 'arrays.{key}.file' must be a file name beside the data tif, got {fname!r}")
        p = data_path.with_name(fname)
        if not p.is_file():
            raise InputError(f"{p}: missing map {key!r} of the projection written to {data_path}")
        a = imread(p)
        shape = rec.get("shape")
        if (isinstance(shape, list) and all(type(n) is int and n >= 1 for n in shape) and tuple(shape[-2:]) == tuple(hw)
                and int(np.prod(shape)) == a.size):
            a = a.reshape(shape)  # tifffile drops length-1 axes: a (1, H, W) map, a width of 1
        if tuple(a.shape[-2:]) != tuple(hw):
            raise InputError(f"{p}: shape {a.shape}, expected (..., {hw[0]}, {hw[1]}) (the projection's grid)")
        if key == "best_focus_layer":
            meta[key] = np.asarray(a, dtype=np.int16)
        elif key.startswith("maps/"):
            meta.setdefault("maps", {})
            if not isinstance(meta["maps"], dict):
                meta["maps"] = {}
            meta["maps"][key[len("maps/"):]] = np.asarray(a)
        else:
            raise InputError(f"{sc}: field 'arrays' names {key!r}; expected 'best_focus_layer' or 'maps/<name>'")
