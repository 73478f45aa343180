"""Scripted napari sessions: every widget action as a function of a viewer.

Each function takes a ``napari.Viewer`` (or ``None``: compute only) and layers or arrays,
runs the same code the dock widget runs, adds (or updates, by name) the resulting layers and
returns them as layer data tuples ``(data, kwargs, layer_type)``::

    import napari
    from napari_tissue_cartography._napari import scripting as s

    viewer = napari.Viewer(ndisplay=3)
    s.load_sample(viewer)                                   # membrane, nuclei
    s.mesh_volume(viewer, viewer.layers["membrane"], sigma=2.0)
    s.compute_uv(viewer, viewer.layers["membrane surface"], method="sphere")
    s.project_to_layers(viewer, [viewer.layers["membrane"], viewer.layers["nuclei"]],
                        viewer.layers["membrane surface"], size=256, offsets=(-2, 0, 2))

Behind every function is a *step*: a generator function (``*_step``) that works on plain
package types (:class:`~napari_tissue_cartography.Volume`, :class:`~napari_tissue_cartography.Mesh`),
yields short progress messages and returns layer data tuples. The widgets run the steps in a
``thread_worker``; these functions run them to the end on the calling thread.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np

from .. import io as ntc_io
from ..errors import InputError
from ..types import Mesh, Projection, Volume
from ._layers import (
    MESH_KEY,
    NEW_TO_OLD_KEY,
    PROJECTION_KEY,
    add_layer_tuples,
    kind_phrase,
    layer_kind,
    layer_projection,
    layers_to_volume,
    mesh_to_surface_tuple,
    projection_texture,
    projection_to_layer_tuples,
    surface_to_mesh,
    volume_to_layer_tuples,
)
from ._worker import drain

__all__ = [
    "UV_METHODS",
    "SEGMENT_METHODS",
    "SURFACE_KINDS",
    "parse_offsets",
    "load_sample",
    "load_volume",
    "load_volume_step",
    "read_volume_file_tuples",
    "segment_preview",
    "segment_step",
    "mesh_volume",
    "mesh_step",
    "compute_uv",
    "uv_step",
    "uv_distortion",
    "add_seam_points_layer",
    "pick_on_surface",
    "project_to_layers",
    "project_step",
    "shade_vertices",
    "shade_step",
    "save_results",
    "save_step",
    "show_pipeline",
]

#: UV methods of :func:`compute_uv` (widget labels are the same words)
UV_METHODS = ("import OBJ", "automatic", "disk", "tube", "cylinder", "sphere", "axis", "seam from points")
#: segmentation methods of :func:`segment_preview` / :func:`mesh_volume`
SEGMENT_METHODS = ("threshold", "chan_vese", "geodesic")
#: what the segmentation is: the solid object, or a sheet (thin shell) meshed in its middle / outer face
SURFACE_KINDS = ("solid", "shell middle", "shell outer")


def _add(viewer, tuples):
    if viewer is not None:
        add_layer_tuples(viewer, tuples)
    return tuples


def parse_offsets(offsets) -> np.ndarray:
    """Normal offsets in µm from a number, a sequence, or text.

    Text is comma/space separated values (``"-2, 0, 2"``) or a range ``"start:stop:step"``
    with both ends included (``"-2:2:1"`` is -2, -1, 0, 1, 2).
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


def load_sample(viewer=None, mesh: bool = False) -> list[tuple]:
    """Add the synthetic embryo (membrane, nuclei Image layers; ``mesh=True``: also its mesh)."""
    from ._sample import embryo_mesh_sample, embryo_sample

    tuples = embryo_sample()
    if mesh:
        tuples = tuples + embryo_mesh_sample()
    return _add(viewer, tuples)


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


def load_volume_step(path, spacing=None, channel_axis=None, kind: str = "auto", name: str | None = None):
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


def load_volume(viewer, path, spacing=None, channel_axis=None, kind: str = "auto", name: str | None = None):
    """Read a volume or ilastik map and add one Image layer per channel (``scale = spacing``).

    See :func:`load_volume_step` for the parameters. Returns the layer data tuples.
    """
    return _add(viewer, drain(load_volume_step(path, spacing, channel_axis, kind, name)))


