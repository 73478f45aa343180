"""Cartographic projection: the UV→3D bake, multilayer volume sampling, vertex shading.

* :func:`uv_to_3d` rasterises the UV map: every pixel of an (H, W) grid of the unit square
  that falls inside a UV triangle gets the barycentric mix of the triangle's 3D positions
  and normals.
* :func:`project` samples every channel of a volume at those positions, shifted by a list of
  offsets (µm) along the unit normals: a (C, L, H, W) :class:`~.types.Projection`.
* :func:`project_vertices` samples the volume at the (offset) mesh vertices, for live vertex
  shading of a Surface layer; it needs no UV map.

Two UV grids (``grid=``):

``"center"`` (default)
    Pixel (i, j) samples u = (j + 0.5)/W, v = 1 - (i + 0.5)/H (pixel centres, row 0 at the
    top); NaN outside the layout; unit normals (the barycentric mix is renormalised).
``"btc"``
    blender-tissue-cartography's grid and bake: u = j/(W-1), v = 1 - i/(H-1) (both ends
    included); grid points outside every UV triangle but within 0.01 UV of the layout
    (squared distance <= 1e-4) take the value at the closest boundary point; the normals are
    the barycentric mix of the vertex normals, *not* renormalised. This reproduces btc's own
    bakes for UV maps inside the unit square without flipped triangles. btc's modulo-1 wrap of
    UVs outside the square and its fallback (``griddata``) interpolation are not copied.

Rules shared by both grids:

* Overlapping UV triangles (a non-injective map): the **lowest face index wins** at every
  pixel and a ``UserWarning`` gives the number of pixels covered more than once.
* Mirrored UV maps (every triangle flipped the same way) are legal and need no special case.
* Faces without UVs (``uv_faces == -1``) are skipped; a mesh without any UV is an error.
* UV coordinates outside the unit square give a warning; the parts of the layout outside the
  square are cut off (not wrapped).
"""

from __future__ import annotations

import numbers
import os
import threading
import warnings

import numpy as np

from . import _kernels as K
from .mesh import check_mesh as _check_mesh
from .errors import InputError
from .types import Mesh, Projection, Volume, as_volume

__all__ = ["uv_to_3d", "project", "project_vertices", "vertex_field_to_uv", "MAX_SIZE", "BTC_BAND_D2", "REDUCTIONS"]

#: Largest accepted side of a UV grid, pixels (a 16384² float64 bake is 12 GB).
MAX_SIZE = 16384
#: btc's boundary band: squared UV distance within which outside grid points are filled.
BTC_BAND_D2 = 1e-4

_GRIDS = ("center", "btc")
#: ``project(reduce=...)``: ways to collapse the offset layers into one (onion aggregation).
REDUCTIONS = ("max", "mean", "sum", "best_focus")

# the kernels share one thread pool (_clib.pool): one bake or sampling at a time keeps each on
# all threads and bounds the peak memory when napari workers and scripts project at once
_KERNEL_LOCK = threading.RLock()


# -- argument checks -----------------------------------------------------------------------


def _check_grid(grid) -> str:
    if grid not in _GRIDS:
        raise InputError(f"grid: expected 'center' or 'btc', got {grid!r}")
    return grid


def _is_int(x) -> bool:
    return isinstance(x, numbers.Integral) and not isinstance(x, (bool, np.bool_))


def _check_size(size, grid: str) -> tuple[int, int]:
    """(H, W) from an int N or a pair; 1..MAX_SIZE (2.. for the btc grid)."""
    if _is_int(size):
        hw = (int(size), int(size))
    elif isinstance(size, (tuple, list, np.ndarray)) and len(size) == 2 and all(_is_int(s) for s in size):
        hw = (int(size[0]), int(size[1]))
    else:
        raise InputError(f"size: expected an integer N (N×N pixels) or a pair of integers (H, W), got {size!r}")
    lo = 2 if grid == "btc" else 1
    for s in hw:
        if s < lo or s > MAX_SIZE:
            raise InputError(
                f"size: each side must be an integer in [{lo}, {MAX_SIZE}] pixels for grid={grid!r}, got {hw}"
            )
    return hw


