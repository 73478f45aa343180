"""The steps behind the widgets and the viewer API, as generator functions over plain package types.

A step (``*_step``) takes :class:`~napari_tissue_cartography.Volume` /
:class:`~napari_tissue_cartography.Mesh` inputs and keyword parameters, yields short progress
messages and returns layer data tuples ``(data, kwargs, layer_type)``. The widgets run steps in
a ``thread_worker`` (:func:`._worker.start_step`), the public viewer API
(:mod:`napari_tissue_cartography.viewer`) runs them to the end on the calling thread; both call
them with keywords. Steps never touch a viewer.

Every layer a step makes carries ``metadata["ntc_history"]``: the records of the steps that
made it (load, segment, mesh, UV, project), which the Save step writes into the session file
for ``ntc replay``.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from .. import io as ntc_io
from ..errors import InputError, InputWarning
from ..types import Mesh, Projection, Volume
from ._layers import (
    PROJECTION_KEY,
    mesh_to_surface_tuple,
    projection_texture,
    projection_to_layer_tuples,
    volume_to_layer_tuples,
    volume_z_range,
)

__all__ = [
    "UV_METHODS",
    "UV_SOLVERS",
    "UV_BOUNDARIES",
    "SEGMENT_METHODS",
    "SURFACE_KINDS",
    "HISTORY_KEY",
    "extend_history",
    "parse_offsets",
    "read_volume_file_tuples",
    "load_volume_step",
    "segment_step",
    "mesh_step",
    "uv_distortion",
    "uv_step",
    "project_step",
    "shade_step",
    "save_step",
    "export_ilastik_step",
    "mesh_quality_text",
    "uv_quality_text",
    "projection_coverage",
    "HEIGHT_METHODS",
    "REFINE_TARGETS",
    "height_preview_step",
    "height_mesh_step",
    "refine_step",
]


def _warn(msg: str) -> None:
    """A warning about the user's data: the widgets show it as a notification and a status line."""
    warnings.warn(msg, InputWarning, stacklevel=3)


def mesh_quality_text(q: dict | None) -> str:
    """The mesh report in words: closed or open, genus, components, worst triangle."""
    if not q:
        return ""
    parts = [f"{q.get('n_vertices', '?')} vertices, {q.get('n_faces', '?')} triangles"]
    if q.get("closed"):
        parts.append(f"closed, genus {q.get('genus', '?')}")
    else:
        parts.append(f"open ({q.get('n_boundary_loops', '?')} boundary loop(s))")
    parts.append(f"{q.get('n_components', '?')} component(s)")
    if q.get("quality_min") is not None:
        parts.append(f"worst triangle quality {float(q['quality_min']):.2f} (1 = equilateral)")
    return "; ".join(parts)


def mesh_quality_warnings(q: dict | None) -> list[str]:
    """What the user should know before UV mapping: holes (genus), several pieces, bad edges."""
    out = []
    if not q:
        return out
    if int(q.get("genus") or 0) > 0:
        out.append(f"the surface has genus {q['genus']} (handles or tunnels): a sphere-like UV map "
                   "will not fit; raise the smoothing or use Labels editing to close them")
    if int(q.get("n_components") or 1) > 1:
        out.append(f"the surface has {q['n_components']} separate pieces; raise the smoothing or "
                   "the threshold, or keep only the largest piece")
    if q.get("edge_manifold") is False or q.get("vertex_manifold") is False:
        out.append("the surface has non-manifold edges or vertices; UV maps may fail")
    return out


def uv_quality_text(q: dict | None) -> str:
    """The UV report in words: flipped triangles, area and angle distortion."""
    if not q:
        return ""
    nf = int(q.get("n_faces") or 0)
    flips = int(q.get("n_flipped") or 0)
    parts = [f"flipped triangles: {flips}" + (f" of {nf}" if nf else "")]
    if q.get("area_log_abs_mean") is not None:
        r = float(np.exp(q["area_log_abs_mean"]))
        parts.append(f"area distortion: typically ×{r:.2f} (1 = areas kept)")
    if q.get("conformal_mean") is not None:
        parts.append(f"angle distortion: mean {float(q['conformal_mean']):.2f}, worst 5% "
                     f"{float(q.get('conformal_p95', np.nan)):.2f} (1 = angles kept)")
    if q.get("n_charts"):
        parts.append(f"{int(q['n_charts'])} piece(s) in the map")
    return "\n".join(parts)