# -- segmentation and meshing -------------------------------------------------------------


def _recipe(method: str, threshold, sigma: float, channel: int, downsample: int, surface: str = "solid",
            closing: float = 0.0, smooth_iterations: int = 10, target_edge_length=None, is_mask: bool = False):
    """The widget's settings as the one meshing recipe (:class:`~napari_tissue_cartography.pipeline.MeshRecipe`)."""
    from ..pipeline import MeshRecipe

    if method not in SEGMENT_METHODS:
        raise InputError(f"method: expected one of {SEGMENT_METHODS}, got {method!r}")
    return MeshRecipe(method="mask" if is_mask else method, threshold=threshold, sigma=sigma, channel=channel,
                      downsample=max(int(downsample or 1), 1), surface=surface, closing=float(closing or 0.0),
                      smooth_iterations=int(smooth_iterations or 0), target_edge_length=target_edge_length or None)


def _check_surface_kind(surface: str):
    if surface not in SURFACE_KINDS:
        raise InputError(f"surface: expected one of {SURFACE_KINDS}, got {surface!r}")


def segment_step(volume: Volume, method: str = "threshold", threshold=None, sigma: float = 2.0, channel: int = 0,
                 downsample: int = 1, name: str = "segmentation", surface: str = "solid", closing: float = 0.0):
    """Step: segment the tissue → a Labels layer tuple (the preview, ``scale = spacing``).

    ``surface="solid"`` fills the object (the mask is its inside); the shell kinds keep the
    voxels of the sheet itself (a thin-shell segmentation, e.g. a membrane-marked epithelium).
    """
    _check_surface_kind(surface)
    yield "segmenting"
    from ..pipeline import segment_volume

    mask = np.asarray(segment_volume(volume, _recipe(method, threshold, sigma, channel, downsample, surface, closing)))
    if mask.shape != tuple(volume.shape[1:]):
        raise InputError(f"segment: mask shape {mask.shape} differs from the volume's {tuple(volume.shape[1:])}")
    return [
        (
            mask.astype(np.uint8),
            dict(name=name, scale=tuple(float(s) for s in volume.spacing), opacity=0.4,
                 metadata={"ntc_params": dict(method=method, threshold=threshold, sigma=sigma, channel=channel,
                                              surface=surface, closing=closing)}),
            "labels",
        )
    ]


def segment_preview(viewer, layer, method: str = "threshold", threshold=None, sigma: float = 2.0, channel: int = 0,
                    downsample: int = 1, name: str | None = None, surface: str = "solid", closing: float = 0.0):
    """Segment an Image layer (threshold / Otsu, optionally refined by a level set) and show the
    mask as a Labels layer ``"<layer> segmentation"``. Parameters as in :func:`mesh_volume`."""
    vol = layers_to_volume(layer)
    name = name or f"{(layer[0] if isinstance(layer, (list, tuple)) else layer).name} segmentation"
    return _add(viewer, drain(segment_step(vol, method, threshold, sigma, channel, downsample, name, surface,
                                           closing)))


def mesh_step(volume: Volume, method: str = "threshold", threshold=None, sigma: float = 2.0, channel: int = 0,
              downsample: int = 1, smooth_iterations: int = 10, target_edge_length: float | None = None,
              is_mask: bool = False, name: str = "surface", surface: str = "solid", closing: float = 0.0):
    """Step: segment (unless ``is_mask``), marching cubes, Taubin smoothing, isotropic remeshing.

    Returns one Surface layer tuple (vertices µm, scale 1) with ``metadata["ntc_mesh"]`` and
    the mesh quality report in ``metadata["ntc_quality"]``.
    """
    from ..pipeline import iter_mesh_from_volume

    _check_surface_kind(surface)
    recipe = _recipe(method, threshold, sigma, channel, downsample, surface, closing, smooth_iterations,
                     target_edge_length, is_mask)
    mesh, q = yield from iter_mesh_from_volume(volume, recipe)
    mesh.name = name
    meta = {"ntc_params": dict(method=method, threshold=threshold, sigma=sigma, channel=channel, surface=surface,
                               closing=closing, smooth_iterations=smooth_iterations,
                               target_edge_length=target_edge_length)}
    meta["ntc_recipe"] = recipe.to_dict()
    meta["ntc_quality"] = {k: v for k, v in q.items() if not isinstance(v, np.ndarray)}
    return [mesh_to_surface_tuple(mesh, name, metadata=meta)]


