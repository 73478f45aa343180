"""Marching cubes with outward faces in µm (see the package docstring for "outward")."""

from __future__ import annotations

import warnings

import numpy as np

from .._validate import as_int, as_origin, as_real, channel_array, check_finite
from ..errors import InputError
from ..mesh import largest_component as _largest_component
from ..mesh import remove_unreferenced_vertices
from ..segmentation import _check_sigma, smooth
from ..types import Mesh


def _inside_bbox(data, level, dark, zmin, zmax):
    """Per axis, the first and last index of a voxel inside the object.

    From the per-slice extremes (already known) and one max (min, for a dark object)
    projection along Z: one more vectorised pass over the data.
    """
    if dark:
        # marching cubes splits values at "> level": voxels equal to the level belong to the
        # dark side, so they count as inside a dark object
        pz = zmin <= level
        pyx = data.min(axis=0) <= level
    else:
        pz = zmax > level
        pyx = data.max(axis=0) > level
    profs = (pz, pyx.any(axis=1), pyx.any(axis=0))
    b0 = [int(np.argmax(p)) for p in profs]
    b1 = [int(len(p) - 1 - np.argmax(p[::-1])) for p in profs]
    return b0, b1


def _merge_corner_vertices(verts: np.ndarray, faces: np.ndarray):
    """scikit-image's degenerate-face removal, for the only case it arises in.

    Vertices of different cube edges coincide only at a shared grid corner (a voxel exactly
    at the level), so only vertices with three integral coordinates can be duplicates.
    """
    integral = verts == np.rint(verts)
    # every vertex lies on a grid edge (two integral coordinates): a quick count first
    if np.count_nonzero(integral) <= 2 * len(verts):
        return verts, faces
    corner = integral.all(axis=1)
    ci = np.flatnonzero(corner)
    _, first, inv = np.unique(verts[ci], axis=0, return_index=True, return_inverse=True)
    remap = np.arange(len(verts))
    remap[ci] = ci[first[inv.ravel()]]
    f = remap[faces]
    good = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    return verts, f[good]


def _default_level(data, lo, hi, is_bool):
    if is_bool:
        return 0.5
    if data.dtype.kind == "f" and lo >= 0.0 and hi <= 1.0:
        return 0.5  # a probability map
    return 0.5 * (lo + hi)


def _border_majority_dark(data, level) -> bool:
    """True when most border voxels are above the level (so the object is dark)."""
    above = below = 0
    for ax in range(3):
        for idx in (0, -1):
            s = np.take(data, idx, axis=ax)
            above += int(np.count_nonzero(s > level))
            below += int(np.count_nonzero(s < level))
    return above > below