def projection_coverage(projection: Projection) -> tuple[float, float]:
    """(share of the map inside the layout, share of those pixels that are NaN = outside the
    volume), over the layer closest to offset 0 of the first channel."""
    l0 = int(np.argmin(np.abs(projection.offsets)))
    inside = np.all(np.isfinite(projection.positions), axis=0)
    n_in = int(inside.sum())
    if n_in == 0:
        return 0.0, 1.0
    vals = np.asarray(projection.data[0, l0])
    bad = int((~np.isfinite(vals) & inside).sum())
    return n_in / inside.size, bad / n_in

#: metadata key of a layer's history: the session records of the steps that made it
HISTORY_KEY = "ntc_history"


def extend_history(history, record: dict) -> list:
    """``history`` (a list of step records, or None) followed by ``record``, without repeats."""
    out = [h for h in (history or []) if h != record]
    out.append(record)
    return out


def merge_histories(*histories) -> list:
    """The step records of several layers in order, each once (a projection's history holds
    its surface's)."""
    out = []
    for h in histories:
        for r in h or []:
            if r not in out:
                out.append(r)
    return out


#: UV methods of :func:`compute_uv` (widget labels are the same words)
from ..pipeline import UV_METHODS  # noqa: E402 -- one list, the dispatch is pipeline.uv_map
from ..pipeline import UV_BOUNDARIES, UV_SOLVERS  # noqa: E402 -- the disk maps' choices
#: segmentation methods of :func:`segment_preview` / :func:`mesh_volume`
SEGMENT_METHODS = ("threshold", "chan_vese", "geodesic")
#: what the segmentation is: the solid object, or a sheet (thin shell) meshed in its middle / outer face
SURFACE_KINDS = ("solid", "shell middle", "shell outer")


def parse_offsets(offsets) -> np.ndarray:
    """Normal offsets in µm from a number, a sequence, or text.

    Text is comma/space separated values (``"-2, 0, 2"``) or a range ``"start:stop:step"``
    with both ends included (``"-2:2:1"`` is -2, -1, 0, 1, 2).

    Parameters
    ----------
    offsets : float, sequence of float or str

    Returns
    -------
    (L,) float64 array
        µm along the outward normals.
    """
    if isinstance(offsets, str):
        txt = offsets.strip()
        if not txt:
            raise InputError("offsets: empty; give µm values like '0' or '-2, 0, 2' or '-2:2:1'")
        try:
            if ":" in txt:
                parts = [float(p) for p in txt.split(":")]
                if len(parts) == 2:
                    parts.append(1.0)
                a, b, st = parts
                if st <= 0 or b < a:
                    raise ValueError
                n = int(np.floor((b - a) / st + 1e-9)) + 1
                if n > 1000:
                    raise InputError(f"offsets: {txt!r} gives {n} layers; at most 1000")
                vals = a + st * np.arange(n)
            else:
                vals = np.array([float(p) for p in txt.replace(",", " ").split()])
        except InputError:
            raise
        except ValueError:
            raise InputError(
                f"offsets: cannot read {offsets!r}; expected µm values like '0' or '-2, 0, 2' "
                "or a range 'start:stop:step'"
            ) from None
    else:
        vals = np.atleast_1d(np.asarray(offsets, dtype=float))
    if vals.ndim != 1 or vals.size == 0 or not np.all(np.isfinite(vals)):
        raise InputError(f"offsets: expected finite µm values, got {offsets!r}")
    return vals


# -- loading ------------------------------------------------------------------------------