def mesh_volume(viewer, layer, method: str = "threshold", threshold=None, sigma: float = 2.0, channel: int = 0,
                downsample: int = 1, smooth_iterations: int = 10, target_edge_length: float | None = None,
                name: str | None = None, surface: str = "solid", closing: float = 0.0):
    """Segment and mesh an Image layer (or mesh a Labels layer as is) → a Surface layer.

    Parameters
    ----------
    viewer : napari.Viewer or None
    layer : napari Image or Labels layer (or a list of Image layers = channels)
        A Labels layer (e.g. the segmentation preview) is meshed as it is.
    method : {"threshold", "chan_vese", "geodesic"}
        Threshold alone, or refined by a morphological level set
        (:func:`napari_tissue_cartography.segment`).
    threshold : float or None
        Intensity threshold; None: Otsu's.
    sigma : float
        Gaussian smoothing before thresholding, µm. The default (2 µm) with Otsu's threshold
        gives the sample embryo a closed genus-0 surface.
    channel : int
        Channel of a multi-channel input.
    downsample : int
        Segment a block-mean copy reduced by this factor (mapped back exactly).
    smooth_iterations : int
        Taubin smoothing iterations (0: none).
    target_edge_length : float, optional
        µm; isotropic remeshing to this edge length (None: none).
    surface : {"solid", "shell middle", "shell outer"}
        ``"solid"``: the object is filled and its boundary meshed. The shell kinds treat the
        segmentation as a sheet (e.g. a membrane-marked epithelium) and mesh its middle
        (or outer face) with :func:`napari_tissue_cartography.surface.mesh_thin_shell`.
    closing : float
        µm; morphological closing that bridges gaps in the sheet before filling.
    """
    layers = layer if isinstance(layer, (list, tuple)) else [layer]
    if not layers or layers[0] is None:
        raise InputError("image: no Image or Labels layer chosen")
    is_mask = len(layers) == 1 and layer_kind(layers[0]) == "labels"
    vol = layers_to_volume(layers)
    name = name or f"{layers[0].name.replace(' segmentation', '')} surface"
    return _add(viewer, drain(mesh_step(vol, method, threshold, sigma, channel, downsample, smooth_iterations,
                                        target_edge_length, is_mask, name, surface, closing)))


# -- UV maps ------------------------------------------------------------------------------


def uv_distortion(mesh: Mesh, quality: dict | None = None) -> np.ndarray:
    """Per-vertex area distortion of a UV map: ``log r``, ``r`` = UV area share / 3D area share.

    0 keeps areas; ``+log 2`` a region that takes twice its share of the map. The per-face
    values of :func:`napari_tissue_cartography.uv_quality` averaged onto the vertices with
    3D-area weights (``face_to_vertex``). NaN where faces have no UV.
    """
    from .. import uv as uvm

    if mesh.uv is None:
        return np.full(mesh.n_vertices, np.nan)
    q = quality if quality is not None else uvm.uv_quality(mesh)
    return uvm.face_to_vertex(mesh, q["area_distortion_per_face"])


