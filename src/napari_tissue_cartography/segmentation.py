"""Segmentation of the surface of interest: from an intensity or probability channel to a mask.

The building blocks are plain functions over (Z, Y, X) numpy arrays, composed by :func:`segment`:

* :func:`smooth` (Gaussian, sigma in µm, converted per axis so anisotropic voxels blur
  isotropically in space),
* :func:`threshold_value` / :func:`apply_threshold` (Otsu or a fixed value),
* :func:`binary_open` / :func:`binary_close` (ellipsoidal structuring elements, radii in µm),
* :func:`fill_holes`, :func:`keep_largest_component`,
* :func:`refine_level_set` (scikit-image's morphological Chan-Vese and geodesic active contours),
* :func:`downsample` / :func:`upsample_mask`: work on a block-averaged copy and map the result
  back to the full-resolution grid *exactly*.

Coordinates (``docs/conventions.md``): voxel ``i`` of a (Z, Y, X) array sits at ``i * spacing`` µm.
A block mean by an integer factor ``f`` puts coarse voxel ``k`` at the mean of the centres of the
voxels it covers, ``((k + 0.5) f - 0.5) * spacing`` µm, so a coarse grid has spacing
``f * spacing`` and origin ``(f - 1) / 2 * spacing``. Meshes made from coarse data with that
origin (``marching_cubes(..., origin=origin)``) overlay the full-resolution volume without the
``-(1/f - 1)/2`` voxel shift that btc applies.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy import ndimage as ndi

from .errors import InputError
from . import _validate
from ._validate import as_real as _as_real
from ._validate import channel_array as _channel_array
from ._validate import check_finite as _check_finite
from .types import Volume, _as_spacing

__all__ = [
    "segment",
    "smooth",
    "threshold_value",
    "apply_threshold",
    "fill_holes",
    "keep_largest_component",
    "binary_open",
    "binary_close",
    "ellipsoid_footprint",
    "refine_level_set",
    "downsample",
    "upsample_mask",
    "resample_to_grid",
]


# -- input handling ------------------------------------------------------------------------------


def _factors(factor, shape=None, name: str = "downsample") -> np.ndarray:
    msg = f"{name}: expected a positive integer factor or three of them (Z, Y, X), got {factor!r}"
    try:
        f = np.asarray(factor, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(msg) from None
    if f.size == 1:
        f = np.repeat(f, 3)
    if f.shape != (3,) or not np.all(np.isfinite(f)) or not np.all(np.mod(f, 1) == 0) or np.any(f < 1):
        raise InputError(msg)
    f = f.astype(np.int64)
    if shape is not None and np.any(f > np.asarray(shape[-3:])):
        raise InputError(f"{name}: factor {f.tolist()} is larger than the volume (shape {tuple(shape[-3:])})")
    return f


def _sigma_um(sigma, name: str = "sigma") -> np.ndarray:
    try:
        s = np.broadcast_to(np.asarray(sigma, dtype=np.float64), (3,))
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected non-negative µm values (one or three), got {sigma!r}") from None
    if isinstance(sigma, (str, bytes)) or np.any(s < 0) or not np.all(np.isfinite(s)):
        raise InputError(f"{name}: expected non-negative µm values (one or three), got {sigma!r}")
    return s


def _check_sigma(sigma, shape, spacing, name: str = "sigma") -> np.ndarray:
    """σ (µm) as (3,), refused where its Gaussian kernel is larger than the volume."""
    s = _sigma_um(sigma, name)
    extent = np.asarray(shape[-3:], float) * np.asarray(spacing, float)
    if np.any(s > extent):
        raise InputError(
            f"{name}: {np.asarray(sigma).tolist()} µm is larger than the volume (extent "
            f"{np.round(extent, 3).tolist()} µm, Z Y X); expected a σ of a few voxels"
        )
    return s


def _check_radius(radius, name: str, shape, spacing) -> float:
    """A structuring-element radius (µm), refused if negative or larger than the volume."""
    r = _validate.nonneg_real(radius, name, " µm")
    extent = np.asarray(shape[-3:], float) * np.asarray(spacing, float)
    if r > extent.max():
        raise InputError(
            f"{name}: radius {r:g} µm is larger than the volume (extent {np.round(extent, 3).tolist()} µm, Z Y X)"
        )
    n = 2 * np.floor(r / np.asarray(spacing, float)) + 1
    # the footprint's float64 distance grid plus the padded volume
    _validate.check_alloc(8.0 * np.prod(n) + np.prod(np.asarray(shape[-3:]) + n), name, "the structuring element")
    return r


# -- building blocks -----------------------------------------------------------------------------


def smooth(data, sigma, spacing=(1.0, 1.0, 1.0)) -> np.ndarray:
    """Gaussian smoothing with ``sigma`` in µm, converted to voxels per axis.

    Parameters
    ----------
    data : (Z, Y, X) array
    sigma : float or (3,) float
        Standard deviation in µm (per axis Z, Y, X when three values); 0 returns a float32 copy.
    spacing : (3,) float
        µm per voxel (Z, Y, X).

    Returns
    -------
    (Z, Y, X) float32
    """
    sp = _as_spacing(spacing)
    s = _check_sigma(sigma, np.shape(data), sp)
    out = np.asarray(data, dtype=np.float32)
    if np.all(s == 0):
        return out.copy()
    return ndi.gaussian_filter(out, sigma=s / sp, mode="nearest")


def threshold_value(data, threshold="otsu") -> float:
    """The threshold to use: Otsu's (``"otsu"``) or the given number, checked against the range."""
    lo, hi = float(np.min(data)), float(np.max(data))
    if isinstance(threshold, str):
        if threshold != "otsu":
            raise InputError(f"threshold: expected 'otsu' or a number, got {threshold!r}")
        if lo == hi:
            raise InputError(f"threshold: the data is constant ({lo}); there is nothing to segment")
        from skimage.filters import threshold_otsu

        return float(threshold_otsu(np.asarray(data)))
    t = _as_real(threshold, "threshold", "'otsu' or a number")
    if not lo < t < hi:
        raise InputError(f"threshold: {t} is outside the data range ({lo}, {hi}); pick a value inside it or 'otsu'")
    return t


