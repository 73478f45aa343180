"""The viewer API: every widget action as a function of a napari viewer, for scripted sessions.

Each function takes a ``napari.Viewer`` and layers (every other parameter is keyword-only),
runs the same step the dock widget runs, adds (or updates, by name) the resulting layers and
returns them::

    import napari
    from napari_tissue_cartography import viewer as ntv

    viewer = napari.Viewer(ndisplay=3)
    ntv.load_sample(viewer)                                        # membrane, nuclei
    (surface,) = ntv.mesh_volume(viewer, viewer.layers["membrane"], sigma=2.0)
    ntv.compute_uv(viewer, surface, method="sphere")
    layers = ntv.project_to_layers(viewer, [viewer.layers["membrane"], viewer.layers["nuclei"]],
                                   surface, size=256, offsets=(-2, 0, 2))
    ntv.projection_of(layers[0])                                   # the Projection behind a layer

With ``viewer=None`` a function computes only and returns the layer data tuples
``(data, kwargs, layer_type)``.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..types import Mesh, Projection, Volume
from ._layers import (
    MESH_KEY,
    NEW_TO_OLD_KEY,
    OFFSET_AXIS,
    PROJECTION_KEY,
    add_layer_tuples,
    kind_phrase,
    layer_kind,
    layer_projection,
    projection_or_none,
    layers_to_volume,
    mesh_to_surface_tuple,
    projection_texture,
    projection_to_layer_tuples,
    surface_to_mesh,
    volume_to_layer_tuples,
)
from ._steps import (
    HISTORY_KEY,
    load_volume_step,
    merge_histories,
    mesh_step,
    project_step,
    save_step,
    segment_step,
    shade_step,
    uv_step,
)
from ._worker import run_step

__all__ = [
    "load_sample",
    "load_volume",
    "segment_preview",
    "mesh_volume",
    "compute_uv",
    "add_uv_layers",
    "pick_on_surface",
    "add_seam_points_layer",
    "project_to_layers",
    "show_projection_layer",
    "shade_vertices",
    "add_shading_layer",
    "save_results",
    "projection_of",
    "show_pipeline",
    "compute_flow",
]


def _drain(viewer, gen):
    """Run a step to the end; its warnings become napari notifications (with a viewer) or are
    re-raised as Python warnings (``viewer=None``)."""
    import warnings

    from ..errors import InputWarning

    value, msgs = run_step(gen, notify=viewer is not None)
    if viewer is None:
        for m in msgs:
            warnings.warn(m, InputWarning, stacklevel=3)
    return value


def _add(viewer, tuples):
    """The layers added or updated (with a viewer), or the layer data tuples (``viewer=None``)."""
    if viewer is not None:
        return add_layer_tuples(viewer, tuples)
    return tuples


def _history(layers) -> list:
    """The step records behind some layers (``metadata["ntc_history"]``), each once."""
    hs = []
    for lay in layers:
        meta = getattr(lay, "metadata", None) or {}
        proj = meta.get(PROJECTION_KEY)
        hs.append(meta.get(HISTORY_KEY) or (proj.metadata.get(HISTORY_KEY) if proj is not None else None))
    return merge_histories(*hs)


# -- loading ------------------------------------------------------------------------------


def load_sample(viewer=None, *, mesh: bool = False) -> list:
    """Add the synthetic embryo (membrane, nuclei Image layers; ``mesh=True``: also its mesh).

    Parameters
    ----------
    viewer : napari.Viewer or None
        None: return the layer data tuples only.
    mesh : bool
        Also add the embryo's surface (an ellipsoid, µm) with a latitude-longitude UV map.

    Returns
    -------
    list
        The layers added (Image layers with ``scale = spacing`` = (2, 1.5, 1.5) µm, (Z, Y, X)),
        or their data tuples without a viewer. They carry a session record, so a session
        started from the sample replays (``ntc replay``).
    """
    from ._sample import embryo_mesh_sample, embryo_sample

    tuples = embryo_sample()
    if mesh:
        tuples = tuples + embryo_mesh_sample()
    return _add(viewer, tuples)


def load_volume(viewer, path, *, spacing=None, channel_axis=None, kind: str = "auto", name: str | None = None):
    """Read a volume or ilastik map and add one Image layer per channel (``scale = spacing``).

    Parameters
    ----------
    viewer : napari.Viewer or None
    path : str or Path
        tif (ImageJ / OME metadata), h5, or an ilastik export; a movie (time axis) gives
        (T, Z, Y, X) layers with a time slider.
    spacing : (3,) float, optional
        µm per voxel (Z, Y, X); overrides the file's calibration.
    channel_axis : int, optional
        Axis of the file's 4D array that holds the channels when the file does not say.
    kind : {"auto", "volume", "ilastik"}
    name : str, optional
        Layer name (one channel) or prefix.

    Returns
    -------
    list
        The Image layers added (with a viewer), else the layer data tuples.
    """
    return _add(viewer, _drain(viewer, load_volume_step(path, spacing=spacing, channel_axis=channel_axis, kind=kind,
                                               name=name)))


# -- segmentation and meshing -------------------------------------------------------------


def segment_preview(viewer, layer, *, method: str = "threshold", threshold=None, sigma: float = 2.0,
                    channel: int = 0, downsample: int = 1, name: str | None = None, surface: str = "solid",
                    closing: float = 0.0):
    """Segment an Image layer (threshold / Otsu, optionally refined by a level set) and show the
    mask as a Labels layer ``"<layer> segmentation"``. Parameters as in :func:`mesh_volume`."""
    layers = layer if isinstance(layer, (list, tuple)) else [layer]
    vol = layers_to_volume(layer)
    name = name or f"{layers[0].name} segmentation"
    return _add(viewer, _drain(viewer, segment_step(vol, method=method, threshold=threshold, sigma=sigma, channel=channel,
                                           downsample=downsample, name=name, surface=surface, closing=closing,
                                           history=_history(layers), inputs=[lay.name for lay in layers])))


def mesh_volume(viewer, layer, *, method: str = "threshold", threshold=None, sigma: float = 2.0, channel: int = 0,
                downsample: int = 1, smooth_iterations: int = 10, target_edge_length: float | None = None,
                name: str | None = None, surface: str = "solid", closing: float = 0.0,
                open_at_border: bool = False):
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
    open_at_border : bool
        Leave the surface open where the volume ends (no lid; a tissue cut by the field of view).
    """
    layers = layer if isinstance(layer, (list, tuple)) else [layer]
    if not layers or layers[0] is None:
        raise InputError("image: no Image or Labels layer chosen")
    is_mask = len(layers) == 1 and layer_kind(layers[0]) == "labels"
    vol = layers_to_volume(layers)
    name = name or f"{layers[0].name.replace(' segmentation', '')} surface"
    return _add(viewer, _drain(viewer, mesh_step(vol, method=method, threshold=threshold, sigma=sigma, channel=channel,
                                        downsample=downsample, smooth_iterations=smooth_iterations,
                                        target_edge_length=target_edge_length, is_mask=is_mask, name=name,
                                        surface=surface, closing=closing, history=_history(layers),
                                        inputs=[lay.name for lay in layers], open_at_border=open_at_border)))