def _uv_mesh(mesh: Mesh, method: str, obj_path=None, axis: int = 1, points=None):
    """The mesh with its new UV map, and the seam (µm points) for "seam from points" (else None)."""
    from .. import uv as uvm

    if method == "import OBJ":
        if not obj_path:
            raise InputError("obj_path: choose the OBJ file whose UV map to import")
        other = ntc_io.read_obj(obj_path)
        if other.uv is None:
            raise InputError(f"obj_path: {obj_path} has no UV map (no vt lines)")
        same = other.n_vertices == mesh.n_vertices and np.allclose(other.vertices, mesh.vertices, atol=1e-3)
        if same and np.array_equal(other.faces, mesh.faces):
            return mesh.copy(uv=other.uv, uv_faces=other.uv_faces), None  # this mesh, the file's UVs
        if same:
            return other, None
        # a different mesh: take the file's mesh with its UVs, saying so
        warnings.warn(
            f"import OBJ: {Path(obj_path).name} has other vertices than the chosen surface; "
            "the file's mesh (with its UV map) replaces it",
            stacklevel=2,
        )
        return other, None
    if method == "automatic":
        return uvm.uv_atlas(mesh), None
    if method == "disk":
        return uvm.uv_disk(mesh), None
    if method == "tube":
        return uvm.uv_tube(mesh), None
    if method == "cylinder":
        return uvm.uv_cylindrical(mesh, axis=axis), None
    if method == "sphere":
        return uvm.uv_spherical(mesh, axis=axis), None
    if method == "axis":
        return uvm.uv_axis(mesh, axis=axis), None
    if method == "seam from points":
        pts = np.asarray(points, dtype=float) if points is not None else np.zeros((0, 3))
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
            raise InputError(
                "points: pick at least 2 points on the surface (3D Points layer) to draw a seam; "
                f"got {len(pts) if pts.ndim == 2 else 0}"
            )
        idx = uvm.closest_vertices(mesh, pts)
        path = uvm.geodesic_path(mesh, idx)
        return uvm.uv_from_seam(mesh, path), mesh.vertices[path]
    raise InputError(f"method: expected one of {UV_METHODS}, got {method!r}")


def uv_step(mesh: Mesh, method: str, obj_path=None, axis: int = 1, points=None, name: str = "surface",
            metadata: dict | None = None):
    """Step: compute (or import) a UV map → the Surface layer tuple, distortion as vertex colours.

    ``vertex_values`` are :func:`uv_distortion` (log area ratio, colormap "PiYG",
    contrast -1..1); ``metadata["ntc_uv_quality"]`` holds :func:`napari_tissue_cartography.uv_quality`.
    """
    from .. import uv as uvm

    yield f"UV map: {method}"
    out, seam = _uv_mesh(mesh, method, obj_path=obj_path, axis=axis, points=points)
    if out.uv is None:
        raise InputError(f"UV map: method {method!r} produced no UV coordinates")
    yield "distortion"
    out.name = mesh.name
    meta = dict(metadata or {})
    meta.pop("ntc_quality", None) if out.n_vertices != mesh.n_vertices else None
    meta["ntc_uv_method"] = method
    q = uvm.uv_quality(out)
    # keep the scalar summary (the per-face arrays are recomputed when needed)
    meta["ntc_uv_quality"] = {k: v for k, v in q.items() if not isinstance(v, np.ndarray)}
    dist = uv_distortion(out, q)
    tuples = [mesh_to_surface_tuple(out, name, vertex_values=dist, colormap="PiYG", contrast_limits=(-1.0, 1.0),
                                    metadata=meta)]
    if seam is not None:
        # the cut, vertex by vertex along the geodesic path (µm)
        tuples.append((seam, dict(name=f"{name} seam", size=1.5, face_color="red", border_width=0,
                                  metadata={"ntc_seam": True}), "points"))
    return tuples


def compute_uv(viewer, surface_layer, method: str = "automatic", obj_path=None, axis: int = 1, points_layer=None):
    """Give a Surface layer a UV map, computed or imported; show its area distortion as colours.

    Parameters
    ----------
    viewer : napari.Viewer or None
    surface_layer : napari Surface layer
    method : one of :data:`UV_METHODS`
        "import OBJ" (``obj_path``), "automatic" (xatlas atlas), "disk" (harmonic / LSCM of an
        open surface), "cylinder" / "sphere" / "axis" (about ``axis`` 0=Z, 1=Y, 2=X), or
        "seam from points": the closed surface is cut along the geodesic path through the
        points of ``points_layer`` (picked on the surface in 3D), then unwrapped.
    points_layer : napari Points layer, optional
        World coordinates (µm, Z, Y, X).

    The layer is updated in place (same name); its ``metadata["ntc_mesh"]`` carries the UV.
    """
    mesh = surface_to_mesh(surface_layer)
    pts = None
    if method == "seam from points":
        if points_layer is None:
            raise InputError("points: choose a Points layer with the seam's points picked on the surface")
        if layer_kind(points_layer) != "points":
            raise InputError(f"points: layer {points_layer.name!r} is {kind_phrase(points_layer)}; "
                             "expected a Points layer")
        pts = _points_world(points_layer)
    meta = {k: v for k, v in (surface_layer.metadata or {}).items() if k not in (MESH_KEY, NEW_TO_OLD_KEY)}
    tuples = drain(uv_step(mesh, method, obj_path, axis, pts, surface_layer.name, meta))
    if viewer is not None:
        add_uv_layers(viewer, tuples)
    return tuples