def read_volume_file_tuples(path, spacing=None, axes: str | None = None, kind: str = "auto",
                            name: str | None = None) -> list[tuple]:
    """Image layer data tuples of a volume file: one layer per channel (class of an ilastik
    export), ``scale = spacing``; a movie (a time axis) gives (T, Z, Y, X) layers with a time
    slider (``scale = (1, *spacing)``, ``metadata["ntc_axes"] = "T, Z, Y, X"``), lazy above
    :data:`~napari_tissue_cartography.io.volume.MEMMAP_BYTES`
    (:func:`napari_tissue_cartography.io.movie.read_frames`). A one-channel ilastik map gets
    the ``inferno`` colormap."""
    from ..io.movie import is_ilastik_export, read_frames
    from ._layers import frames_to_layer_tuples

    ilastik = kind == "ilastik" or (kind == "auto" and is_ilastik_export(path))
    frames = read_frames(path, spacing=spacing, axes=axes, kind="ilastik" if ilastik else "volume")
    if len(frames) == 1:
        tuples = volume_to_layer_tuples(frames[0], name=name)
    else:
        tuples = frames_to_layer_tuples(frames, name=name)
    if ilastik and len(tuples) == 1:
        tuples[0][1]["colormap"] = "inferno"
    return tuples


def load_volume_step(path, *, spacing=None, channel_axis=None, kind: str = "auto", name: str | None = None):
    """Step: read a volume (tif, h5) or an ilastik probability map → Image layer tuples.

    Parameters
    ----------
    path : str or Path
    spacing : (3,) float, optional
        µm per voxel (Z, Y, X); overrides the file's calibration.
    channel_axis : int, optional
        Axis of the file's 4D array that holds the channels, when the file does not say
        (e.g. a (Z, C, Y, X) tif without ImageJ axes: 1, read as ``axes="ZCYX"``).
        Default: the file's metadata.
    kind : {"auto", "volume", "ilastik"}
        "auto" reads h5 files with an ``exported_data`` dataset as ilastik maps.
    """
    path = Path(os.fspath(path)).expanduser()
    if not path.exists():
        raise InputError(f"path: {str(path)!r} does not exist")
    if path.is_dir():
        raise InputError(f"path: {str(path)!r} is a folder; choose a volume file (tif, h5)")
    yield f"reading {path.name}"
    if kind not in ("auto", "volume", "ilastik"):
        raise InputError(f"kind: expected 'auto', 'volume' or 'ilastik', got {kind!r}")
    axes = _axes_for_channel_axis(channel_axis)
    from ..io.movie import is_ilastik_export

    ilastik = kind == "ilastik" or (kind == "auto" and is_ilastik_export(path))
    tuples = read_volume_file_tuples(path, spacing=spacing, axes=axes, kind="ilastik" if ilastik else "volume",
                                     name=name or None)
    yield "making layers"
    if not name and len(tuples) == 1 and not ilastik:
        tuples[0][1]["name"] = path.stem
    record = dict(step="load_volume", path=str(path), spacing=None if spacing is None else [float(s) for s in np.broadcast_to(spacing, 3)],
                  axes=axes, kind=kind, names=[t[1]["name"] for t in tuples])
    for t in tuples:
        t[1].setdefault("metadata", {})[HISTORY_KEY] = [record]
    return tuples


def _axes_for_channel_axis(channel_axis) -> str | None:
    """Axis letters of a 4D (channel, Z, Y, X in some order) array with channels along ``channel_axis``."""
    if channel_axis is None:
        return None
    ca = int(channel_axis)
    if not -4 <= ca < 4:
        raise InputError(f"channel_axis: {channel_axis} out of range for a 4D (C, Z, Y, X) array; expected 0..3")
    letters = ["Z", "Y", "X"]
    letters.insert(ca % 4, "C")
    return "".join(letters)


# -- segmentation and meshing -------------------------------------------------------------


def _recipe(method: str, threshold, sigma: float, channel: int, downsample: int, surface: str = "solid",
            closing: float = 0.0, smooth_iterations: int = 10, target_edge_length=None, is_mask: bool = False,
            open_at_border: bool = False):
    """The widget's settings as the one meshing recipe (:class:`~napari_tissue_cartography.pipeline.MeshRecipe`)."""
    from ..pipeline import MeshRecipe

    if method not in SEGMENT_METHODS:
        raise InputError(f"method: expected one of {SEGMENT_METHODS}, got {method!r}")
    return MeshRecipe(method="mask" if is_mask else method, threshold=threshold, sigma=sigma, channel=channel,
                      downsample=max(int(downsample or 1), 1), surface=surface, closing=float(closing or 0.0),
                      smooth_iterations=int(smooth_iterations or 0), target_edge_length=target_edge_length or None,
                      open_at_border=bool(open_at_border))