# -- UV maps ------------------------------------------------------------------------------


def compute_uv(viewer, surface_layer, *, method: str = "automatic", obj_path=None, axis: int = 1,
               points_layer=None, seam_layers=None, solver: str | None = None, boundary: str | None = None,
               join: bool = True, checker: bool = False, beside: bool = False):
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
    seam_layers : list of napari Points layers, optional
        Several seams for "seam from points", one Points layer each (points in order along the
        seam, picked on the surface: :func:`add_seam_points_layer` with ``seam_id``); a seam
        that meets no earlier one is joined to them (``join``). Instead of ``points_layer``.
    solver, boundary : str, optional
        The disk map of "disk" and "seam from points": ``"harmonic"``, ``"lscm"``,
        ``"arap"``, ``"slim"``; ``"free"`` (not harmonic), ``"circle"``, ``"square"``.
    checker : bool
        Show a checker texture through the UV map on the surface instead of the distortion.
    beside : bool
        Also show the map beside the surface (layer ``"<surface> UV map"``, the seams on it as
        ``"<surface> UV seams"``) and the cut as coloured paths (``"<surface> seam paths"``).

    Notes
    -----
    The layer is updated in place (same name); its ``metadata["ntc_mesh"]`` carries the UV.
    """
    mesh = surface_to_mesh(surface_layer)
    pts = None
    if method == "seam from points" and seam_layers is None:
        if points_layer is None:
            raise InputError("points: choose a Points layer with the seam's points picked on the surface")
        if layer_kind(points_layer) != "points":
            raise InputError(f"points: layer {points_layer.name!r} is {kind_phrase(points_layer)}; "
                             "expected a Points layer")
        pts = _points_world(points_layer)
    meta = {k: v for k, v in (surface_layer.metadata or {}).items() if k not in (MESH_KEY, NEW_TO_OLD_KEY)}
    if seam_layers is not None or checker or beside:
        from ._uv_steps import uv_design_step

        seams, ids = None, None
        if seam_layers is not None:
            if points_layer is not None:
                raise InputError("points_layer/seam_layers: give one seam as points_layer or several as seam_layers")
            for lay in seam_layers:
                if layer_kind(lay) != "points":
                    raise InputError(f"seam_layers: layer {lay.name!r} is {kind_phrase(lay)}; expected a Points layer")
            seams = [_points_world(lay) for lay in seam_layers]
            ids = [(lay.metadata or {}).get("ntc_seam_id", k) for k, lay in enumerate(seam_layers)]
        elif pts is not None:
            seams, ids = [pts], None
        tuples = _drain(viewer, uv_design_step(mesh, method=method, obj_path=obj_path, axis=axis, seams=seams,
                                               solver=solver, boundary=boundary, join=join, checker=checker,
                                               beside=beside, name=surface_layer.name, metadata=meta,
                                               seam_ids=ids))
    else:
        tuples = _drain(viewer, uv_step(mesh, method=method, obj_path=obj_path, axis=axis, points=pts,
                                        name=surface_layer.name, metadata=meta, solver=solver, boundary=boundary))
    if viewer is not None:
        return add_uv_layers(viewer, tuples)
    return tuples


def add_uv_layers(viewer, tuples) -> list:
    """Update the surface with its new UV map (and the design layers of :mod:`._uv_steps`); hide
    the seam, seam paths and map layers left from an earlier map. Returns the layers added or
    updated."""
    for _, kw, ltype in tuples:
        # Vectors (the seam paths) are replaced, not updated: their count and colours change
        if ltype == "vectors" and kw["name"] in viewer.layers:
            viewer.layers.remove(kw["name"])
    layers = add_layer_tuples(viewer, tuples)
    base = tuples[0][1]["name"]
    made = {kw["name"] for _, kw, _ in tuples}
    for left in (f"{base} seam", f"{base} seam paths", f"{base} UV map", f"{base} UV seams"):
        # an earlier map's cut or map would be taken for this one's
        if left not in made and left in viewer.layers:
            viewer.layers[left].visible = False
    return layers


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

    Parameters
    ----------
    surface_layer : napari.layers.Surface
    position : (3,) float
        A point on the ray, world µm (Z, Y, X).
    view_direction : (3,) float
        The ray's direction (need not be unit length).

    Returns
    -------
    (3,) float array or None
        The hit in world µm (Z, Y, X); None when the ray misses the surface.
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


def add_seam_points_layer(viewer, surface_layer=None, *, name: str = "seam points", seam_id: int | None = None):
    """Add a 3D Points layer for the seam; clicking on ``surface_layer`` in 3D adds a point on it.

    With ``seam_id`` (0, 1, ...: one layer per seam of a several-seam cut) the points take
    that seam's colour and ``metadata`` records the seam (``ntc_seam_points``: the surface's
    name, ``ntc_seam_id``), so that the UV widget lists the layer among the surface's seams.

    The viewer switches to 3D. A click (press and release without dragging; dragging still
    rotates the view) casts the viewing ray onto the surface (:func:`pick_on_surface`) and adds
    the first point it meets to the layer; clicks beside the surface add nothing. Points can
    also be typed in (``layer.data``), in world µm (Z, Y, X).

    Parameters
    ----------
    viewer : napari.Viewer
    surface_layer : napari.layers.Surface, optional
        The surface clicks are cast onto (without one the layer is a plain Points layer).
    name : str
        Name of the Points layer.
    seam_id : int, optional
        The seam (0, 1, ...) of a several-seam cut that these points draw.

    Returns
    -------
    napari.layers.Points
    """
    if seam_id is None:
        layer = viewer.add_points(np.zeros((0, 3)), ndim=3, name=name, size=4, face_color="yellow")
    else:
        from ._uv_steps import SEAM_ID_KEY, SEAM_POINTS_KEY, seam_color

        size = 4
        if surface_layer is not None:  # a point a little wider than the seam's path, whatever the surface's size
            ext = np.ptp(_surface_world(surface_layer), axis=0)
            size = float(max(0.02 * np.linalg.norm(ext), 1e-3))
        meta = {SEAM_POINTS_KEY: None if surface_layer is None else surface_layer.name, SEAM_ID_KEY: int(seam_id)}
        layer = viewer.add_points(np.zeros((0, 3)), ndim=3, name=name, size=size,
                                  face_color=seam_color(seam_id), border_color="white", metadata=meta)
        layer.current_face_color = tuple(seam_color(seam_id))
        layer.current_size = size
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


def show_projection_layer(viewer, tuples) -> None:
    """Make a projection (or time-lapse) result visible: name its world axes ("offset µm",
    "time"), move the offset slider to the layer closest to offset 0 and frame the view on
    the volume and the map (the map shows at every Z slider position: see
    :func:`~._layers.projection_to_layer_tuples`)."""
    for data, kw, lt in tuples:
        meta = kw.get("metadata", {})
        proj = meta.get(PROJECTION_KEY)
        if lt == "image" and proj is not None and "ntc_channel" in meta:
            nd = viewer.dims.ndim
            ax = nd - np.ndim(data)  # the world axis of the layer's first (offset) axis
            if ax < 0:
                return
            labels = list(viewer.dims.axis_labels)
            labels[ax] = OFFSET_AXIS
            if np.ndim(data) == 5:
                labels[ax + 1] = "time"
            if nd >= 3:
                labels[-3:] = ["Z", "Y", "X"]
            viewer.dims.axis_labels = labels
            l0 = int(np.argmin(np.abs(proj.offsets)))
            viewer.dims.set_point(ax, kw["translate"][0] + l0 * kw["scale"][0])
            viewer.reset_view()
            return


def project_to_layers(viewer, image_layers, surface_layer, *, size=256, offsets=(0.0,), grid: str = "center",
                      texture: bool = True, texture_channels=None, name: str = "projection",
                      reduce: str | None = None):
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
    reduce : {None, "max", "mean", "sum", "best_focus"}
        Collapse the offsets into one layer (:func:`napari_tissue_cartography.project`);
        ``"best_focus"`` also adds ``"<name> best focus"``, the offset (µm) chosen per pixel.

    Returns
    -------
    list
        The layers added or updated (layer data tuples with ``viewer=None``):
        ``"<name> <channel>"`` (L, H, W) per channel, ``"<name> positions"`` and
        ``"<name> normals"`` (3, H, W), then the textured surface. The map is placed beside the
        surface in µm (see :func:`~._layers.projection_to_layer_tuples`) and the layer slider
        moves to offset 0.
    """
    images = image_layers if isinstance(image_layers, (list, tuple)) else [image_layers]
    vol = layers_to_volume(image_layers)
    mesh = surface_to_mesh(surface_layer, require_uv=True)
    meta = {k: v for k, v in (surface_layer.metadata or {}).items() if k not in (MESH_KEY, NEW_TO_OLD_KEY)}
    tuples = _drain(viewer, project_step(vol, mesh, size=size, offsets=offsets, grid=grid, texture=texture,
                                texture_channels=texture_channels, name=name, surface_name=surface_layer.name,
                                surface_metadata=meta, history=_history([*images, surface_layer]),
                                images=[lay.name for lay in images], reduce=reduce))
    if viewer is None:
        return tuples
    layers = add_layer_tuples(viewer, tuples)
    show_projection_layer(viewer, tuples)
    return layers