def add_uv_layers(viewer, tuples) -> None:
    """Update the surface with its new UV map; hide a seam layer left from an earlier cut."""
    add_layer_tuples(viewer, tuples)
    seam = f"{tuples[0][1]['name']} seam"
    if len(tuples) == 1 and seam in viewer.layers:
        viewer.layers[seam].visible = False


def _points_world(points_layer) -> np.ndarray:
    pts = np.asarray(points_layer.data, dtype=float)
    if pts.size == 0:
        return np.zeros((0, 3))
    if pts.shape[1] != 3:
        raise InputError(f"points: layer {points_layer.name!r} has {pts.shape[1]}D points; expected 3D (Z, Y, X)")
    return pts * np.asarray(points_layer.scale)[-3:] + np.asarray(points_layer.translate)[-3:]


def pick_on_surface(surface_layer, position, view_direction) -> np.ndarray | None:
    """The first point where the viewing ray through ``position`` meets the surface, or None.

    ``position`` and ``view_direction`` are world coordinates (µm, Z, Y, X), as napari's mouse
    events give them in 3D; the ray is followed from the camera (the smallest ray parameter
    wins). Möller-Trumbore ray-triangle intersection over all faces.
    """
    v = _surface_world(surface_layer)
    f = np.asarray(surface_layer.data[1], dtype=np.int64)
    o = np.asarray(position, dtype=float)[-3:]
    d = np.asarray(view_direction, dtype=float)[-3:]
    if not np.any(d):
        return None
    d = d / np.linalg.norm(d)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    e1, e2 = b - a, c - a
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tv = o - a
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    w = (qv @ d) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    hit = ok & (u >= 0) & (w >= 0) & (u + w <= 1)
    if not hit.any():
        return None
    t_hit = t[hit].min()
    return o + t_hit * d


def _surface_world(surface_layer) -> np.ndarray:
    verts = np.asarray(surface_layer.data[0], dtype=float)
    return verts * np.asarray(surface_layer.scale)[-3:] + np.asarray(surface_layer.translate)[-3:]


def add_seam_points_layer(viewer, surface_layer=None, name: str = "seam points"):
    """Add a 3D Points layer for the seam; clicking on ``surface_layer`` in 3D adds a point on it.

    The viewer switches to 3D. A click (press and release without dragging; dragging still
    rotates the view) casts the viewing ray onto the surface (:func:`pick_on_surface`) and adds
    the first point it meets to the layer; clicks beside the surface add nothing. Points can
    also be typed in (``layer.data``), in world µm (Z, Y, X).
    """
    layer = viewer.add_points(np.zeros((0, 3)), ndim=3, name=name, size=4, face_color="yellow")
    viewer.dims.ndisplay = 3
    layer.mode = "pan_zoom"
    if surface_layer is not None:

        def on_click(lay, event):
            if viewer.dims.ndisplay != 3 or getattr(event, "button", 1) != 1:
                return
            start = np.asarray(event.pos)
            yield
            moved = False
            while event.type == "mouse_move":
                moved = moved or np.linalg.norm(np.asarray(event.pos) - start) > 4
                yield
            if moved or surface_layer not in viewer.layers:
                return
            p = pick_on_surface(surface_layer, event.position, event.view_direction)
            if p is not None:
                lay.add(lay.world_to_data(p))

        layer.mouse_drag_callbacks.append(on_click)
    return layer