def _check_offsets(offsets) -> np.ndarray:
    try:
        o = np.asarray(offsets, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"offsets: expected a sequence of numbers (µm along the normal), got {offsets!r}") from None
    if o.ndim > 1:
        raise InputError(f"offsets: expected a flat sequence of numbers (µm), got an array of shape {o.shape}")
    o = o.reshape(-1)
    if o.size == 0:
        raise InputError("offsets: expected at least one offset (µm along the normal), got none")
    if not np.all(np.isfinite(o)):
        raise InputError(f"offsets: every offset must be a finite number of µm, got {o.tolist()}")
    return o


def _check_order(order) -> int:
    if order not in (0, 1) or isinstance(order, bool):
        raise InputError(f"order: expected 0 (nearest) or 1 (trilinear), got {order!r}")
    return int(order)


def _channel_indices(vol: Volume, channels) -> list[int]:
    if channels is None:
        return list(range(vol.n_channels))
    if isinstance(channels, (str, numbers.Integral)):
        channels = [channels]
    out = []
    for c in channels:
        if isinstance(c, str):
            if c not in vol.channel_names:
                raise InputError(f"channels: {c!r} is not one of {vol.channel_names}")
            out.append(vol.channel_names.index(c))
        elif _is_int(c) and -vol.n_channels <= c < vol.n_channels:
            out.append(int(c) % vol.n_channels)
        else:
            raise InputError(f"channels: {c!r} is not a channel index in [0, {vol.n_channels}) or a channel name")
    if not out:
        raise InputError("channels: expected at least one channel")
    return out


def _as_sampling_array(a) -> np.ndarray:
    """One channel as a C-contiguous native-endian real array the kernel can read."""
    arr = np.asarray(a)
    if arr.dtype == bool:
        arr = arr.view(np.uint8)
    if not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise InputError(f"volume: expected real-valued intensities, got dtype {arr.dtype}")
    if arr.dtype == np.float16 or arr.dtype.itemsize > 8:
        arr = arr.astype(np.float32 if arr.dtype == np.float16 else np.float64)
    if not arr.dtype.isnative:
        arr = arr.astype(arr.dtype.newbyteorder("="))
    return np.ascontiguousarray(arr)


# -- the bake ------------------------------------------------------------------------------


def _physical_memory() -> int | None:
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _check_memory(nbytes: int, what: str, name: str = "size") -> None:
    """Refuse a request larger than the memory left (the smaller of the machine's available
    memory and this process's address-space limit): with memory overcommit the allocation would
    succeed and the process be killed later, instead of a clear error now."""
    from ._validate import check_alloc

    total = _physical_memory()
    if total is not None and nbytes > total:
        raise InputError(
            f"{name}: {what} needs about {nbytes / 2**30:.1f} GiB, more than this machine's "
            f"{total / 2**30:.1f} GiB of memory; use a smaller size"
        )
    check_alloc(nbytes, name, what, "use a smaller size or fewer offsets / channels")


def _check_surface(mesh: Mesh) -> Mesh:
    """Refuse a mesh without area: its normals are undefined, so every offset layer would be
    the same surface (a silent wrong result)."""
    from ._geometry import face_areas

    if not np.any(face_areas(mesh.vertices, mesh.faces) > 0):
        raise InputError(
            f"mesh: every one of its {mesh.n_faces} face(s) is degenerate (zero area), so its normals "
            "are undefined; check the vertices"
        )
    return mesh