def _check_surface_kind(surface: str):
    if surface not in SURFACE_KINDS:
        raise InputError(f"surface: expected one of {SURFACE_KINDS}, got {surface!r}")


def segment_step(volume: Volume, *, method: str = "threshold", threshold=None, sigma: float = 2.0, channel: int = 0,
                 downsample: int = 1, name: str = "segmentation", surface: str = "solid", closing: float = 0.0,
                 history: list | None = None, inputs=()):
    """Step: segment the tissue → a Labels layer tuple (the preview, ``scale = spacing``).

    ``surface="solid"`` fills the object (the mask is its inside); the shell kinds keep the
    voxels of the sheet itself (a thin-shell segmentation, e.g. a membrane-marked epithelium).
    """
    _check_surface_kind(surface)
    yield "segmenting"
    from ..pipeline import segment_volume

    recipe = _recipe(method, threshold, sigma, channel, downsample, surface, closing)
    mask = np.asarray(segment_volume(volume, recipe))
    if mask.shape != tuple(volume.shape[1:]):
        raise InputError(f"segment: mask shape {mask.shape} differs from the volume's {tuple(volume.shape[1:])}")
    return [
        (
            mask.astype(np.uint8),
            dict(name=name, scale=tuple(float(s) for s in volume.spacing), opacity=0.4,
                 metadata={"ntc_params": dict(method=method, threshold=threshold, sigma=sigma, channel=channel,
                                              surface=surface, closing=closing),
                           HISTORY_KEY: extend_history(history, dict(step="segment", input=list(inputs), name=name,
                                                                     recipe=recipe.to_dict()))}),
            "labels",
        )
    ]


def mesh_step(volume: Volume, *, method: str = "threshold", threshold=None, sigma: float = 2.0, channel: int = 0,
              downsample: int = 1, smooth_iterations: int = 10, target_edge_length: float | None = None,
              is_mask: bool = False, name: str = "surface", surface: str = "solid", closing: float = 0.0,
              history: list | None = None, inputs=(), open_at_border: bool = False):
    """Step: segment (unless ``is_mask``), marching cubes, Taubin smoothing, isotropic remeshing.

    ``open_at_border``: no lid where the volume ends (a tissue cut by the field of view).

    Returns one Surface layer tuple (vertices µm, scale 1) with ``metadata["ntc_mesh"]`` and
    the mesh quality report in ``metadata["ntc_quality"]``.
    """
    from ..pipeline import iter_mesh_from_volume

    _check_surface_kind(surface)
    recipe = _recipe(method, threshold, sigma, channel, downsample, surface, closing, smooth_iterations,
                     target_edge_length, is_mask, open_at_border)
    mesh, q = yield from iter_mesh_from_volume(volume, recipe)
    mesh.name = name
    meta = {"ntc_params": dict(method=method, threshold=threshold, sigma=sigma, channel=channel, surface=surface,
                               closing=closing, smooth_iterations=smooth_iterations,
                               target_edge_length=target_edge_length, open_at_border=bool(open_at_border))}
    meta["ntc_recipe"] = recipe.to_dict()
    meta[HISTORY_KEY] = extend_history(history, dict(step="mesh_volume", input=list(inputs), name=name,
                                                     recipe=recipe.to_dict()))
    meta["ntc_quality"] = {k: v for k, v in q.items() if not isinstance(v, np.ndarray)}
    for w in mesh_quality_warnings(meta["ntc_quality"]):
        _warn(f"{name}: {w}")
    return [mesh_to_surface_tuple(mesh, name, metadata=meta)]


# -- UV maps ------------------------------------------------------------------------------


