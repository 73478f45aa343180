"""Conversion between napari layers (or layer data tuples) and the package's types.

This is the only place where the coordinate convention meets napari's layer transforms:

* a :class:`~napari_tissue_cartography.Volume` channel becomes an Image layer with
  ``scale = spacing`` (µm per voxel, Z, Y, X);
* a :class:`~napari_tissue_cartography.Mesh` becomes a Surface layer with ``scale = 1``
  (its vertices are already µm), so both overlay exactly;
* the Mesh itself (UV map, file normals, polygons) travels in the Surface layer's
  ``metadata["ntc_mesh"]``; when the layer shows a texture its vertices are split at the UV
  seams (one vertex per (vertex, uv) pair, :func:`~napari_tissue_cartography.split_seams`) and
  ``metadata["ntc_new_to_old"]`` maps them back;
* a :class:`~napari_tissue_cartography.Projection` becomes one Image layer per channel with
  shape (L, 1, H, W), ``metadata["ntc_projection"]`` holding the Projection, plus positions
  and normals layers (3, H, W). The layer axis (offsets, µm) is a world axis of its own
  ("offset µm", in front of the volume's Z), and the map's single Z plane is stretched over
  the volume's whole Z extent: in 2D the map is visible at every Z slider position, and
  moving Z never hides it (volumes have no offset axis, so napari broadcasts them over it).
  A time-lapse result is (L, T, 1, H, W): its time axis is the movie volume's time axis.

Functions here work on layer data tuples ``(data, kwargs, layer_type)`` so that they can run
in a worker thread; only :func:`add_layer_tuples` touches a viewer.
"""

from __future__ import annotations

import numpy as np

from ..mesh import split_seams
from ..errors import InputError
from ..types import Mesh, Projection, Volume

__all__ = [
    "MESH_KEY",
    "NEW_TO_OLD_KEY",
    "PROJECTION_KEY",
    "VOLUME_KEY",
    "volume_to_layer_tuples",
    "frames_to_layer_tuples",
    "layers_to_volume",
    "mesh_to_surface_tuple",
    "surface_to_mesh",
    "projection_to_layer_tuples",
    "movie_to_layer_tuples",
    "projection_or_none",
    "volume_z_range",
    "FRAMES_KEY",
    "projection_placement",
    "projection_texture",
    "layer_projection",
    "add_layer_tuples",
    "layer_kind",
    "kind_phrase",
]

MESH_KEY = "ntc_mesh"
#: metadata key naming the axes of a layer whose first axis is time ("T, Z, Y, X")
AXES_KEY = "ntc_axes"
TIME_AXES = "T, Z, Y, X"
NEW_TO_OLD_KEY = "ntc_new_to_old"
PROJECTION_KEY = "ntc_projection"
#: metadata key of a time-lapse result: the Projection of every frame (None where a frame failed)
FRAMES_KEY = "ntc_frames"
#: world axis label of the projection's layer (offset) axis
OFFSET_AXIS = "offset µm"
VOLUME_KEY = "ntc_volume"

#: default colormaps for the channels of a volume / projection (additive blending)
CHANNEL_COLORMAPS = ("magenta", "green", "cyan", "yellow", "red", "blue")
#: RGB of the same colours, for composite textures
_CHANNEL_RGB = {
    "magenta": (1.0, 0.0, 1.0),
    "green": (0.0, 1.0, 0.0),
    "cyan": (0.0, 1.0, 1.0),
    "yellow": (1.0, 1.0, 0.0),
    "red": (1.0, 0.0, 0.0),
    "blue": (0.0, 0.0, 1.0),
    "gray": (1.0, 1.0, 1.0),
}


def _unwrap(obj):
    """The object behind napari's ``PublicOnlyProxy`` (what a plugin widget's viewer hands out:
    ``viewer.layers[name]`` is a proxy whose ``type()`` is the proxy class), else ``obj``."""
    return getattr(obj, "__wrapped__", obj)


def layer_kind(layer) -> str:
    """The napari layer type of ``layer`` as a lower-case word ("image", "surface", ...)."""
    return type(_unwrap(layer)).__name__.lower()


def kind_phrase(layer) -> str:
    """"an Image layer", "a Surface layer", ...: for error messages."""
    kind = type(_unwrap(layer)).__name__
    return f"{'an' if kind[0] in 'AEIOU' else 'a'} {kind} layer"