# -- projection ---------------------------------------------------------------------------


def project_step(volume: Volume, mesh: Mesh, size=256, offsets=(0.0,), grid: str = "center",
                 texture: bool = True, texture_channels=None, name: str = "projection",
                 surface_name: str | None = None, surface_metadata: dict | None = None):
    """Step: the cartographic projection → Image layer tuples (+ the textured Surface tuple).

    Returns the projection tuples of :func:`projection_to_layer_tuples`, then (``texture``) the
    Surface layer tuple of ``mesh`` with the projection's layer closest to offset 0 as its
    texture (channels ``texture_channels``, default all, composite colours).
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
    projection = project(volume, mesh, size_, offsets=tuple(offs.tolist()), grid=grid)
    if projection.channel_names is None or projection.channel_names[0].startswith("channel "):
        projection.channel_names = list(volume.channel_names)
    projection.metadata.setdefault("mesh_name", mesh.name)
    yield "making layers"
    tuples = projection_to_layer_tuples(projection, name=name)
    if texture:
        l0 = int(np.argmin(np.abs(projection.offsets)))
        tex = projection_texture(projection, channels=texture_channels, layer=l0)
        meta = dict(surface_metadata or {})
        meta[PROJECTION_KEY] = projection
        tuples.append(mesh_to_surface_tuple(mesh, surface_name or mesh.name or "surface", texture=tex,
                                            shading="none", metadata=meta))
    return tuples


def show_projection_layer(viewer, tuples) -> None:
    """Move the layer slider (axis 0) to the projection's layer closest to offset 0."""
    for data, kw, lt in tuples:
        proj = kw.get("metadata", {}).get(PROJECTION_KEY)
        if lt == "image" and proj is not None and "ntc_channel" in kw["metadata"]:
            l0 = int(np.argmin(np.abs(proj.offsets)))
            viewer.dims.set_point(0, kw["translate"][0] + l0 * kw["scale"][0])
            return


def project_to_layers(viewer, image_layers, surface_layer, size=256, offsets=(0.0,), grid: str = "center",
                      texture: bool = True, texture_channels=None, name: str = "projection"):
    """Project Image layers (the channels) onto the UV map of a Surface layer.

    Parameters
    ----------
    viewer : napari.Viewer or None
    image_layers : Image layer or list of Image layers
        The channels (same shape and scale = spacing).
    surface_layer : Surface layer with a UV map (``metadata["ntc_mesh"]``)
    size : int or (H, W)
        Pixels of the UV grid.
    offsets : float, sequence or str
        µm along the normals (see :func:`parse_offsets`).
    grid : {"center", "btc"}
    texture : bool
        Also show the projection as a texture on the surface (the Surface layer is updated in
        place, its vertices split at the UV seams).
    texture_channels : list of int, optional
        Channels composited into the texture (default: all).

    Returns
    -------
    list of layer data tuples
        ``"<name> <channel>"`` (L, H, W) per channel, ``"<name> positions"`` and
        ``"<name> normals"`` (3, H, W), then the textured surface. The map is placed beside the
        surface in µm (see :func:`~._layers.projection_to_layer_tuples`) and the layer slider
        moves to offset 0.
    """
    vol = layers_to_volume(image_layers)
    mesh = surface_to_mesh(surface_layer, require_uv=True)
    meta = {k: v for k, v in (surface_layer.metadata or {}).items() if k not in (MESH_KEY, NEW_TO_OLD_KEY)}
    tuples = _add(viewer, drain(project_step(vol, mesh, size, offsets, grid, texture, texture_channels, name,
                                             surface_layer.name, meta)))
    if viewer is not None:
        show_projection_layer(viewer, tuples)
    return tuples


# -- vertex shading -----------------------------------------------------------------------


def shade_step(volume: Volume, mesh: Mesh, offset: float = 0.0, channel: int = 0, name: str = "shading"):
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


def add_shading_layer(viewer, tuples, surface_layer) -> None:
    """Add the shading layer; the first time, hide the surface it shades (they would overlap)."""
    first = tuples[0][1]["name"] not in viewer.layers
    add_layer_tuples(viewer, tuples)
    if first and surface_layer is not None and surface_layer in viewer.layers:
        surface_layer.visible = False