def uv_distortion(mesh: Mesh, quality: dict | None = None) -> np.ndarray:
    """Per-vertex area distortion of a UV map: ``log r``, ``r`` = UV area share / 3D area share.

    0 keeps areas; ``+log 2`` a region that takes twice its share of the map. The per-face
    values of :func:`napari_tissue_cartography.uv_quality` averaged onto the vertices with
    3D-area weights (``face_to_vertex``). NaN where faces have no UV.

    Parameters
    ----------
    mesh : Mesh
        With a UV map.
    quality : dict, optional
        Its :func:`napari_tissue_cartography.uv_quality` report, when already computed.

    Returns
    -------
    (V,) float array
    """
    from .. import uv as uvm

    if mesh.uv is None:
        return np.full(mesh.n_vertices, np.nan)
    q = quality if quality is not None else uvm.uv_quality(mesh)
    return uvm.face_to_vertex(mesh, q["area_distortion_per_face"])


def uv_step(mesh: Mesh, *, method: str, obj_path=None, axis: int = 1, points=None, name: str = "surface",
            metadata: dict | None = None, seams=None, solver: str | None = None, boundary: str | None = None,
            join: bool = True):
    """Step: compute (or import) a UV map → the Surface layer tuple, distortion as vertex colours.

    ``vertex_values`` are :func:`uv_distortion` (log area ratio, colormap "PiYG",
    contrast -1..1); ``metadata["ntc_uv_quality"]`` holds :func:`napari_tissue_cartography.uv_quality`.
    ``seams`` (a list of (K_i, 3) µm point arrays), ``solver``, ``boundary`` and ``join`` go to
    :func:`napari_tissue_cartography.pipeline.uv_map`.
    """
    from .. import uv as uvm

    yield f"UV map: {method}"
    from ..pipeline import uv_map

    out, seam = uv_map(mesh, method, obj_path=obj_path, axis=axis, points=points, seams=seams, solver=solver,
                       boundary=boundary, join=join)
    if method == "import OBJ" and (out.n_vertices != mesh.n_vertices
                                   or not np.allclose(out.vertices, mesh.vertices, atol=1e-3)):
        _warn(f"{name}: the OBJ's mesh ({out.n_vertices} vertices) replaces the surface's own geometry "
              f"({mesh.n_vertices} vertices); the UV map belongs to the imported mesh")
    if out.uv is None:
        raise InputError(f"UV map: method {method!r} produced no UV coordinates")
    yield "distortion"
    out.name = mesh.name
    meta = dict(metadata or {})
    meta.pop("ntc_quality", None) if out.n_vertices != mesh.n_vertices else None
    meta["ntc_uv_method"] = method
    meta[HISTORY_KEY] = extend_history(meta.get(HISTORY_KEY), dict(
        step="compute_uv", input=name, name=name, method=method, axis=int(axis),
        obj_path=None if obj_path is None else str(obj_path),
        points=None if points is None else np.asarray(points, float).tolist(),
        **({} if seams is None else dict(seams=[np.asarray(p, float).tolist() for p in seams], join=bool(join))),
        **({} if solver is None else dict(solver=solver)), **({} if boundary is None else dict(boundary=boundary))))
    for key, value in (("ntc_uv_solver", solver), ("ntc_uv_boundary", boundary)):
        meta.pop(key, None)  # not an earlier map's
        if value is not None:
            meta[key] = value
    q = uvm.uv_quality(out)
    # keep the scalar summary (the per-face arrays are recomputed when needed)
    meta["ntc_uv_quality"] = {k: v for k, v in q.items() if not isinstance(v, np.ndarray)}
    flips = int(q.get("n_flipped") or 0)
    if flips:
        _warn(f"{name}: {flips} triangle(s) of the UV map are flipped (folded over); the projection "
              "shows those regions mirrored and overlapping; try another method or a seam")
    dist = uv_distortion(out, q)
    tuples = [mesh_to_surface_tuple(out, name, vertex_values=dist, colormap="PiYG", contrast_limits=(-1.0, 1.0),
                                    metadata=meta)]
    if seam is not None:
        # the cut, vertex by vertex along the geodesic path(s) (µm)
        n_paths = len(seam) if isinstance(seam, list) else 1
        pts = np.concatenate(seam) if isinstance(seam, list) else seam
        tuples.append((pts, dict(name=f"{name} seam", size=1.5, face_color="red", border_width=0, visible=True,
                                 metadata={"ntc_seam": True, "ntc_seam_paths": n_paths,
                                           "ntc_seam_sizes": [len(p) for p in seam] if isinstance(seam, list)
                                           else [len(seam)]}), "points"))
    return tuples