def apply_threshold(data, threshold="otsu", inside="bright") -> np.ndarray:
    """Boolean mask of the object: ``data > t`` (``inside="bright"``) or ``data < t`` (``"dark"``)."""
    t = threshold_value(data, threshold)
    if inside == "bright":
        return np.asarray(data) > t
    if inside == "dark":
        return np.asarray(data) < t
    raise InputError(f"inside: expected 'bright' or 'dark', got {inside!r}")


def ellipsoid_footprint(radius, spacing=(1.0, 1.0, 1.0)) -> np.ndarray:
    """Boolean ellipsoidal structuring element of ``radius`` µm in voxels of ``spacing`` µm.

    Along an axis whose voxel is larger than the radius the element is one voxel thick.
    """
    sp = _as_spacing(spacing)
    r = np.broadcast_to(np.asarray(radius, dtype=np.float64), (3,)) / sp
    n = np.floor(r).astype(int)
    grids = np.ogrid[tuple(slice(-k, k + 1) for k in n)]
    d = sum((g / max(ri, 1e-12)) ** 2 if k > 0 else 0 * g for g, ri, k in zip(grids, r, n))
    return np.asarray(d <= 1.0 + 1e-9)


def _padded_morphology(op, mask, radius, spacing, name="radius"):
    _check_radius(radius, name, np.shape(mask), _as_spacing(spacing))
    fp = ellipsoid_footprint(radius, spacing)
    if fp.sum() <= 1:
        return np.asarray(mask, dtype=bool).copy()
    pad = [(k // 2, k // 2) for k in fp.shape]
    # pad with edge values so that objects touching the border are not eroded by the border
    m = np.pad(np.asarray(mask, dtype=bool), pad, mode="edge")
    out = op(m, structure=fp)
    return out[tuple(slice(p[0], p[0] + s) for p, s in zip(pad, mask.shape))]


def binary_open(mask, radius, spacing=(1.0, 1.0, 1.0), *, name: str = "opening") -> np.ndarray:
    """Morphological opening (removes protrusions thinner than ``2 * radius`` µm)."""
    return _padded_morphology(ndi.binary_opening, mask, radius, spacing, name)


def binary_close(mask, radius, spacing=(1.0, 1.0, 1.0), *, name: str = "closing") -> np.ndarray:
    """Morphological closing (bridges gaps narrower than ``2 * radius`` µm)."""
    return _padded_morphology(ndi.binary_closing, mask, radius, spacing, name)


def fill_holes(mask) -> np.ndarray:
    """Fill enclosed cavities (3D). Cavities open to the volume border are not holes."""
    return ndi.binary_fill_holes(np.asarray(mask, dtype=bool))


def keep_largest_component(mask, connectivity: int = 1) -> np.ndarray:
    """The largest connected component (face connectivity 1, up to full 3)."""
    m = np.asarray(mask, dtype=bool)
    lab, n = ndi.label(m, structure=ndi.generate_binary_structure(3, connectivity))
    if n <= 1:
        return m.copy()
    counts = np.bincount(lab.ravel())
    counts[0] = 0
    return lab == int(np.argmax(counts))


def refine_level_set(
    data,
    init_mask,
    method="chan_vese",
    iterations: int = 20,
    *,
    smoothing: int = 1,
    lambda1: float = 1.0,
    lambda2: float = 1.0,
    balloon: float = 0.0,
    alpha: float = 100.0,
    sigma: float = 1.0,
    threshold="auto",
) -> np.ndarray:
    """Refine a mask with scikit-image's morphological level sets.

    Parameters
    ----------
    data : (Z, Y, X) array
        Intensity (bright object) the contour adapts to.
    init_mask : (Z, Y, X) bool
        Starting contour, e.g. a thresholded mask.
    method : {"chan_vese", "geodesic"}
        ``"chan_vese"``: :func:`skimage.segmentation.morphological_chan_vese` (region based,
        ``lambda1``/``lambda2`` weigh inside/outside). ``"geodesic"``:
        :func:`skimage.segmentation.morphological_geodesic_active_contour` on
        ``inverse_gaussian_gradient(data, alpha, sigma)`` (edge based, ``balloon`` > 0 inflates,
        < 0 shrinks; ``threshold`` as in scikit-image).
    iterations : int
    smoothing : int
        Curvature smoothing steps per iteration. The level sets work in voxel units, so
        with anisotropic voxels the smoothing is anisotropic in µm.

    Returns
    -------
    (Z, Y, X) bool
    """
    from skimage import segmentation as seg

    img = np.asarray(data, dtype=np.float32)
    init = np.asarray(init_mask, dtype=np.int8)
    if init.shape != img.shape:
        raise InputError(f"init_mask: shape {init.shape} differs from the data's {img.shape}")
    if method == "chan_vese":
        lo, hi = float(img.min()), float(img.max())
        norm = (img - lo) / (hi - lo) if hi > lo else img * 0
        out = seg.morphological_chan_vese(
            norm, int(iterations), init_level_set=init, smoothing=smoothing, lambda1=lambda1, lambda2=lambda2
        )
    elif method == "geodesic":
        g = seg.inverse_gaussian_gradient(img, alpha=alpha, sigma=sigma)
        out = seg.morphological_geodesic_active_contour(
            g, int(iterations), init_level_set=init, smoothing=smoothing, threshold=threshold, balloon=balloon
        )
    else:
        raise InputError(f"method: expected 'threshold', 'chan_vese' or 'geodesic', got {method!r}")
    return np.asarray(out, dtype=bool)


# -- exact down/up-sampling ----------------------------------------------------------------------


def downsample(volume, factor, spacing=None):
    """Block-mean downsampling with exact coordinates.

    Parameters
    ----------
    volume : Volume or (Z, Y, X) / (C, Z, Y, X) array
    factor : int or (3,) int
        Block size per axis (Z, Y, X).
    spacing : (3,) float, optional
        µm per voxel of a plain array (a Volume brings its own).

    Returns
    -------
    data : float32 array, same number of axes as the input's data
        Coarse voxel ``k`` is the mean of voxels ``k f .. k f + f - 1``. A trailing partial
        block (shape not divisible by ``f``) is the mean of the voxels it has; its value is
        placed at the regular grid position, an approximation confined to the last slab.
    new_spacing : (3,) float
        ``f * spacing`` µm.
    origin_um : (3,) float
        µm position of coarse voxel 0: ``(f - 1) / 2 * spacing`` (the mean of the centres it
        covers). Pass it as ``origin=`` to :func:`~napari_tissue_cartography.marching_cubes`.
    """
    if isinstance(volume, Volume):
        arr = volume.data
        sp = volume.spacing if spacing is None else _as_spacing(spacing)
    else:
        arr = volume
        sp = _as_spacing((1.0, 1.0, 1.0) if spacing is None else spacing)
    if not hasattr(arr, "ndim"):
        arr = np.asarray(arr)
    if arr.ndim not in (3, 4):
        raise InputError(f"downsample: expected a (Z, Y, X) or (C, Z, Y, X) array, got shape {tuple(arr.shape)}")
    _validate.volume_array(arr, "volume")
    f = _factors(factor, arr.shape, "factor")
    if arr.ndim == 4:
        data = np.stack([_block_mean(np.asarray(arr[c]), f) for c in range(arr.shape[0])])
    else:
        data = _block_mean(np.asarray(arr), f)
    return data, f * sp, (f - 1) / 2.0 * sp


def _block_mean(a: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Mean of each (fz, fy, fx) block, partial blocks at the far ends over their own voxels.

    Not ``skimage.measure.block_reduce``: it pads partial blocks with ``cval`` (their mean
    would count the padding), and counting the real voxels takes it a second pass.
    """
    if np.all(f == 1):
        return a.astype(np.float32, copy=True)
    shape = np.asarray(a.shape)
    n = -(-shape // f)  # ceil
    full = n * f
    a32 = a.astype(np.float32, copy=False)
    if np.any(full != shape):
        b = np.zeros(tuple(full), dtype=np.float32)
        b[: shape[0], : shape[1], : shape[2]] = a32
    else:
        b = a32
    s = b.reshape(n[0], f[0], n[1], f[1], n[2], f[2]).sum(axis=(1, 3, 5), dtype=np.float64)
    # voxels present per block, separable along the axes
    cnt = [np.minimum(f[d], shape[d] - np.arange(n[d]) * f[d]).astype(np.float64) for d in range(3)]
    c = cnt[0][:, None, None] * cnt[1][None, :, None] * cnt[2][None, None, :]
    return (s / c).astype(np.float32)


def _linear_weights(n_out, start, step, n_in):
    """Indices and weights of 1D linear interpolation at coarse coordinates start + i*step."""
    x = start + step * np.arange(n_out)
    x = np.clip(x, 0, n_in - 1)
    i0 = np.minimum(np.floor(x).astype(np.int64), max(n_in - 2, 0))
    w = x - i0
    i1 = np.minimum(i0 + 1, n_in - 1)
    return i0, i1, w


def resample_to_grid(coarse, shape, factor) -> np.ndarray:
    """Trilinear interpolation of a coarse block-mean grid back onto the full grid.

    Full-resolution voxel ``i`` sits at coarse coordinate ``(i - (f - 1) / 2) / f`` (the
    inverse of :func:`downsample`'s placement); beyond the outermost coarse centres the
    nearest value is used. Separable, so it costs a few passes over the output.

    Returns
    -------
    (Z, Y, X) float32 of ``shape``
    """
    f = _factors(factor)
    out = np.asarray(coarse, dtype=np.float32)
    for ax in range(3):
        i0, i1, w = _linear_weights(shape[ax], -(f[ax] - 1) / (2.0 * f[ax]), 1.0 / f[ax], out.shape[ax])
        a0 = np.take(out, i0, axis=ax)
        a1 = np.take(out, i1, axis=ax)
        wsh = [1, 1, 1]
        wsh[ax] = -1
        wv = w.astype(np.float32).reshape(wsh)
        out = a0 + (a1 - a0) * wv
    return out


def upsample_mask(coarse_mask, shape, factor) -> np.ndarray:
    """Map a coarse mask back to the full grid: trilinear interpolation, then ``> 0.5``.

    The boundary lands where marching cubes of the coarse mask (level 0.5, with the coarse
    origin) puts the surface, so masks and meshes at both resolutions agree.
    """
    return resample_to_grid(np.asarray(coarse_mask, dtype=np.float32), shape, factor) > 0.5


# -- the composed pipeline -----------------------------------------------------------------------

# aliases: segment() has keyword arguments with these names
_downsample = downsample
_fill_holes = fill_holes



def segment(
    volume_or_array,
    channel=0,
    *,
    spacing=None,
    threshold="otsu",
    sigma=0.0,
    inside="bright",
    fill_holes: bool = True,
    largest_component: bool = True,
    opening=0.0,
    closing=0.0,
    method="threshold",
    iterations: int = 20,
    smoothing: int = 1,
    balloon: float = 0.0,
    downsample=1,
) -> np.ndarray:
    """Segment the object of interest of one channel into a full-resolution (Z, Y, X) mask.

    Steps, in order (each optional): block-mean ``downsample`` -> Gaussian ``sigma`` ->
    ``threshold`` -> level-set ``method`` -> ``closing`` -> ``opening`` -> ``fill_holes`` ->
    ``largest_component`` -> back to full resolution.

    Parameters
    ----------
    volume_or_array : Volume or (Z, Y, X) / (C, Z, Y, X) array
        Intensity or probability (e.g. an ilastik class channel).
    channel : int or str
        Channel to use.
    spacing : (3,) float, optional
        µm per voxel (Z, Y, X); overrides the Volume's.
    threshold : "otsu" or float
        Otsu's threshold of the (smoothed, downsampled) channel, or a value in its range.
    sigma : float or (3,) float
        Gaussian smoothing, µm (per axis converted to voxels: isotropic in space).
    inside : {"bright", "dark"}
        Whether the object is above or below the threshold.
    fill_holes, largest_component : bool
        Fill enclosed cavities; keep the largest face-connected component.
    opening, closing : float
        Radii in **µm** of ellipsoidal structuring elements (0: skip).
    method : {"threshold", "chan_vese", "geodesic"}
        ``"threshold"`` alone, or refined by a morphological level set started from the
        thresholded mask (see :func:`refine_level_set`; ``iterations``, ``smoothing`` and, for
        ``"geodesic"``, ``balloon`` apply: 0 refines the thresholded contour in place, > 0
        inflates it, < 0 shrinks it).
    downsample : int or (3,) int
        Work on a block-mean copy reduced by these factors, then map back exactly
        (:func:`upsample_mask`). Radii and sigma stay in µm.

    Returns
    -------
    mask : (Z, Y, X) bool
        Full resolution, same grid as the input.
    """
    data, sp = _channel_array(volume_or_array, channel, spacing)
    # every size-setting parameter is checked before the first allocation
    f = _factors(downsample, data.shape)
    _check_sigma(sigma, data.shape, sp)
    opening = _check_radius(opening, "opening", data.shape, sp)
    closing = _check_radius(closing, "closing", data.shape, sp)
    if method != "threshold":
        iterations = _validate.count(iterations, "iterations", 0, 100_000)
    _check_finite(data)
    full_shape = data.shape
    work_sp = sp
    if np.any(f > 1):
        data, work_sp, _ = _downsample(data, f, sp)
    if inside not in ("bright", "dark"):
        raise InputError(f"inside: expected 'bright' or 'dark', got {inside!r}")
    img = smooth(data, sigma, work_sp)
    mask = apply_threshold(img, threshold, inside)
    if method != "threshold":
        ref = img if inside == "bright" else -img
        mask = refine_level_set(ref, mask, method, iterations, smoothing=smoothing, balloon=balloon)
    if closing:
        mask = binary_close(mask, closing, work_sp)
    if opening:
        mask = binary_open(mask, opening, work_sp)
    if fill_holes:
        mask = _fill_holes(mask)
    if not mask.any():
        raise InputError(
            "segment: no voxel is left inside the object (threshold "
            f"{threshold!r}, range ({float(img.min())}, {float(img.max())})); lower the threshold or the opening"
        )
    if largest_component:
        mask = keep_largest_component(mask)
    if np.any(f > 1):
        mask = upsample_mask(mask, full_shape, f)
        if not mask.any():
            warnings.warn(
                "segment: the object is smaller than one coarse voxel and vanished when mapped back", stacklevel=2
            )
    return mask