def shade_vertices(viewer, image_layer, surface_layer, offset: float = 0.0, name: str | None = None):
    """Show the intensity of ``image_layer`` at ``offset`` µm along the normals on the surface.

    Adds (or updates) a Surface layer ``"<surface> shading"`` whose ``vertex_values`` are the
    sampled intensities (no UV map needed); the first time, the shaded surface is hidden.
    """
    vol = layers_to_volume(image_layer)
    mesh = surface_to_mesh(surface_layer)
    tuples = drain(shade_step(vol, mesh, offset, 0, name or f"{surface_layer.name} shading"))
    if viewer is not None:
        add_shading_layer(viewer, tuples, surface_layer)
    return tuples


# -- saving -------------------------------------------------------------------------------


def save_step(folder, basename: str, mesh: Mesh | None = None, projection: Projection | None = None,
              overwrite: bool = False, metadata: dict | None = None):
    """Step: write ``<basename>.obj``, ``<basename>_projection.tif`` (+ sidecars), ``<basename>_session.json``.

    Returns the written paths (no layers).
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

        everything += list(projection_paths(targets[-1]).values())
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
        res = ntc_io.write_projection(projection, targets[-1], overwrite=overwrite)
        if isinstance(res, dict):
            written.extend(str(p) for p in res.values())
        elif isinstance(res, (list, tuple)):
            written.extend(str(p) for p in res)
        elif res is not None and isinstance(res, (str, os.PathLike)):
            written.append(str(res))
        else:
            written.append(str(targets[-1]))
    yield "writing session metadata"
    from .._version import __version__

    info = {"software": "napari-tissue-cartography", "version": __version__, "files": written}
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
        info["steps"] = _jsonable(metadata)
    session.write_text(json.dumps(info, indent=2))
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


def save_results(folder, basename: str = "tissue", surface_layer=None, projection_layer=None,
                 overwrite: bool = False) -> list[str]:
    """Save the mesh (OBJ with UV) of a Surface layer, the projection of a projection layer, and
    a session JSON (parameters of the steps kept in the layers' metadata). Returns the paths."""
    mesh = surface_to_mesh(surface_layer) if surface_layer is not None else None
    proj = layer_projection(projection_layer) if projection_layer is not None else None
    meta = {}
    for lay in (surface_layer, projection_layer):
        if lay is not None:
            meta[lay.name] = {k: v for k, v in (lay.metadata or {}).items()
                              if k.startswith("ntc_") and k not in (MESH_KEY, NEW_TO_OLD_KEY, PROJECTION_KEY)}
    return drain(save_step(folder, basename, mesh, proj, overwrite, meta))


# -- the demo -----------------------------------------------------------------------------


def show_pipeline(viewer, volume: Volume, mesh: Mesh, projection: Projection, channels=None):
    """Show a whole result: the volume (hidden), the surface textured with the projection, and
    the projection as a flat map beside it (``"map <channel>"`` layers), in one 3D view.

    The map is placed as by :func:`project_to_layers` (nominal µm per pixel, beside the
    surface along X). Returns the added layers.
    """
    if not isinstance(volume, Volume) or not isinstance(mesh, Mesh) or not isinstance(projection, Projection):
        raise InputError("show_pipeline: expected (Volume, Mesh, Projection)")
    tuples = volume_to_layer_tuples(volume)
    for t in tuples:
        t[1]["opacity"] = 0.35
        t[1]["visible"] = False
    l0 = int(np.argmin(np.abs(projection.offsets)))
    tex = projection_texture(projection, channels=channels, layer=l0)
    tuples.append(mesh_to_surface_tuple(mesh, mesh.name or "surface", texture=tex, shading="none",
                                        metadata={PROJECTION_KEY: projection}))
    tuples += [t for t in projection_to_layer_tuples(projection, name="map") if not t[1]["metadata"].get("ntc_field")]
    layers = add_layer_tuples(viewer, tuples)
    viewer.dims.ndisplay = 3
    viewer.reset_view()
    return layers