# -- projection ---------------------------------------------------------------------------


def project_step(volume: Volume, mesh: Mesh, *, size=256, offsets=(0.0,), grid: str = "center",
                 texture: bool = True, texture_channels=None, name: str = "projection",
                 surface_name: str | None = None, surface_metadata: dict | None = None,
                 history: list | None = None, images=(), reduce: str | None = None, focus_window: int = 5):
    """Step: the cartographic projection → Image layer tuples (+ the textured Surface tuple).

    Returns the projection tuples of :func:`projection_to_layer_tuples`, then (``texture``) the
    Surface layer tuple of ``mesh`` with the projection's layer closest to offset 0 as its
    texture (channels ``texture_channels``, default all, composite colours).

    ``reduce`` ("max", "mean", "sum", "best_focus"; None keeps every layer) collapses the
    offsets into one layer (:func:`~napari_tissue_cartography.project`); ``"best_focus"`` adds
    the chosen-layer map (:func:`._map_layers.best_focus_tuple`) after the positions and normals.
    """
    from .._project import project

    if not mesh.has_uv:
        raise InputError(
            f"surface: mesh {mesh.name or ''!r} has no complete UV map; compute one with the UV map widget first"
        )
    offs = parse_offsets(offsets)
    if isinstance(size, (int, np.integer)):
        size_ = int(size)
    else:
        size_ = tuple(int(s) for s in size)
    yield f"projecting {volume.n_channels} channel(s), {len(offs)} layer(s)"
    if reduce in ("", "none"):
        reduce = None
    projection = project(volume, mesh, size_, offsets=tuple(offs.tolist()), grid=grid, reduce=reduce,
                         focus_window=focus_window)
    if projection.channel_names is None or projection.channel_names[0].startswith("channel "):
        projection.channel_names = list(volume.channel_names)
    projection.metadata.setdefault("mesh_name", mesh.name)
    frac_in, frac_nan = projection_coverage(projection)
    if frac_nan > 0.5:
        _warn(f"{name}: {100 * frac_nan:.0f}% of the map samples fall outside the volume (NaN); does the "
              "surface overlay the volume (same µm spacing)?")
    yield "making layers"
    record = dict(step="project", images=list(images), surface=surface_name or mesh.name or "surface", name=name,
                  size=list(projection.data.shape[-2:]), offsets=[float(o) for o in offs], grid=grid)
    if reduce is not None:
        record["reduce"] = reduce
    projection.metadata[HISTORY_KEY] = extend_history(history, record)
    tuples = projection_to_layer_tuples(projection, name=name, z_range=volume_z_range(volume))
    if reduce == "best_focus":
        from ._map_layers import best_focus_tuple

        tuples.append(best_focus_tuple(projection, name=name))
    if texture:
        l0 = int(np.argmin(np.abs(projection.offsets)))
        tex = projection_texture(projection, channels=texture_channels, layer=l0)
        meta = dict(surface_metadata or {})
        meta[PROJECTION_KEY] = projection
        tuples.append(mesh_to_surface_tuple(mesh, surface_name or mesh.name or "surface", texture=tex,
                                            shading="none", metadata=meta))
    return tuples


# -- vertex shading -----------------------------------------------------------------------


def shade_step(volume: Volume, mesh: Mesh, *, offset: float = 0.0, channel: int = 0, name: str = "shading"):
    """Step: intensity at ``offset`` µm along the normals at each vertex → a Surface layer tuple."""
    from .._project import project_vertices

    yield "sampling"
    vals = np.asarray(project_vertices(volume, mesh, offsets=(float(offset),)))
    v = vals[int(channel), 0]
    lim = None
    fin = v[np.isfinite(v)]
    if fin.size:
        lim = tuple(float(x) for x in np.percentile(fin, [1, 99.5]))
        if not lim[1] > lim[0]:
            lim = (lim[0], lim[0] + 1.0)
    # flat shading: the colours are the intensities, not lit
    return [mesh_to_surface_tuple(mesh, name, vertex_values=v, colormap="gray", contrast_limits=lim, shading="none",
                                  metadata={"ntc_offset": float(offset), "ntc_channel": int(channel)})]