def _uv_corners(mesh: Mesh):
    """(F, 3, 2) corner UVs and the (F,) mask of faces that have UVs."""
    if mesh.uv is None or mesh.uv_faces is None:
        raise InputError(
            "mesh: has no UV map (uv is None); compute one (napari_tissue_cartography.uv) "
            "or read an OBJ with texture coordinates (vt)"
        )
    ok = np.all(mesh.uv_faces >= 0, axis=1)
    if not ok.any():
        raise InputError("mesh: no face has UV coordinates (uv_faces is -1 everywhere)")
    corner_uv = mesh.uv[np.where(ok[:, None], mesh.uv_faces, 0)]
    used = corner_uv[ok]
    outside = (used < 0) | (used > 1)
    if outside.any():
        warnings.warn(
            f"mesh: {int(np.any(outside, axis=-1).sum())} UV corners lie outside the unit square "
            f"(u in [{used[..., 0].min():.3g}, {used[..., 0].max():.3g}], v in "
            f"[{used[..., 1].min():.3g}, {used[..., 1].max():.3g}]); the parts of the layout outside "
            "[0, 1]² are cut off (not wrapped modulo 1 as btc does)",
            UserWarning,
            stacklevel=4,  # the caller of uv_to_3d / project
        )
    return np.ascontiguousarray(corner_uv, dtype=np.float64), ok


def _boundary_edges(mesh: Mesh, ok: np.ndarray, corner_uv: np.ndarray, corner_values: np.ndarray):
    """UV-layout boundary edges (used by one face only) as (E, 2, 2) UVs and (E, 2, K) values."""
    faces_idx = np.flatnonzero(ok)
    uvf = mesh.uv_faces[faces_idx]
    ka = np.array([0, 1, 2])
    kb = np.array([1, 2, 0])
    a = uvf[:, ka].ravel()
    b = uvf[:, kb].ravel()
    key = np.minimum(a, b) * np.int64(len(mesh.uv)) + np.maximum(a, b)
    _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    once = cnt[inv] == 1
    f = np.repeat(faces_idx, 3)[once]
    ca = np.tile(ka, len(faces_idx))[once]
    cb = np.tile(kb, len(faces_idx))[once]
    edge_uv = np.stack([corner_uv[f, ca], corner_uv[f, cb]], axis=1)
    edge_values = np.stack([corner_values[f, ca], corner_values[f, cb]], axis=1)
    return np.ascontiguousarray(edge_uv), np.ascontiguousarray(edge_values)


def _bake(mesh: Mesh, h: int, w: int, grid: str, dtype, dilate: int = 0):
    """(6, H, W) positions (0:3) and normals (3:6) of ``dtype``, NaN outside, plus bake info."""
    _check_memory(h * w * (6 * np.dtype(dtype).itemsize + 4 + (8 if grid == "btc" else 0)), f"a {h}×{w} bake")
    corner_uv, ok = _uv_corners(mesh)
    faces = mesh.faces
    corner_values = np.concatenate([mesh.vertices[faces], mesh.normals[faces]], axis=2)  # (F, 3, 6)
    au, bu, av, bv = K.grid_affine(h, w, grid)
    out = np.empty((6, h, w), dtype=dtype)  # the kernel initialises it (in parallel)
    face_id = np.empty((h, w), dtype=np.int32)
    with _KERNEL_LOCK:
        n_overlap = K.rasterize_kernel(
            corner_uv, corner_values, ok, au, bu, av, bv, out, face_id, 3 if grid == "center" else -1
        )
        n_band = 0
        if grid == "btc":
            edge_uv, edge_values = _boundary_edges(mesh, ok, corner_uv, corner_values)
            best = np.full((h, w), np.inf)
            n_band = K.boundary_band_kernel(edge_uv, edge_values, au, bu, av, bv, BTC_BAND_D2, out, face_id, best)
            del best
    if n_overlap:
        warnings.warn(
            f"mesh: the UV map overlaps itself ({n_overlap} pixels lie inside more than one UV "
            "triangle, e.g. flipped or stacked triangles); at each such pixel the face with the "
            "lowest index wins",
            UserWarning,
            stacklevel=3,
        )
    n_dilated = 0
    if dilate:
        n_dilated = _dilate(out, int(dilate))
    n_inside = int(np.count_nonzero(face_id >= 0))
    info = {
        "n_layout_pixels": n_inside + int(n_band),
        "n_overlap_pixels": int(n_overlap),
        "n_band_pixels": int(n_band),
        "n_dilated_pixels": int(n_dilated),
    }
    if n_band or n_dilated:
        # pixels outside every UV triangle (btc's band, dilation) carry copies of boundary
        # values: measure.angle_distortion reports them NaN, also without the mesh
        from ._grid import mask_to_runs

        info["outside_triangles_runs"] = mask_to_runs(np.isfinite(out[0]) & (face_id < 0))
    if info["n_layout_pixels"] == 0:
        warnings.warn(
            f"mesh: the UV layout covers no pixel of the {h}×{w} grid (all-NaN result); "
            "are the UVs inside the unit square, and the grid fine enough?",
            UserWarning,
            stacklevel=3,
        )
    return out, info