def _finite_limits(a: np.ndarray, lo: float = 0.5, hi: float = 99.8) -> tuple[float, float]:
    """Robust contrast limits of the finite values of ``a`` (percentiles)."""
    a = np.asarray(a)
    flat = a.reshape(-1)  # a view for contiguous arrays (layer data are)
    fin = None
    if flat.size > 2_000_000:
        # percentiles of a strided subsample (about 1M values) are as good and much faster;
        # taking the subsample first avoids a full-size finite mask and copy
        sub = flat[:: flat.size // 1_000_000]
        fin = sub[np.isfinite(sub)]
        if fin.size < 1000:  # a small finite region the stride misses: look at everything
            fin = None
    if fin is None:
        fin = flat[np.isfinite(flat)]
    if fin.size == 0:
        return (0.0, 1.0)
    a0, a1 = np.percentile(fin, [lo, hi])
    if not a1 > a0:
        a1 = a0 + 1.0
    return (float(a0), float(a1))


# -- volumes --------------------------------------------------------------------------------


def volume_to_layer_tuples(volume: Volume, name: str | None = None, colormaps=None) -> list[tuple]:
    """One Image layer data tuple per channel, ``scale = spacing``.

    Parameters
    ----------
    volume : Volume
    name : str, optional
        Prefix of the layer names (the channel names follow it); default: the channel names.
    colormaps : sequence of str, optional
        One per channel; default magenta, green, cyan, ... (gray for a single channel).

    Returns
    -------
    list of (data (Z, Y, X), kwargs, "image")
    """
    n = volume.n_channels
    if colormaps is None:
        colormaps = ["gray"] if n == 1 else [CHANNEL_COLORMAPS[i % len(CHANNEL_COLORMAPS)] for i in range(n)]
    out = []
    for c in range(n):
        cname = volume.channel_names[c]
        lname = cname if not name else (name if n == 1 else f"{name} {cname}")
        data = volume.data[c]
        kw = dict(
            name=lname,
            scale=tuple(float(s) for s in volume.spacing),
            colormap=colormaps[c],
            blending="additive",
            metadata={
                "ntc_spacing": tuple(float(s) for s in volume.spacing),
                "ntc_channel_name": cname,
                "ntc_source": None if volume.path is None else str(volume.path),
            },
        )
        if isinstance(data, np.ndarray):
            kw["contrast_limits"] = _finite_limits(data)
        out.append((data, kw, "image"))
    return out


def frames_to_layer_tuples(frames, name: str | None = None, colormaps=None) -> list[tuple]:
    """One (T, Z, Y, X) Image layer data tuple per channel of a list of frames (Volumes).

    The layers have ``scale = (1, *spacing)`` (time in frames, then µm) and
    ``metadata["ntc_axes"] = "T, Z, Y, X"``: the time-lapse widget takes them as movies, and
    the single-volume widgets use the frame shown by the time slider.

    Raises
    ------
    InputError
        No frames, or frames of different shapes, channels or spacing.
    """
    if not frames:
        raise InputError("frames: no frame to show")
    first = frames[0]
    for k, fr in enumerate(frames[1:], 1):
        if fr.shape != first.shape or not np.allclose(fr.spacing, first.spacing):
            raise InputError(
                f"frames: frame {k} has shape {fr.shape} and spacing {tuple(fr.spacing)}, frame 0 "
                f"{first.shape} and {tuple(first.spacing)}; a time-lapse needs equal frames"
            )
    tuples = volume_to_layer_tuples(first, name=name, colormaps=colormaps)
    # memory maps stay lazy too: np.stack would read the whole movie into memory
    lazy = any(not isinstance(fr.data, np.ndarray) or isinstance(fr.data, np.memmap) for fr in frames)
    for c, (_, kw, _) in enumerate(tuples):
        if lazy:
            import dask.array as da

            data = da.stack([da.asarray(fr.data[c]) for fr in frames])
        else:
            data = np.stack([np.asarray(fr.data[c]) for fr in frames])
            kw["contrast_limits"] = _finite_limits(data)
        kw["scale"] = (1.0,) + tuple(kw["scale"])
        kw["metadata"][AXES_KEY] = TIME_AXES
        tuples[c] = (data, kw, "image")
    return tuples


def _displayed_frame(layer, n: int, axis: int = 0) -> int:
    """Index along ``axis`` (default the first, time) of the slice the viewer shows of ``layer``."""
    layer = _unwrap(layer)  # private attribute: not through a plugin proxy
    try:
        point = layer._slice_input.world_slice.point  # napari's current slice, world coordinates
        t = int(np.round(layer.world_to_data(point)[axis]))
    except (AttributeError, IndexError, TypeError, ValueError):
        t = 0
    return int(np.clip(t, 0, n - 1))


def _layer_spacing(layer) -> np.ndarray:
    scale = np.asarray(layer.scale, dtype=float)
    return scale[-3:]


def _check_not_moved(layer) -> None:
    """Refuse an Image layer placed by more than its scale: a Volume has voxel 0 at 0 µm, so a
    translated (rotated, sheared, affine) layer would be read where it is not shown."""
    n = layer.ndim
    moved = []
    tr = np.asarray(layer.translate, dtype=float)[-3:]
    if not np.allclose(tr, 0):
        moved.append(f"translate {tuple(float(t) for t in tr)} µm")
    if not np.allclose(np.asarray(layer.rotate, dtype=float), np.eye(n)):
        moved.append("a rotation")
    if not np.allclose(np.asarray(layer.shear, dtype=float), 0):
        moved.append("a shear")
    if not np.allclose(np.asarray(layer.affine.affine_matrix, dtype=float), np.eye(n + 1)):
        moved.append("an affine transform")
    if moved:
        raise InputError(
            f"volume: layer {layer.name!r} has {' and '.join(moved)}; the pipeline reads a volume with "
            "voxel 0 at 0 µm and scale = spacing only (results would not overlay it): reset the "
            "layer's transform or crop/resample the data"
        )


def layers_to_volume(layers) -> Volume:
    """Stack Image (or Labels) layers into a :class:`Volume`, one channel per 3D layer.

    A 4D layer contributes its first axis as channels, except a time-lapse layer
    (``metadata["ntc_axes"] == "T, Z, Y, X"``, as the readers make them): it contributes the
    frame the time slider shows. All layers must have the same (Z, Y, X) shape and the same
    scale (µm per voxel), which becomes the spacing.

    Raises
    ------
    InputError
        No layer, a layer that is not an Image or Labels layer, not 3D, translated (or
        otherwise transformed beyond its scale), or shapes / scales that differ.
    """
    if layers is None:
        raise InputError("volume: no image layer chosen")
    if not isinstance(layers, (list, tuple)):
        layers = [layers]
    if len(layers) == 0:
        raise InputError("volume: no image layer chosen")
    chans, names = [], []
    shape = spacing = None
    for lay in layers:
        kind = layer_kind(lay)
        if kind not in ("image", "labels"):
            raise InputError(f"volume: layer {lay.name!r} is {kind_phrase(lay)}; expected an Image or Labels layer")
        if getattr(lay, "rgb", False):
            raise InputError(f"volume: layer {lay.name!r} is an RGB image; expected a grey-value volume")
        data = lay.data
        if getattr(lay, "multiscale", False):
            data = data[0]
        if data.ndim not in (3, 4):
            raise InputError(
                f"volume: layer {lay.name!r} has {data.ndim} dimensions {tuple(data.shape)}; "
                "expected a 3D (Z, Y, X) volume"
            )
        _check_not_moved(lay)
        sp = _layer_spacing(lay)
        frame = None
        if data.ndim == 4 and (lay.metadata or {}).get(AXES_KEY) == TIME_AXES:
            frame = _displayed_frame(lay, data.shape[0])
            data = data[frame]
        zyx = tuple(data.shape[-3:])
        if shape is None:
            shape, spacing = zyx, sp
        elif zyx != shape:
            raise InputError(
                f"volume: layer {lay.name!r} has shape {zyx}, but {layers[0].name!r} has {shape}; "
                "channels of one volume must have the same (Z, Y, X) shape"
            )
        elif not np.allclose(sp, spacing, rtol=1e-6):
            raise InputError(
                f"volume: layer {lay.name!r} has scale {tuple(sp)}, but {layers[0].name!r} has "
                f"{tuple(spacing)}; channels of one volume must have the same voxel size"
            )
        if data.ndim == 4:
            for c in range(data.shape[0]):
                chans.append(data[c])
                names.append(f"{lay.name} {c}")
        else:
            chans.append(data)
            names.append(lay.name)
    if any(not isinstance(c, np.ndarray) for c in chans):
        import dask.array as da

        stacked = da.stack([da.asarray(c) for c in chans])
    else:
        stacked = np.stack([np.asarray(c) for c in chans])
    return Volume(stacked, spacing, channel_names=names)


# -- meshes ---------------------------------------------------------------------------------


def mesh_to_surface_tuple(
    mesh: Mesh,
    name: str | None = None,
    *,
    texture: np.ndarray | None = None,
    vertex_values: np.ndarray | None = None,
    colormap: str = "gray",
    contrast_limits=None,
    shading: str = "smooth",
    metadata: dict | None = None,
) -> tuple:
    """A Surface layer data tuple for ``mesh`` (vertices in µm, scale 1).

    Parameters
    ----------
    mesh : Mesh
    name : str, optional
    texture : (H, W) or (H, W, 3|4) array, optional
        An image of the UV plane (row 0 at v = 1, as a projection). The mesh needs a UV
        map; its vertices are then split at the seams so that each vertex has one UV.
    vertex_values : (V,) array, optional
        Per original vertex values shown with ``colormap`` (e.g. distortion, intensity).
    metadata : dict, optional
        Extra metadata; ``ntc_mesh`` (and ``ntc_new_to_old`` when split) are always set.

    Returns
    -------
    ((vertices, faces, values), kwargs, "surface")
    """
    meta = dict(metadata or {})
    meta[MESH_KEY] = mesh
    meta[NEW_TO_OLD_KEY] = None
    kw: dict = dict(name=name or (mesh.name or "surface"), shading=shading, colormap=colormap)
    verts, faces = mesh.vertices, mesh.faces
    n2o = None
    if texture is not None:
        if not mesh.has_uv:
            raise InputError(f"texture: mesh {mesh.name or ''!r} has no (complete) UV map to place a texture with")
        split, n2o, _ = split_seams(mesh)
        verts, faces = split.vertices, split.faces
        kw["texture"] = np.ascontiguousarray(texture, dtype=np.float32)
        kw["texcoords"] = np.ascontiguousarray(split.uv, dtype=np.float32)
        meta[NEW_TO_OLD_KEY] = n2o
    if vertex_values is None:
        values = np.ones(len(verts), np.float32)
        kw["contrast_limits"] = (0.0, 1.0)  # white under a texture: the texture shows unaltered
    else:
        vv = np.asarray(vertex_values, dtype=np.float32)
        if vv.shape[-1] != mesh.n_vertices:
            raise InputError(f"vertex_values: expected {mesh.n_vertices} values (one per vertex), got {vv.shape}")
        values = vv[..., n2o] if n2o is not None else vv
        kw["contrast_limits"] = contrast_limits if contrast_limits is not None else _finite_limits(values, 1, 99)
        values = np.nan_to_num(values, nan=kw["contrast_limits"][0])
    kw["metadata"] = meta
    return ((np.asarray(verts, np.float32), np.asarray(faces, np.int64), values), kw, "surface")


def _surface_world_vertices(layer) -> np.ndarray:
    verts = np.asarray(layer.data[0], dtype=np.float64)
    scale = np.asarray(layer.scale, dtype=float)[-3:]
    translate = np.asarray(layer.translate, dtype=float)[-3:]
    if not (np.allclose(scale, 1) and np.allclose(translate, 0)):
        verts = verts * scale + translate
    return verts


def surface_to_mesh(layer, require_uv: bool = False) -> Mesh:
    """The :class:`Mesh` of a Surface layer (UV map kept when the layer came from this plugin).

    ``metadata["ntc_mesh"]`` is used when its geometry matches the layer's vertices and faces
    (directly, or through the seam split of a textured layer); otherwise the layer's own
    vertices and faces make a plain mesh (with per-vertex UVs from ``texcoords`` if it has
    them). The layer's scale and translation are applied, so the mesh is in world µm.

    Raises
    ------
    InputError
        Not a Surface layer, or ``require_uv`` and the mesh has no complete UV map.
    """
    if layer is None:
        raise InputError("surface: no Surface layer chosen")
    kind = layer_kind(layer)
    if kind != "surface":
        raise InputError(f"surface: layer {layer.name!r} is {kind_phrase(layer)}; expected a Surface layer")
    verts = _surface_world_vertices(layer)
    faces = np.asarray(layer.data[1], dtype=np.int64)
    if verts.shape[1] != 3:
        raise InputError(f"surface: layer {layer.name!r} has {verts.shape[1]}D vertices; expected 3D (Z, Y, X)")
    meta = layer.metadata or {}
    mesh = meta.get(MESH_KEY)
    out = None
    if isinstance(mesh, Mesh):
        n2o = meta.get(NEW_TO_OLD_KEY)
        if n2o is None and verts.shape == mesh.vertices.shape and faces.shape == mesh.faces.shape:
            if np.array_equal(faces, mesh.faces) and np.allclose(verts, mesh.vertices, atol=1e-4):
                out = mesh
        elif n2o is not None and len(n2o) == len(verts) and faces.shape == mesh.faces.shape:
            n2o = np.asarray(n2o)
            if np.array_equal(n2o[faces], mesh.faces) and np.allclose(verts, mesh.vertices[n2o], atol=1e-4):
                out = mesh
    if out is None:
        tc = getattr(layer, "texcoords", None)
        if tc is not None and len(tc) == len(verts):
            out = Mesh(verts, faces, uv=np.asarray(tc, float), name=layer.name)
        else:
            out = Mesh(verts, faces, name=layer.name)
    if require_uv and not out.has_uv:
        why = "no UV map" if out.uv is None else "a partial UV map (faces without UV)"
        raise InputError(
            f"surface: layer {layer.name!r} has {why}; compute one with the UV map widget "
            "(or open an OBJ with UVs) before projecting"
        )
    return out


# -- projections ----------------------------------------------------------------------------


def projection_texture(projection: Projection, channels=None, layer: int = 0, colormaps=None) -> np.ndarray:
    """An RGB texture (H, W, 3) float32 in [0, 1] of one projection layer.

    One channel gives grey; several are blended additively with the channel colours
    (magenta, green, ...). Each channel is scaled between its 0.5 and 99.8 percentiles.
    Pixels outside the layout (NaN) take the value of the nearest pixel inside it: the GPU
    filters the texture, and black there would draw the UV seams as dark lines on the
    surface. Row 0 is v = 1, as napari's Surface texture expects.
    """
    c_all = projection.data.shape[0]
    if channels is None:
        channels = list(range(c_all))
    channels = [int(c) for c in np.atleast_1d(channels)]
    for c in channels:
        if not -c_all <= c < c_all:
            raise InputError(f"texture channel: {c} out of range for {c_all} channels")
    nl = projection.data.shape[1]
    if not -nl <= layer < nl:
        raise InputError(f"texture layer: {layer} out of range for {nl} layers")
    if colormaps is None:
        colormaps = ["gray"] if len(channels) == 1 else [CHANNEL_COLORMAPS[i % 6] for i in range(len(channels))]
    h, w = projection.shape
    rgb = np.zeros((h, w, 3), np.float32)
    for c, cm in zip(channels, colormaps):
        img = np.asarray(projection.data[c, layer], dtype=np.float32)
        lo, hi = _finite_limits(img)
        bad = ~np.isfinite(img)
        if bad.any() and not bad.all():
            img = _pad_outside(img, bad)
        # scaled in place: a 4096² texture should not make a handful of full-size temporaries
        g = np.subtract(img, np.float32(lo), dtype=np.float32)
        g *= np.float32(1.0 / (hi - lo))
        if bad.all():  # nothing to pad from: black (NaN would poison the sum)
            g[:] = 0.0
        np.clip(g, 0, 1, out=g)
        col = _CHANNEL_RGB.get(cm, (1.0, 1.0, 1.0))
        if len(channels) == 1 and col == (1.0, 1.0, 1.0):
            rgb[...] = g[..., None]  # grey: one pass, already in [0, 1]
            return rgb
        for k, weight in enumerate(col):
            if weight:
                rgb[..., k] += g if weight == 1.0 else np.float32(weight) * g
    return np.clip(rgb, 0, 1, out=rgb)


#: up to this many pixels the texture padding is exact (nearest filled pixel everywhere)
_EXACT_PAD_PIXELS = 1 << 21


def _dilate8(mask: np.ndarray) -> np.ndarray:
    """``mask`` grown by one pixel in the 8-neighbourhood (slices: much faster than ndimage)."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    grown = out.copy()
    out[:, 1:] |= grown[:, :-1]
    out[:, :-1] |= grown[:, 1:]
    return out


def _pad_outside(img: np.ndarray, bad: np.ndarray, ring: int = 2) -> np.ndarray:
    """``img`` with its empty pixels (``bad``) filled from the filled ones (texture padding).

    Up to :data:`_EXACT_PAD_PIXELS` each empty pixel copies its nearest filled one (a
    Euclidean distance transform). Above, where that transform takes seconds and gigabytes:
    the ``ring`` pixels around the layout (what the GPU's linear filter reads across a seam)
    copy a neighbour, one ring at a time (the first ring copies pixels of the layout), and
    the pixels farther out take the nearest filled pixel of a coarse grid (they are never
    drawn, only seen through filtering of far-away texels).
    """
    from scipy import ndimage

    if img.size <= _EXACT_PAD_PIXELS:
        idx = ndimage.distance_transform_edt(bad, return_distances=False, return_indices=True)
        return img[tuple(idx)]
    h, w = img.shape
    out = img.copy()
    filled = ~bad
    steps = [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)]
    ys, xs = np.nonzero(_dilate8(filled) & ~filled)  # the first ring: one full-size pass
    for r in range(ring):
        if r:  # the next ring: the empty neighbours of the last one (no full-size pass)
            cy = np.clip(ys[:, None] + np.array([s[0] for s in steps]), 0, h - 1).ravel()
            cx = np.clip(xs[:, None] + np.array([s[1] for s in steps]), 0, w - 1).ravel()
            keep = ~filled[cy, cx]
            flat = np.unique(cy[keep] * w + cx[keep])
            ys, xs = flat // w, flat % w
        if len(ys) == 0:
            break
        val = np.full(len(ys), np.nan, np.float32)
        todo = np.ones(len(ys), bool)
        for dy, dx in steps:
            ny, nx = np.clip(ys + dy, 0, h - 1), np.clip(xs + dx, 0, w - 1)
            ok = todo & filled[ny, nx]
            val[ok] = out[ny[ok], nx[ok]]
            todo &= ~ok
        out[ys, xs] = val
        filled[ys, xs] = True
    rest = ~filled
    if rest.any():
        f = int(np.ceil(max(h, w) / 1024))
        coarse = out[::f, ::f]
        cbad = ~filled[::f, ::f]
        if cbad.all():
            coarse = np.full(coarse.shape, np.nanmean(out[filled]), np.float32)
        elif cbad.any():
            idx = ndimage.distance_transform_edt(cbad, return_distances=False, return_indices=True)
            coarse = coarse[tuple(idx)]
        up = np.take(np.take(coarse, np.arange(h) // f, axis=0), np.arange(w) // f, axis=1)
        np.copyto(out, up, where=rest)
    return out


#: the placement of a projection is computed on at most this many rows and columns
_PLACEMENT_GRID = 512


def projection_placement(projection: Projection) -> tuple[float, float, float]:
    """Where the projection's (H, W) map goes in the viewer: ``(px, y0, x0)`` µm.

    ``px`` is the nominal pixel size (square root of the mean 3D area of a pixel), so that
    the flat map has about the size of the surface; the map is centred on the surface along
    Y and placed beside it along X (a tenth of its size apart), so that in 3D the surface and
    its map never overlap.
    """
    from ..io.projection import nominal_pixel_size

    h, w = projection.shape
    # above 512² pixels the placement is computed on every k-th row and column: a k × k block
    # of pixels has k² times a pixel's area (the full-size float64 cross products took seconds)
    k = max(1, int(np.ceil(max(h, w) / _PLACEMENT_GRID)))
    grid = projection.positions[:, ::k, ::k]
    pos = grid.reshape(3, -1)
    fin = np.all(np.isfinite(pos), axis=0)
    if not fin.any():
        return (1.0, 0.0, 0.0)
    lo, hi = pos[:, fin].min(axis=1), pos[:, fin].max(axis=1)
    block = nominal_pixel_size(grid)
    px = (block / k if block else None) or float((hi - lo).max() / max(h, w))
    gap = 0.1 * max(float((hi - lo).max()), w * px)
    y0 = float((lo[1] + hi[1]) / 2 - h * px / 2)
    x0 = float(hi[2] + gap)
    return (float(px), y0, x0)


def _layer_axis(offsets: np.ndarray) -> tuple[float, float]:
    """(scale, translate) of the layer axis: µm offsets when they are evenly spaced."""
    offs = np.asarray(offsets, float)
    if len(offs) > 1:
        d = np.diff(offs)
        if np.all(d > 0) and np.allclose(d, d[0], rtol=1e-6):
            return float(d[0]), float(offs[0])
        return 1.0, 0.0
    return 1.0, float(offs[0])


def _z_slab(projection: Projection, z_range=None) -> tuple[float, float]:
    """(scale, translate) of the map's single Z plane so that it spans ``z_range`` (µm), by
    default the surface's Z extent (from the positions)."""
    if z_range is None:
        z = projection.positions[0]
        fin = z[np.isfinite(z)]
        z_range = (float(fin.min()), float(fin.max())) if fin.size else (0.0, 1.0)
    z0, z1 = float(z_range[0]), float(z_range[1])
    if not z1 > z0:
        z1 = z0 + 1.0
    return z1 - z0, (z0 + z1) / 2


def volume_z_range(volume: Volume) -> tuple[float, float]:
    """The Z extent (µm) napari draws a volume over (voxel centres at ``i * spacing``)."""
    sz = float(volume.spacing[0])
    nz = int(volume.shape[1])
    return (-sz / 2, (nz - 1) * sz + sz / 2)


def projection_to_layer_tuples(projection: Projection, name: str = "projection", colormaps=None,
                               place: bool = True, z_range=None) -> list[tuple]:
    """Image layer data tuples of a projection.

    One (L, 1, H, W) layer per channel, named ``"<name> <channel>"``, with
    ``metadata["ntc_projection"]`` (the whole Projection) and ``metadata["ntc_channel"]``;
    then ``"<name> positions"`` and ``"<name> normals"`` (3, H, W), hidden. Row 0 is v = 1.

    The first axis is the layer (offset) axis, in µm when the offsets are evenly spaced; it
    is a world axis of its own (the volumes have none), so its slider moves through the
    offsets only. The second axis is one plane stretched over ``z_range`` (µm, default the
    surface's Z extent; :func:`project_step` passes the volume's): the map shows at every Z
    slider position in 2D.

    With ``place`` the map gets the scale and translation of :func:`projection_placement`:
    flat beside the surface in 3D, in µm; pixel (i, j) of the data is still pixel (i, j)
    of the projection (a Labels layer drawn on it needs the same ``scale[-2:]`` and
    ``translate[-2:]``). Without, pixels are 1 unit from the origin.
    """
    c = projection.data.shape[0]
    if colormaps is None:
        colormaps = ["gray"] if c == 1 else [CHANNEL_COLORMAPS[i % 6] for i in range(c)]
    px, y0, x0 = projection_placement(projection) if place else (1.0, 0.0, 0.0)
    ls, lt = _layer_axis(projection.offsets) if place else (1.0, 0.0)
    zs, zt = _z_slab(projection, z_range)
    out = []
    for i in range(c):
        data = projection.data[i][:, None]  # (L, 1, H, W), a view
        meta = {PROJECTION_KEY: projection, "ntc_channel": i, "ntc_offsets": projection.offsets.tolist(),
                AXES_KEY: "offset, Z (one plane), V, U"}
        out.append(
            (
                data,
                dict(
                    name=f"{name} {projection.channel_names[i]}",
                    colormap=colormaps[i],
                    blending="translucent_no_depth" if i == 0 else "additive",
                    contrast_limits=_finite_limits(data),
                    scale=(ls, zs, px, px),
                    translate=(lt, zt, y0, x0),
                    depiction="plane",
                    metadata=meta,
                ),
                "image",
            )
        )
    for what, arr in (("positions", projection.positions), ("normals", projection.normals)):
        out.append(
            (
                arr,
                dict(
                    name=f"{name} {what}",
                    visible=False,
                    colormap="viridis",
                    contrast_limits=_finite_limits(arr, 0, 100),
                    scale=(1.0, px, px),
                    translate=(0.0, y0, x0),
                    metadata={PROJECTION_KEY: projection, "ntc_field": what},
                ),
                "image",
            )
        )
    return out


def movie_to_layer_tuples(frames: list, name: str = "timelapse", z_range=None, key_frame: int = 0,
                          extra_metadata: dict | None = None) -> list[tuple]:
    """Image layer tuples of a time-lapse result: one (L, T, 1, H, W) layer per channel.

    ``frames`` holds one Projection per frame (None where a frame failed: NaN there). The
    layers carry every frame's Projection (``metadata["ntc_frames"]``) and the key frame's as
    ``metadata["ntc_projection"]``; :func:`layer_projection` gives the frame the time slider
    shows, so Measure, Distortion and Save take the result like a projection. The time axis
    is the movie volume's time axis (scale 1 frame), the offset axis is in front of it.
    """
    good = [p for p in frames if p is not None]
    if not good:
        raise InputError("time-lapse: no frame was projected")
    ref = frames[key_frame] if 0 <= key_frame < len(frames) and frames[key_frame] is not None else good[0]
    c, nl, h, w = ref.data.shape
    movie = np.full((c, nl, len(frames), 1, h, w), np.nan, dtype=np.float32)
    for t, p in enumerate(frames):
        if p is not None:
            movie[:, :, t, 0] = p.data
    px, y0, x0 = projection_placement(ref)
    ls, lt = _layer_axis(ref.offsets)
    zs, zt = _z_slab(ref, z_range)
    colormaps = ["gray"] if c == 1 else [CHANNEL_COLORMAPS[i % 6] for i in range(c)]
    out = []
    for i in range(c):
        meta = {PROJECTION_KEY: ref, FRAMES_KEY: list(frames), "ntc_channel": i,
                "ntc_offsets": ref.offsets.tolist(), AXES_KEY: "offset, T, Z (one plane), V, U"}
        meta.update(extra_metadata or {})
        out.append((movie[i], dict(name=f"{name} {ref.channel_names[i]}", colormap=colormaps[i],
                                   blending="translucent_no_depth" if i == 0 else "additive",
                                   contrast_limits=_finite_limits(movie[i]), scale=(ls, 1.0, zs, px, px),
                                   translate=(lt, 0.0, zt, y0, x0), depiction="plane", metadata=meta), "image"))
    return out


def layer_projection(layer) -> Projection:
    """The Projection an Image layer made by the project widget carries.

    Raises
    ------
    InputError
        Not an Image layer or no ``metadata["ntc_projection"]``.
    """
    if layer is None:
        raise InputError("projection: no projection layer chosen")
    kind = layer_kind(layer)
    if kind != "image":
        raise InputError(f"projection: layer {layer.name!r} is {kind_phrase(layer)}; expected a projection Image layer")
    proj = projection_or_none(layer)
    if proj is None:
        raise InputError(
            f"projection: layer {layer.name!r} is not a projection; choose a layer made by the Project or "
            "Time-lapse widget, or open a saved projection (.tif with its .json) with this plugin"
        )
    return proj


def projection_or_none(layer) -> Projection | None:
    """The Projection a layer shows (a time-lapse result: the frame the time slider shows), or None."""
    meta = getattr(layer, "metadata", None)
    if not isinstance(meta, dict):
        return None
    frames = meta.get(FRAMES_KEY)
    if frames:
        t = _displayed_frame(layer, len(frames), axis=1) if getattr(layer, "ndim", 0) == 5 else 0
        p = frames[t]
        if isinstance(p, Projection):
            return p
    proj = meta.get(PROJECTION_KEY)
    return proj if isinstance(proj, Projection) else None


# -- viewer ---------------------------------------------------------------------------------

_UPDATABLE = ("scale", "translate", "metadata", "colormap", "contrast_limits", "visible", "blending", "shading",
              "depiction")


def _refresh_blocked(layer):
    """napari's refresh blocker of ``layer`` (private API; a no-op where it is missing)."""
    import contextlib

    block = getattr(_unwrap(layer), "_block_refresh", None)
    return block() if callable(block) else contextlib.nullcontext()


def add_layer_tuples(viewer, tuples, replace: bool = True) -> list:
    """Add layer data tuples to ``viewer``; a layer of the same name and kind is updated in place.

    Updating (rather than adding "name [1]") keeps the user's display settings when a step is
    rerun with other parameters. Returns the layers, in the order of ``tuples``.
    """
    layers = []
    for data, kw, ltype in tuples:
        kw = dict(kw)
        name = kw.get("name")
        existing = viewer.layers[name] if (replace and name in viewer.layers) else None
        same_ndim = existing is not None and (ltype == "surface" or getattr(existing, "ndim", None) == np.ndim(data))
        if existing is not None and layer_kind(existing) == ltype and same_ndim:
            # one refresh (one slice, one thumbnail) at the end, not one per property set
            with _refresh_blocked(existing):
                if ltype == "surface":
                    # drop the old texture first: its texcoords may not fit the new vertices
                    existing.texture = None
                    existing.texcoords = None
                existing.data = data
                if ltype == "surface":
                    texcoords, texture = kw.pop("texcoords", None), kw.pop("texture", None)
                    if texcoords is not None and texture is not None:
                        existing.texcoords = texcoords
                        existing.texture = texture
                for k in _UPDATABLE:
                    if k in kw:
                        try:
                            setattr(existing, k, kw[k])
                        except (AttributeError, TypeError, ValueError):
                            pass
            existing.refresh()
            layers.append(existing)
        else:
            if existing is not None:
                viewer.layers.remove(existing)
            layers.append(getattr(viewer, f"add_{ltype}")(data, **kw))
    return layers