# -- vertex shading -----------------------------------------------------------------------


def add_shading_layer(viewer, tuples, surface_layer) -> list:
    """Add the shading layer; the first time, hide the surface it shades (they would overlap).
    Returns the layers added or updated."""
    first = tuples[0][1]["name"] not in viewer.layers
    layers = add_layer_tuples(viewer, tuples)
    if first and surface_layer is not None and surface_layer in viewer.layers:
        surface_layer.visible = False
    return layers


def shade_vertices(viewer, image_layer, surface_layer, *, offset: float = 0.0, name: str | None = None):
    """Show the intensity of ``image_layer`` at ``offset`` µm along the normals on the surface.

    Adds (or updates) a Surface layer ``"<surface> shading"`` whose ``vertex_values`` are the
    sampled intensities (no UV map needed); the first time, the shaded surface is hidden.

    Parameters
    ----------
    viewer : napari.Viewer or None
    image_layer : napari.layers.Image
        The volume channel to sample (``scale = spacing``).
    surface_layer : napari.layers.Surface
    offset : float
        µm along the outward normals (negative: inside).
    name : str, optional
        Layer name (default ``"<surface> shading"``).

    Returns
    -------
    list
        The Surface layer added or updated (or its data tuple without a viewer).
    """
    vol = layers_to_volume(image_layer)
    mesh = surface_to_mesh(surface_layer)
    tuples = _drain(viewer, shade_step(vol, mesh, offset=offset, channel=0, name=name or f"{surface_layer.name} shading"))
    if viewer is not None:
        return add_shading_layer(viewer, tuples, surface_layer)
    return tuples