# -- saving -------------------------------------------------------------------------------


def save_step(folder, *, basename: str, mesh: Mesh | None = None, projection: Projection | None = None,
              overwrite: bool = False, metadata: dict | None = None, history: list | None = None,
              png: bool = False, png_bits: int = 8):
    """Step: write ``<basename>.obj``, ``<basename>_projection.tif`` (+ sidecars), ``<basename>_session.json``.

    ``png=True`` also writes the projection's PNG textures for Blender
    (``<basename>_projection_<channel>[_l<k>].png``, see ``write_projection(..., png=True)``).

    The session file (:mod:`napari_tissue_cartography.io.session`) records ``history``, the
    steps that made the saved layers, so that ``ntc replay`` can redo them headless; it is
    written atomically, last. Returns the written paths (no layers).
    """
    folder = Path(os.fspath(folder)).expanduser()
    if mesh is None and projection is None:
        raise InputError("save: nothing to save; choose a surface and/or a projection layer")
    if not basename or any(c in basename for c in "/\\"):
        raise InputError(f"basename: {basename!r} is not a plain file name")
    targets = []
    if mesh is not None:
        targets.append(folder / f"{basename}.obj")
    if projection is not None:
        targets.append(folder / f"{basename}_projection.tif")
    session = folder / f"{basename}_session.json"
    everything = list(targets) + [session]
    if projection is not None:
        from ..io.projection import projection_paths

        everything += list(projection_paths(targets[-1], projection).values())
        if png:
            from ..io._texture import texture_paths

            everything += [t[0] for t in texture_paths(projection, folder / f"{basename}_projection")]
    if not overwrite:
        # check every file first, so that a refused save writes nothing
        for t in everything:
            if t.exists():
                raise InputError(f"save: {t} exists; tick 'overwrite' or choose another name")
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    if mesh is not None:
        yield "writing mesh"
        ntc_io.write_obj(mesh, targets[0], overwrite=overwrite)
        written.append(str(targets[0]))
    if projection is not None:
        yield "writing projection"
        res = ntc_io.write_projection(projection, targets[-1], overwrite=overwrite, png=png, png_bits=png_bits)
        pngs = res.pop("png", [])
        written.extend(str(p) for p in res.values())
        written.extend(str(p) for p in pngs)
    yield "writing session metadata"
    from ..io.session import write_session

    info = {"files": list(written), "steps": list(history or [])}
    if mesh is not None:
        from ..mesh import mesh_hash

        info["mesh"] = {"vertices": mesh.n_vertices, "faces": mesh.n_faces, "has_uv": mesh.has_uv,
                        "hash": mesh_hash(mesh)}
    if projection is not None:
        info["projection"] = {
            "shape_CLHW": list(projection.data.shape), "offsets_um": projection.offsets.tolist(),
            "grid": projection.grid, "channel_names": projection.channel_names,
            "spacing_um_zyx": None if projection.spacing is None else projection.spacing.tolist(),
        }
    if metadata:
        info["layers"] = _jsonable(metadata)
    write_session(info, session, overwrite=overwrite)
    written.append(str(session))
    return written


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items() if not isinstance(v, (Mesh, Projection))}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist() if obj.size < 1000 else f"array {obj.shape}"
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    return repr(obj)


def export_ilastik_step(volume, path, *, downsample=1, normalize=None, dtype=None, voxel_size=None,
                        method: str = "mean", overwrite: bool = False):
    """Step: :func:`napari_tissue_cartography.export_for_ilastik` (progress per frame and
    channel, cancellable between them). ``volume``: a Volume, or a list of frames for a movie.
    Returns the written path (no layers)."""
    from ..io.ilastik import iter_export_for_ilastik

    path = Path(os.fspath(path)).expanduser()
    out = yield from iter_export_for_ilastik(volume, path, downsample=downsample, normalize=normalize, dtype=dtype,
                                             voxel_size=voxel_size, method=method, overwrite=overwrite)
    return out


# the tissue steps (height maps, snapping to the signal) live in their own module
from ._tissue_steps import (  # noqa: E402
    HEIGHT_METHODS,
    REFINE_TARGETS,
    height_mesh_step,
    height_preview_step,
    refine_step,
)