def _dilate(out: np.ndarray, radius: int) -> int:
    """Fill NaN pixels within ``radius`` pixels of the layout with their nearest layout pixel."""
    from scipy.ndimage import distance_transform_edt

    outside = np.isnan(out[0])
    if not outside.any() or outside.all():
        return 0
    dist, idx = distance_transform_edt(outside, return_indices=True)
    fill = outside & (dist <= radius)
    src_i = idx[0][fill]
    src_j = idx[1][fill]
    out[:, fill] = out[:, src_i, src_j]
    return int(fill.sum())


def _check_dilate(dilate) -> int:
    if not _is_int(dilate) or dilate < 0 or dilate > MAX_SIZE:
        raise InputError(f"dilate: expected a non-negative integer number of pixels, got {dilate!r}")
    return int(dilate)


def uv_to_3d(mesh: Mesh, size, grid: str = "center", dilate: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Bake a mesh's UV map into images of 3D positions and normals.

    Parameters
    ----------
    mesh : Mesh
        Mesh with a UV map (faces with ``uv_faces == -1`` are skipped).
    size : int or (int, int)
        N (an N×N grid) or (H, W), pixels, 1..16384 (2.. for ``grid="btc"``).
    grid : {"center", "btc"}
        UV grid convention (see the module docstring): pixel centres with unit normals, or
        btc's grid, boundary band and un-normalised normals.
    dilate : int, default 0
        Extend the layout by this many pixels (Euclidean), each new pixel copying its nearest
        layout pixel, to hide seams when the result is used as a texture. Off by default: a
        dilated pixel is no longer the image of its own UV point.

    Returns
    -------
    positions : (3, H, W) float64
        µm, axis 0 is (Z, Y, X) (the mesh's coordinate order); NaN outside the layout.
    normals : (3, H, W) float64
        Unit normals (``"center"``) or btc's barycentric mix (``"btc"``); NaN outside.

    Warns
    -----
    UserWarning
        Overlapping UV triangles (lowest face index wins), UVs outside the unit square, a
        layout that covers no pixel.
    """
    mesh = _check_surface(_check_mesh(mesh))
    grid = _check_grid(grid)
    h, w = _check_size(size, grid)
    out, _ = _bake(mesh, h, w, grid, np.float64, _check_dilate(dilate))
    return out[:3], out[3:]


# -- sampling ------------------------------------------------------------------------------


def project(
    volume,
    mesh: Mesh,
    size,
    offsets=(0.0,),
    grid: str = "center",
    *,
    spacing=None,
    channels=None,
    order: int = 1,
    dilate: int = 0,
    reduce: str | None = None,
    focus_window: int = 5,
    focus_channel=None,
) -> Projection:
    """Multilayer cartographic projection of every channel of a volume onto a UV grid.

    Each pixel of the UV grid is baked to its surface point ``p`` and normal (see
    :func:`uv_to_3d`); layer ``l`` samples the volume at ``(p + offsets[l] * n̂) / spacing``
    (voxel index, n̂ the unit normal) by trilinear interpolation, NaN outside the volume
    (outside ``[0, n-1]`` along any axis). Inside it equals
    ``scipy.ndimage.map_coordinates(order=1)``. The result's resolution is the grid's, not
    the mesh's.

    Parameters
    ----------
    volume : Volume or array_like
        (C, Z, Y, X) or (Z, Y, X) intensities (numpy or dask; dask channels are loaded one at a
        time). A plain array takes ``spacing=``.
    mesh : Mesh
        µm (Z, Y, X), with a UV map.
    size : int or (int, int)
        N or (H, W) pixels.
    offsets : sequence of float, default (0.0,)
        µm along the unit normal, one layer each (positive: along the mesh normals, outward
        for meshes made by this package).
    grid : {"center", "btc"}
        UV grid convention, see :func:`uv_to_3d`.
    spacing : (3,) float, optional
        µm per voxel (Z, Y, X); overrides the volume's own.
    channels : int, str or sequence, optional
        Channels to project (indices or names); default all.
    order : {1, 0}
        1 trilinear, 0 nearest voxel.
    dilate : int, default 0
        Dilation of the layout in pixels, see :func:`uv_to_3d`.
    reduce : {None, "max", "mean", "sum", "best_focus"}
        Collapse the layers into one (onion aggregation over a shell, as ImSAnE's integral
        and maximum projections): the maximum, mean or sum over the offsets (NaN samples,
        outside the volume, are left out; NaN where every layer is NaN), or ``"best_focus"``:
        per pixel the layer of highest local contrast (variance in a ``focus_window`` square
        of the layer image). None (default) keeps every layer.
    focus_window : int, default 5
        Side of the square window (pixels) of the local variance for ``"best_focus"``.
    focus_channel : int or str, optional
        For ``"best_focus"``: choose the layer by this channel for every channel (one focus
        map); default each channel its own.

    Returns
    -------
    Projection
        ``data`` (C, L, H, W) float32, ``positions`` / ``normals`` (3, H, W) float32, the
        offsets, grid, spacing and channel names; ``metadata`` holds ``mesh_hash``, ``size``
        (H, W), ``grid``, ``order``, ``volume_shape`` and counts of layout / overlap / band
        pixels. With ``reduce``: L = 1, the geometry (positions, normals: the surface
        itself) unchanged, ``offsets`` the mean of the offsets, ``metadata["reduce"]`` and
        ``metadata["layer_offsets_um"]`` (the offsets reduced over); for ``"best_focus"``
        ``metadata["best_focus_layer"]`` (C, H, W) int16, the chosen layer index (-1 where
        every layer is NaN; ``layer_offsets_um[k]`` is its offset).

    Warns
    -----
    UserWarning
        Mesh and volume do not overlap (every sample is NaN), plus the warnings of
        :func:`uv_to_3d`.
    """
    vol = as_volume(volume, spacing)
    mesh = _check_surface(_check_mesh(mesh))
    grid = _check_grid(grid)
    h, w = _check_size(size, grid)
    offs = _check_offsets(offsets)
    order = _check_order(order)
    chans = _channel_indices(vol, channels)
    dil = _check_dilate(dilate)
    if reduce is not None and reduce not in REDUCTIONS:
        raise InputError(f"reduce: expected None or one of {REDUCTIONS}, got {reduce!r}")
    if reduce == "best_focus":
        if not _is_int(focus_window) or not 1 <= focus_window <= 255:
            raise InputError(f"focus_window: expected an integer number of pixels in [1, 255], got {focus_window!r}")
        focus_k = None
        if focus_channel is not None:
            fc = _channel_indices(vol, focus_channel)[0]
            if fc not in chans:
                raise InputError(f"focus_channel: {focus_channel!r} is not among the projected channels")
            focus_k = chans.index(fc)

    _check_memory(h * w * (4 * len(chans) * len(offs) + 36), f"a {len(chans)}×{len(offs)}×{h}×{w} projection", "size, offsets")
    # float32 bake: half the memory of float64, and float32 is what a Projection stores
    baked, info = _bake(mesh, h, w, grid, np.float32, dil)
    positions, normals = baked[:3], baked[3:]
    data = np.empty((len(chans), len(offs), h, w), dtype=np.float32)
    sp = np.ascontiguousarray(vol.spacing, dtype=np.float64)
    for k, c in enumerate(chans):
        arr = _as_sampling_array(vol.data[c])  # loads one channel of a dask array
        with _KERNEL_LOCK:
            K.sample_kernel(arr, positions, normals, offs, sp, order, data[k])
        del arr
    if info["n_layout_pixels"] and not _any_finite(data):
        warnings.warn(_no_overlap_message(mesh, vol, offs), UserWarning, stacklevel=2)
    extra = {}
    if reduce is not None:
        data, extra = _reduce_layers(data, reduce, focus_window if reduce == "best_focus" else 0,
                                     focus_k if reduce == "best_focus" else None)
        extra = {"reduce": reduce, "layer_offsets_um": offs.tolist(), **extra}
        offs = np.array([float(offs.mean())])
    from .mesh import mesh_hash

    meta = {
        "mesh_hash": mesh_hash(mesh),
        "size": [h, w],
        "grid": grid,
        "order": order,
        "volume_shape": [int(s) for s in vol.shape],
        "dilate": dil,
        **info,
        **extra,
    }
    return Projection(
        data=data,
        positions=positions,
        normals=normals,
        offsets=offs,
        grid=grid,
        spacing=vol.spacing.copy(),
        channel_names=[vol.channel_names[c] for c in chans],
        metadata=meta,
    )


def _reduce_layers(data: np.ndarray, how: str, window: int, focus_k):
    """(C, L, H, W) → (C, 1, H, W), NaN samples left out; plus metadata (the focus map)."""
    if how == "max":
        return np.fmax.reduce(data, axis=1)[:, None], {}  # fmax: NaN only where all are NaN
    finite = np.isfinite(data)
    n = finite.sum(axis=1, dtype=np.int32)
    if how in ("mean", "sum"):
        s = np.where(finite, data, 0).sum(axis=1, dtype=np.float64)
        if how == "mean":
            s = s / np.maximum(n, 1)
        return np.where(n > 0, s, np.nan).astype(np.float32)[:, None], {}
    # best focus: local variance of each layer image, NaN pixels left out of the window
    from scipy.ndimage import uniform_filter

    w = finite.astype(np.float32)
    x = np.where(finite, data, 0).astype(np.float64)
    size = (1, 1, window, window)
    cnt = uniform_filter(w, size, mode="constant")
    with np.errstate(invalid="ignore", divide="ignore"):
        m1 = uniform_filter(x, size, mode="constant") / cnt
        m2 = uniform_filter(x * x, size, mode="constant") / cnt
        var = np.where(finite, m2 - m1 * m1, -np.inf)
    if focus_k is not None:
        var = np.broadcast_to(var[focus_k : focus_k + 1], var.shape)
    layer = np.argmax(var, axis=1)  # (C, H, W)
    out = np.take_along_axis(data, layer[:, None], axis=1)
    layer = np.where(np.isfinite(out[:, 0]), layer, -1).astype(np.int16)
    return out.astype(np.float32), {"best_focus_layer": layer}


def _any_finite(a: np.ndarray) -> bool:
    # chunked so that no (C, L, H, W) bool temporary is made
    flat = a.reshape(-1)
    step = 1 << 22
    return any(np.isfinite(flat[s : s + step]).any() for s in range(0, flat.size, step))


def _no_overlap_message(mesh: Mesh, vol: Volume, offs: np.ndarray) -> str:
    lo = mesh.vertices.min(0)
    hi = mesh.vertices.max(0)
    return (
        "mesh and volume do not overlap: every sample is outside the volume (all-NaN result). "
        f"Mesh spans {np.round(lo, 2).tolist()}..{np.round(hi, 2).tolist()} µm (Z, Y, X), offsets "
        f"{offs.min():g}..{offs.max():g} µm; the volume spans 0..{np.round(vol.extent, 2).tolist()} µm "
        f"(spacing {vol.spacing.tolist()}). Are the mesh vertices in µm and in (Z, Y, X) order, and "
        "is the spacing right?"
    )


def project_vertices(
    volume, mesh: Mesh, offsets=(0.0,), *, spacing=None, channels=None, order: int = 1
) -> np.ndarray:
    """Intensity at each mesh vertex shifted along its unit normal: vertex shading.

    No UV map needed. Sampling as in :func:`project`: trilinear at
    ``(vertex + offset * n̂) / spacing``, NaN outside the volume. About a millisecond per 10k
    vertices and layer once compiled, so it can refresh a napari Surface layer live.

    Parameters
    ----------
    volume : Volume or array_like
        (C, Z, Y, X) or (Z, Y, X); a plain array takes ``spacing=``.
    mesh : Mesh
        µm (Z, Y, X); ``mesh.normals`` give the directions.
    offsets : sequence of float
        µm along the normal.
    spacing, channels, order
        As in :func:`project`.

    Returns
    -------
    (C, L, V) float32
        Per channel, layer and vertex.
    """
    vol = as_volume(volume, spacing)
    mesh = _check_mesh(mesh)
    offs = _check_offsets(offsets)
    order = _check_order(order)
    chans = _channel_indices(vol, channels)
    nv = mesh.n_vertices
    _check_memory(4 * nv * len(chans) * len(offs), f"{len(chans)}×{len(offs)} values per vertex", "offsets")
    # (3, V, 1): the kernels run in parallel over the first image axis
    pos = np.ascontiguousarray(mesh.vertices.T).reshape(3, nv, 1)
    nrm = np.ascontiguousarray(mesh.normals.T).reshape(3, nv, 1)
    out = np.empty((len(chans), len(offs), nv, 1), dtype=np.float32)
    sp = np.ascontiguousarray(vol.spacing, dtype=np.float64)
    for k, c in enumerate(chans):
        arr = _as_sampling_array(vol.data[c])
        with _KERNEL_LOCK:
            K.sample_kernel(arr, pos, nrm, offs, sp, order, out[k])
    if nv and not np.isfinite(out).any():
        warnings.warn(_no_overlap_message(mesh, vol, offs), UserWarning, stacklevel=2)
    return out[:, :, :, 0]


def vertex_field_to_uv(mesh: Mesh, values, size, grid: str = "center") -> np.ndarray:
    """A per-vertex field (curvature, thickness, labels, ...) as an image on the UV grid.

    Every pixel inside a UV triangle gets the barycentric mix of the field at the triangle's
    three vertices, on the same grid as :func:`project` and :func:`uv_to_3d` (so the image
    lies over a projection of the same mesh and size pixel for pixel).

    Parameters
    ----------
    mesh : Mesh
        With a UV map.
    values : (V,) or (V, k) array_like of float
        One value (or k) per mesh vertex (not per UV vertex). NaN values give NaN pixels.
    size : int or (int, int)
        N or (H, W) pixels.
    grid : {"center", "btc"}
        UV grid convention, see :func:`uv_to_3d`.

    Returns
    -------
    (H, W) or (k, H, W) float64
        NaN outside the layout.
    """
    mesh = _check_mesh(mesh)
    grid = _check_grid(grid)
    h, w = _check_size(size, grid)
    try:
        vals = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"values: expected numbers, one (or k) per vertex, got {type(values).__name__}") from None
    if vals.ndim not in (1, 2) or vals.shape[0] != mesh.n_vertices:
        raise InputError(
            f"values: expected shape ({mesh.n_vertices},) or ({mesh.n_vertices}, k), one row per mesh vertex, "
            f"got {vals.shape}"
        )
    flat = vals.ndim == 1
    vals = vals.reshape(mesh.n_vertices, -1)
    k = vals.shape[1]
    if k == 0:
        raise InputError("values: expected at least one value per vertex, got shape (V, 0)")
    _check_memory(h * w * (8 * k + 4 + (8 if grid == "btc" else 0)), f"a {k}×{h}×{w} field image")
    corner_uv, ok = _uv_corners(mesh)
    corner_values = np.ascontiguousarray(vals[mesh.faces])  # (F, 3, k)
    au, bu, av, bv = K.grid_affine(h, w, grid)
    out = np.empty((k, h, w), dtype=np.float64)
    face_id = np.empty((h, w), dtype=np.int32)
    with _KERNEL_LOCK:
        K.rasterize_kernel(corner_uv, corner_values, ok, au, bu, av, bv, out, face_id, -1)
        if grid == "btc":
            edge_uv, edge_values = _boundary_edges(mesh, ok, corner_uv, corner_values)
            best = np.full((h, w), np.inf)
            K.boundary_band_kernel(edge_uv, edge_values, au, bu, av, bv, BTC_BAND_D2, out, face_id, best)
    return out[0] if flat else out