def marching_cubes(
    volume_or_array,
    level=None,
    spacing=None,
    channel=0,
    *,
    origin=(0.0, 0.0, 0.0),
    inside="auto",
    step_size: int = 1,
    pad: bool = True,
    smooth_sigma=None,
    mask=None,
    allow_degenerate: bool = False,
    largest_component: bool = False,
    open_at_border: bool = False,
) -> Mesh:
    """Iso-surface of a segmentation or probability map, outward normals, µm coordinates.

    Parameters
    ----------
    volume_or_array : Volume or (Z, Y, X) / (C, Z, Y, X) array
        Scalar field: a bool mask, a probability map, an intensity, a signed distance.
    level : float, optional
        Iso-value. Default: 0.5 for bool masks and for float data within [0, 1] (probability
        maps), else the midpoint of the data range. Must lie strictly inside the data range.
    spacing : (3,) float, optional
        µm per voxel (Z, Y, X); overrides the Volume's. Default 1.
    channel : int or str
        Channel of a multichannel volume.
    origin : (3,) float
        µm position of voxel 0, e.g. the ``origin_um`` of :func:`~.segmentation.downsample`:
        ``vertex = index * spacing + origin``.
    inside : {"auto", "bright", "dark"}
        Which side of the level is the object (see the module docstring). Under "auto", bool
        masks and float data within [0, 1] are bright inside; other data are decided by the
        border voxels (most of them are outside).
    step_size : int
        Voxel step of scikit-image's marching cubes (coarser, faster).
    pad : bool
        Close the surface where the object touches the volume border: the data is extended
        by one voxel of its outside value (the minimum for a bright object) before marching,
        and coordinates are shifted back. The closing cap lies between the border voxel
        centres and one voxel beyond them (where the interpolation crosses the level).
    smooth_sigma : float or (3,) float, optional
        Gaussian smoothing before marching, µm (converted per axis).
    mask : (Z, Y, X) bool, optional
        March only where True (scikit-image's ``mask``).
    allow_degenerate : bool
        Keep zero-area triangles (scikit-image's option); off by default.
    largest_component : bool
        Keep only the largest connected component.
    open_at_border : bool
        Leave the surface open where the volume ends, for an object cut by the field of view:
        no lid, and no vertex on the volume's border planes (index 0 or n - 1 along any
        axis). Marches without padding (``pad`` is ignored) and drops the faces that touch a
        border plane (one cube's ring at the cut, at most one voxel of the surface).

    Returns
    -------
    Mesh
        Vertices (V, 3) µm, faces counter-clockwise seen from outside (signed volume > 0 for a
        closed surface).

    Raises
    ------
    InputError
        2D input, NaN values, a constant (empty or full) volume, a level outside the range, a
        ``step_size`` that is not a positive integer smaller than every side of the volume.
    """
    data, sp_ = channel_array(volume_or_array, channel, spacing)
    org = as_origin(origin)
    is_bool = data.dtype == bool
    if is_bool:
        data = data.view(np.uint8)
    elif data.dtype.kind not in "uif":
        raise InputError(f"volume: expected a numeric or bool array, got dtype {data.dtype}")
    if smooth_sigma is not None:
        # checked here so that the message names this function's parameter (negative, NaN,
        # a kernel larger than the volume)
        sig = _check_sigma(smooth_sigma, data.shape, sp_, "smooth_sigma")
        if np.any(sig > 0):
            check_finite(data)
            data = smooth(data, sig, sp_)
    # per-slice extremes: the range now, the object's Z extent below (fewer passes)
    flat = data.reshape(data.shape[0], -1)
    zmin, zmax = flat.min(axis=1), flat.max(axis=1)
    lo, hi = float(zmin.min()), float(zmax.max())
    if not (np.isfinite(lo) and np.isfinite(hi)):
        check_finite(data)  # NaN propagates through min/max; this names the first bad voxel
    if lo == hi:
        if is_bool:
            what = "empty (no True voxel)" if lo == 0 else "full (every voxel True)"
            raise InputError(f"mask: the mask is {what}; there is no surface to mesh")
        raise InputError(f"volume: the data is constant ({lo}) everywhere; there is no surface to mesh")
    if level is None:
        level = _default_level(data, lo, hi, is_bool)
    level = as_real(level, "level", "a number (the iso-value) or None")
    if not lo < level < hi:
        raise InputError(f"level: {level} is outside the data range ({lo}, {hi}); pick a value strictly inside it")
    if inside == "auto":
        # masks and probability maps mark the object by high values; for other data the
        # side of the level holding most border voxels is the outside
        prob_like = data.dtype.kind == "f" and lo >= 0.0 and hi <= 1.0
        dark = False if (is_bool or prob_like) else _border_majority_dark(data, level)
    elif inside in ("bright", "dark"):
        dark = inside == "dark"
        if is_bool and dark:
            warnings.warn("marching_cubes: inside='dark' on a bool mask meshes the False region", stacklevel=2)
    else:
        raise InputError(f"inside: expected 'auto', 'bright' or 'dark', got {inside!r}")
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != data.shape:
            raise InputError(f"mask: shape {mask.shape} differs from the volume's {data.shape}")
        if not mask.any():
            raise InputError("mask: no True voxel; marching cubes would march nowhere (pass mask=None to march everywhere)")
    step_size = as_int(step_size, "step_size", lo=1, expected="a positive integer number of voxels")
    if open_at_border:
        pad = False
    if step_size >= min(data.shape):
        raise InputError(
            f"step_size: {step_size} voxels is not smaller than the volume {tuple(data.shape)} (Z, Y, X); "
            f"marching cubes needs at least two samples per axis: use at most {min(data.shape) - 1}"
        )

    # Crop to the object's bounding box (+1 voxel so every crossing edge stays) and pad only
    # the sides the object touches: one copy of the data, less work for marching cubes.
    b0, b1 = _inside_bbox(data, level, dark, zmin, zmax)
    # Work range per axis: the object's box plus one step on each side (so every crossing edge
    # is sampled), lengthened to whole steps; outside the data it is padding (pad=True) or
    # clipped (pad=False, scikit-image's behaviour: open where the object meets the border).
    first, last = [], []
    for ax in range(3):
        n = data.shape[ax]
        lo_i = int(b0[ax]) - step_size
        hi_i = lo_i + -(-(int(b1[ax]) + step_size - lo_i) // step_size) * step_size
        if not pad:
            lo_i, hi_i = max(lo_i, 0), min(hi_i, n - 1)
        first.append(lo_i)
        last.append(hi_i)
    shape = tuple(h - l + 1 for l, h in zip(first, last))
    src = tuple(slice(max(l, 0), min(h, n - 1) + 1) for l, h, n in zip(first, last, data.shape))
    inner = tuple(slice(sl.start - l, sl.stop - l) for sl, l in zip(src, first))
    padval = hi if dark else lo
    if any(sh != sl.stop - sl.start for sh, sl in zip(shape, src)):
        work = np.empty(shape, dtype=np.float32)
        work[inner] = data[src]
        for ax in range(3):  # only the padding layers need the outside value
            idx = [slice(None)] * 3
            if inner[ax].start > 0:
                idx[ax] = slice(0, inner[ax].start)
                work[tuple(idx)] = padval
            if inner[ax].stop < shape[ax]:
                idx[ax] = slice(inner[ax].stop, shape[ax])
                work[tuple(idx)] = padval
    else:
        work = np.ascontiguousarray(data[src], dtype=np.float32)
    wmask = None
    if mask is not None:
        wmask = np.ones(shape, dtype=bool)
        wmask[inner] = mask[src]
    if min(shape) < 2:
        raise InputError(f"volume: shape {tuple(data.shape)} is one voxel thick where the object is; use pad=True")

    from skimage.measure import marching_cubes as _sk_mc

    try:
        verts, faces, _, _ = _sk_mc(
            work,
            level,
            step_size=step_size,
            allow_degenerate=True,  # zero-area faces are removed below, more cheaply
            gradient_direction="descent" if dark else "ascent",  # counter-clockwise seen from outside
            mask=wmask,
        )
    except RuntimeError as e:  # scikit-image: "No surface found at the given iso value."
        raise InputError(
            f"level/step_size: no surface at level {level} with step_size={step_size} (range ({lo}, {hi})); "
            "the object is thinner than the step: lower step_size"
        ) from e
    if not allow_degenerate:
        verts, faces = _merge_corner_vertices(verts, faces)
    v = verts.astype(np.float64)
    v += np.asarray(first, dtype=np.float64)
    if open_at_border:
        # vertices on a border plane are the rim skimage leaves there; the faces that touch
        # them are the (cut) cubes of the last layer: drop them, so no vertex stays on a plane
        top = np.asarray(data.shape, dtype=np.float64) - 1.0
        # (a tolerance: skimage's float32 interpolation leaves rim vertices at ~1e-15, not 0)
        on_border = np.any((v <= 1e-6) | (v >= top - 1e-6), axis=1)
        if on_border.any():
            faces = faces[~on_border[faces].any(axis=1)]
            if len(faces) == 0:
                raise InputError(
                    "open_at_border: every face touches the volume border (the object is at most "
                    "one voxel deep inside the volume); use open_at_border=False"
                )
    v *= sp_
    v += org
    f = faces.astype(np.int64)
    mesh = Mesh(v, f)
    if len(f) and np.bincount(f.ravel(), minlength=len(v)).min() == 0:
        mesh = remove_unreferenced_vertices(mesh)[0]
    if mesh.n_faces == 0:
        raise InputError(f"level: no surface at level {level} (range ({lo}, {hi}))")
    if largest_component:
        mesh = _largest_component(mesh)
    return mesh