# -- saving -------------------------------------------------------------------------------


def save_results(folder, *, basename: str = "tissue", surface_layer=None, projection_layer=None,
                 overwrite: bool = False) -> list[str]:
    """Save the mesh (OBJ with UV) of a Surface layer, the projection of a projection layer, and
    the session file ``<basename>_session.json``: the steps that made them (load, segment, mesh,
    UV, project, with their parameters), which ``ntc replay`` redoes headless
    (:func:`napari_tissue_cartography.pipeline.replay_session`). Nothing is written when a
    target exists (unless ``overwrite``).

    Parameters
    ----------
    folder : str or Path
        Output folder (made if missing).
    basename : str
        Stem of the files: ``<basename>.obj``, ``<basename>_projection.tif`` (+ positions,
        normals, JSON sidecar), ``<basename>_session.json``.
    surface_layer : napari.layers.Surface, optional
    projection_layer : napari.layers.Image, optional
        A layer of a projection (:func:`projection_of` finds its Projection).
    overwrite : bool
        Replace existing files.

    Returns
    -------
    list of str
        The paths written, the session file last.
    """
    mesh = surface_to_mesh(surface_layer) if surface_layer is not None else None
    proj = layer_projection(projection_layer) if projection_layer is not None else None
    meta = {}
    for lay in (surface_layer, projection_layer):
        if lay is not None:
            meta[lay.name] = {k: v for k, v in (lay.metadata or {}).items()
                              if k.startswith("ntc_") and k not in (MESH_KEY, NEW_TO_OLD_KEY, PROJECTION_KEY)}
    history = _history([lay for lay in (surface_layer, projection_layer) if lay is not None])
    return _drain(True, save_step(folder, basename=basename, mesh=mesh, projection=proj, overwrite=overwrite, metadata=meta,
                           history=history))


def projection_of(layer) -> Projection | None:
    """The :class:`~napari_tissue_cartography.Projection` a layer shows, or None.

    Works for the layers the plugin made (the projection's channel, positions and normals
    layers, a surface textured with it, the distortion layers, a time-lapse result: the frame
    its time slider shows) and for those its reader read (projection files written by
    :func:`napari_tissue_cartography.write_projection` or the Save widget, opened with
    ``viewer.open(path, plugin="napari-tissue-cartography")`` or by drag-and-drop).

    Parameters
    ----------
    layer : napari layer

    Returns
    -------
    Projection or None
    """
    return projection_or_none(layer)


# -- the demo -----------------------------------------------------------------------------


def show_pipeline(viewer, volume: Volume, mesh: Mesh, projection: Projection, *, channels=None):
    """Show a whole result: the volume (hidden), the surface textured with the projection, and
    the projection as a flat map beside it (``"map <channel>"`` layers), in one 3D view.

    The map is placed as by :func:`project_to_layers` (nominal µm per pixel, beside the
    surface along X).

    Parameters
    ----------
    viewer : napari.Viewer
    volume : Volume
        (C, Z, Y, X), spacing µm.
    mesh : Mesh
        The surface, µm (Z, Y, X), with the UV map the projection was made on.
    projection : Projection
    channels : sequence of int, optional
        Channels blended into the texture, each in its colour (default: all).

    Returns
    -------
    list
        The layers added.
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


# -- tissue flow --------------------------------------------------------------------------


def compute_flow(viewer, movie_layer=None, *, store=None, dt: float = 1.0, time_unit: str = "frame",
                 method: str = "optical_flow", channel=0, margin=None, write: bool = False, stride=None,
                 name: str = "flow"):
    """Tissue flow of a projected movie: velocity Vectors (2D on the map, 3D on the surface)
    and divergence / curl / area-rate / normal-velocity map layers (what the Flow widget runs).

    Parameters
    ----------
    viewer : napari.Viewer or None
    movie_layer : Image layer, optional
        A projected movie: a Time-lapse result or a movie store opened with the plugin.
    store : str or path, optional
        A movie store (``NAME.ome.zarr``), used instead of ``movie_layer``.
    dt : float
        Time between frames in ``time_unit``; velocities are µm per ``time_unit``, the maps
        1 per ``time_unit``.
    method, channel, margin
        As :func:`napari_tissue_cartography.surface_velocity`.
    write : bool
        Write the flow into the movie store (replaces its earlier flow).
    stride : int, optional
        One arrow every ``stride`` pixels (default max(H, W) / 32).
    name : str
        Prefix of the layer names.

    Returns
    -------
    list
        The layers added or updated (layer data tuples with ``viewer=None``):
        ``"<name> divergence (1/<time_unit>)"``, ``"<name> curl (…)"``, ``"<name> area rate (…)"``,
        ``"<name> normal velocity (µm/<time_unit>)"`` (Image, (T-1, 1, H, W)), ``"<name> velocity
        2D"`` and ``"<name> velocity 3D"``
        (Vectors, (N, 2, 4)). The per-pair summary table is in each layer's
        ``metadata["ntc_flow"]["table"]``.
    """
    from ._flow_steps import flow_inputs, flow_step, show_flow_layers

    source, ref, _ = flow_inputs(movie_layer, store)
    z_range = None
    if movie_layer is not None and store is None:
        sc, tr = np.asarray(movie_layer.scale, float), np.asarray(movie_layer.translate, float)
        z_range = (tr[-3] - sc[-3] / 2, tr[-3] + sc[-3] / 2)
    tuples, _table = _drain(viewer, flow_step(source, reference=ref, dt=dt, time_unit=time_unit, method=method,
                                              channel=channel, margin=margin, write=write, stride=stride,
                                              name=name, z_range=z_range))
    layers = _add(viewer, tuples)
    if viewer is not None:
        show_flow_layers(viewer, layers)
    return layers
