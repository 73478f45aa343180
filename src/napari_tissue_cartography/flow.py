"""Tissue flow on the surface: 3D velocities from projected movies, divergence, curl, area rate.

The velocity of the tissue at a pixel ``r`` of frame t's projection is measured from two
consecutive projections, each with its own positions map (the surface of its own frame):

1. the image motion ``f(r)`` (pixels) from frame t to t+1 by optical flow (scikit-image's
   TV-L1 or iterative Lucas-Kanade) or PIV (OpenPIV, when installed): the material shown at
   pixel ``r`` of frame t is shown at pixel ``r + f(r)`` of frame t+1;
2. the velocity ``v(r) = (P₁(r + f(r)) - P₀(r)) / dt``, ``P₀``, ``P₁`` the two frames'
   positions maps (µm, Z, Y, X; ``P₁`` sampled bilinearly). Its tangential part comes from
   the image motion (mapped through the Jacobian of the map: distortion is accounted for),
   its normal part from the surface's own motion between the frames; a UV map that slides
   over the tissue between frames is corrected for by the image motion.

Pixels within ``margin`` pixels of the layout's border or of a seam (a jump of the positions
map), pixels whose displaced point leaves the layout, and displacements that cross a seam
(the 3D chord differs from the map's Jacobian times the displacement) get NaN: no spurious
velocity across a seam.

Derivatives on the projection's pixel grid use the metric of the map (the pixel Jacobian
``J_a = ∂P/∂a`` of :func:`~napari_tissue_cartography.pixel_jacobian` and ``g = JᵀJ``):
the surface divergence of a 3D field ``X`` is ``div_Γ X = g^{ab} J_a · ∂_b X`` (finite
differences, central where both neighbours are continuous, one-sided at seams and edges).

* :func:`velocity_divergence`: ``div_Γ v_t`` of the tangential part ``v_t = v - (v·n̂) n̂``;
* :func:`velocity_curl`: ``curl_n v = div_Γ(v × n̂)`` (positive counter-clockwise seen from
  the side the normals point to; a rigid rotation ``ω × x`` of a sphere gives ``2 ω·n̂``,
  as :func:`~napari_tissue_cartography.surface_curl` on meshes);
* :func:`area_rate`: the relative rate of change of the area element,
  ``(1/dA) d(dA)/dt = div_Γ v_t + 2 H v_n`` with ``H`` the mean curvature positive for a
  sphere with outward normals (the convention of :func:`~napari_tissue_cartography.curvature`;
  with the opposite sign convention of H this is the ``div v_t - 2 H v_n`` of the papers).

Vector components are (Z, Y, X), cross products are taken on the stored (Z, Y, X) arrays
as everywhere in the package (see docs/conventions.md).
"""

from __future__ import annotations

import logging
import time

import numpy as np

from .errors import Cancelled, ComputationError, InputError
from .types import Mesh, Projection

__all__ = [
    "METHODS",
    "surface_velocity",
    "velocity_divergence",
    "velocity_curl",
    "area_rate",
    "flow_maps",
    "flow_movie",
    "velocity_to_pixels",
]

log = logging.getLogger(__name__)

#: Image-motion estimators of :func:`surface_velocity`.
METHODS = ("optical_flow", "ilk", "piv")

#: A step of the positions map this many times longer than the step on the other side is a
#: seam (the rule of :func:`~napari_tissue_cartography.pixel_jacobian`).
_JUMP_RATIO = 3.0


# --------------------------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------------------------
def _check_projection(p, name: str) -> Projection:
    if not isinstance(p, Projection):
        raise InputError(f"{name}: expected a Projection (with data, positions and normals), got {type(p).__name__}")
    pos = np.asarray(p.positions)
    fin = np.all(np.isfinite(pos), axis=0)
    if not fin.any():
        raise InputError(f"{name}: positions are all NaN (no pixel lies in the UV layout)")
    if not np.ptp(pos[:, fin], axis=1).max() > 0:
        raise InputError(f"{name}: the positions put every pixel at one point (degenerate geometry: a projection "
                         "made with a zero spacing or a collapsed mesh?)")
    return p


def _unit_normals(p: Projection) -> np.ndarray:
    n = np.asarray(p.normals, dtype=np.float64)
    ln = np.sqrt(np.einsum("khw,khw->hw", n, n))
    with np.errstate(invalid="ignore", divide="ignore"):
        return n / ln[None]


def _image(p: Projection, channel, layer) -> np.ndarray:
    """The (H, W) float64 image of one channel and layer (default: the layer nearest offset 0)."""
    names = list(p.channel_names or [])
    if isinstance(channel, str):
        if channel not in names:
            raise InputError(f"channel: {channel!r} is not one of the projection's channels {names}")
        c = names.index(channel)
    else:
        c = int(channel)
        if not -p.data.shape[0] <= c < p.data.shape[0]:
            raise InputError(f"channel: {channel!r} out of range for {p.data.shape[0]} channel(s)")
    if layer is None:
        lay = int(np.argmin(np.abs(p.offsets)))
    else:
        lay = int(layer)
        if not -p.data.shape[1] <= lay < p.data.shape[1]:
            raise InputError(f"layer: {layer!r} out of range for {p.data.shape[1]} layer(s)")
    return np.asarray(p.data[c, lay], dtype=np.float64)


def _normalise_pair(a: np.ndarray, b: np.ndarray, names=("p0", "p1")) -> tuple[np.ndarray, np.ndarray]:
    """Both images on one intensity scale (1st–99th percentile of both -> 0..1), NaN -> the mean."""
    for x, nm in zip((a, b), names):
        if not np.isfinite(x).any():
            raise InputError(f"{nm}: no finite intensity in the chosen channel and layer (an empty or failed frame)")
    both = np.concatenate([a[np.isfinite(a)], b[np.isfinite(b)]])
    lo, hi = np.percentile(both, [1, 99])
    if not hi > lo:
        raise InputError("projections: the images are uniform (no texture to follow)")
    out = []
    for x in (a, b):
        y = np.clip((x - lo) / (hi - lo), 0, 1)
        fill = float(np.nanmean(y)) if np.isfinite(y).any() else 0.5
        out.append(np.where(np.isfinite(y), y, fill).astype(np.float32))
    return out[0], out[1]


# --------------------------------------------------------------------------------------------
# image motion
# --------------------------------------------------------------------------------------------
def _image_motion(i0: np.ndarray, i1: np.ndarray, method: str, options: dict) -> np.ndarray:
    """(2, H, W) displacement (rows, cols) in pixels from i0 to i1."""
    if method == "optical_flow":
        from skimage.registration import optical_flow_tvl1

        kw = dict(attachment=15.0, tightness=0.3, num_warp=5, num_iter=10, prefilter=True)
        kw.update(options)
        return np.asarray(optical_flow_tvl1(i0, i1, **kw), dtype=np.float64)
    if method == "ilk":
        from skimage.registration import optical_flow_ilk

        kw = dict(radius=7, num_warp=10, prefilter=True)
        kw.update(options)
        return np.asarray(optical_flow_ilk(i0, i1, **kw), dtype=np.float64)
    if method == "piv":
        return _piv(i0, i1, options)
    raise InputError(f"method: expected one of {METHODS}, got {method!r}")


def _piv(i0: np.ndarray, i1: np.ndarray, options: dict) -> np.ndarray:
    """OpenPIV's windowed cross-correlation, interpolated back onto every pixel."""
    try:
        from openpiv import pyprocess
    except ImportError:
        raise InputError(
            "method='piv' needs OpenPIV (pip install openpiv); or use method='optical_flow' or 'ilk'"
        ) from None
    from scipy.interpolate import RegularGridInterpolator

    from ._validate import as_int

    unknown = set(options) - {"window_size", "overlap", "search_area_size"}
    if unknown:
        raise InputError(f"method='piv': unknown option(s) {sorted(unknown)}; expected window_size, overlap, "
                         "search_area_size")
    win = as_int(options.get("window_size", 32), "window_size", lo=4, expected="a whole number of pixels ≥ 4")
    ovl = as_int(options.get("overlap", win // 2), "overlap", lo=0, hi=win - 1,
                 expected=f"a whole number of pixels from 0 to window_size - 1 = {win - 1}")
    # a search area larger than the window keeps the pairs that moved out of it (with equal
    # sizes the displacement is biased low by about |f| / window: 8 % at 1.2 px and 32 px)
    search = as_int(options.get("search_area_size", win + win // 2), "search_area_size", lo=win,
                    expected=f"a whole number of pixels ≥ window_size = {win}")
    h, w = i0.shape
    if min(h, w) < 2 * search:
        raise InputError(f"method='piv': the image ({h}×{w}) is too small for windows of {search} pixels")
    u, v, _ = pyprocess.extended_search_area_piv(
        i0.astype(np.float32), i1.astype(np.float32), window_size=win, overlap=ovl, dt=1.0,
        search_area_size=search, sig2noise_method="peak2peak",
    )
    x, y = pyprocess.get_coordinates(image_size=i0.shape, search_area_size=search, overlap=ovl)
    # OpenPIV's pyprocess (0.27): u along columns, v along rows, both in array order (the
    # y-up flip is a later, separate step of OpenPIV's own pipeline, not applied here); the
    # window centres x[0, :], y[:, 0] are in pixels of the image array (tests/test_flow.py
    # checks the signs on a known translation)
    rows, cols = y[:, 0], x[0, :]
    d_row, d_col = np.asarray(v, float), np.asarray(u, float)
    order = np.argsort(rows)
    rr, cc = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    pts = np.stack([np.clip(rr, rows.min(), rows.max()), np.clip(cc, cols.min(), cols.max())], -1)
    out = np.empty((2, h, w))
    for k, d in enumerate((d_row, d_col)):
        d = np.nan_to_num(d[order])
        out[k] = RegularGridInterpolator((rows[order], cols), d)(pts)
    return out


# --------------------------------------------------------------------------------------------
# grid geometry
# --------------------------------------------------------------------------------------------
def _shift(a: np.ndarray, k: int, axis: int) -> np.ndarray:
    """a shifted so that out[..., i, ...] = a[..., i + k, ...] along ``axis``; NaN beyond."""
    out = np.full(a.shape, np.nan)
    n = a.shape[axis]
    src = [slice(None)] * a.ndim
    dst = [slice(None)] * a.ndim
    if k > 0:
        src[axis], dst[axis] = slice(k, n), slice(0, n - k)
    else:
        src[axis], dst[axis] = slice(0, n + k), slice(-k, n)
    out[tuple(dst)] = a[tuple(src)]
    return out


def _continuity(pos: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) bool: the step to the next (fwd) / previous (bwd) pixel along an image axis is in
    the layout and no seam (not more than 3x the step on the other side)."""
    ax = axis + 1
    sf = np.sqrt(np.sum((_shift(pos, 1, ax) - pos) ** 2, axis=0))
    sb = np.sqrt(np.sum((pos - _shift(pos, -1, ax)) ** 2, axis=0))
    okf, okb = np.isfinite(sf), np.isfinite(sb)
    with np.errstate(invalid="ignore"):
        jump_f = okf & okb & (sf > _JUMP_RATIO * sb) & (sf > 0)
        jump_b = okf & okb & (sb > _JUMP_RATIO * sf) & (sb > 0)
    return okf & ~jump_f, okb & ~jump_b


def _grid_diff(f: np.ndarray, pos: np.ndarray, axis: int) -> np.ndarray:
    """Derivative of a (K, H, W) field per pixel along image axis 0 (rows) or 1 (cols).

    Central where both neighbours are continuous with the pixel (in the layout, no seam
    between), one-sided where only one is, NaN where none is.
    """
    okf, okb = _continuity(pos, axis)
    ax = axis + 1
    ff, fb = _shift(f, 1, ax), _shift(f, -1, ax)
    okf = okf & np.all(np.isfinite(ff), axis=0)
    okb = okb & np.all(np.isfinite(fb), axis=0)
    both = okf & okb
    d = np.full(f.shape, np.nan)
    d[:, both] = 0.5 * (ff - fb)[:, both]
    only_f = okf & ~okb
    d[:, only_f] = (ff - f)[:, only_f]
    only_b = okb & ~okf
    d[:, only_b] = (f - fb)[:, only_b]
    return d


def _inverse_metric(jac: np.ndarray) -> np.ndarray:
    """(2, 2, H, W) inverse of g = JᵀJ; NaN where the map is degenerate."""
    g = np.einsum("akhw,bkhw->abhw", jac, jac)
    det = g[0, 0] * g[1, 1] - g[0, 1] * g[1, 0]
    ok = np.isfinite(det) & (det > 0)
    if ok.any():
        ok &= det > 1e-10 * np.median(det[ok])
    with np.errstate(invalid="ignore", divide="ignore"):
        inv = np.stack([np.stack([g[1, 1], -g[0, 1]]), np.stack([-g[1, 0], g[0, 0]])]) / det
    inv[:, :, ~ok] = np.nan
    return inv


class _Geometry:
    """Positions, unit normals, Jacobian and inverse metric of one projection."""

    def __init__(self, projection, mesh: Mesh | None = None):
        from .measure import pixel_jacobian

        if not isinstance(projection, Projection):
            raise InputError(f"projection: expected a Projection, got {type(projection).__name__}")
        self.projection = projection
        self.pos = np.asarray(projection.positions, dtype=np.float64)
        self.normals = _unit_normals(projection)
        self.jac = pixel_jacobian(projection, mesh=mesh)
        self.ginv = _inverse_metric(self.jac)
        self.mesh = mesh

    def divergence(self, x: np.ndarray) -> np.ndarray:
        """Surface divergence ``g^{ab} J_a · ∂_b X`` of a (3, H, W) field, (H, W)."""
        dx = [_grid_diff(x, self.pos, 0), _grid_diff(x, self.pos, 1)]
        out = np.zeros(x.shape[1:])
        for a in range(2):
            for b in range(2):
                out += self.ginv[a, b] * np.einsum("khw,khw->hw", self.jac[a], dx[b])
        # no field, no derivative: a NaN pixel stays NaN (its neighbours use one-sided differences)
        out[~np.all(np.isfinite(x), axis=0)] = np.nan
        return out

    def mean_curvature(self) -> np.ndarray:
        """(H, W) mean curvature, 1/µm (sphere with outward normals: +1/R)."""
        if self.mesh is not None:
            from ._curvature import curvature
            from ._project import vertex_field_to_uv

            hv = curvature(self.mesh)["mean"]
            return vertex_field_to_uv(self.mesh, hv, self.projection.shape, self.projection.grid)
        # H = ½ div_Γ n̂ (the shape operator's trace) from the projection's own normals
        return 0.5 * self.divergence(self.normals)


def _check_dt(dt) -> float:
    if not (isinstance(dt, (int, float, np.number)) and not isinstance(dt, (bool, np.bool_)) and np.isfinite(dt)
            and dt > 0):
        raise InputError(f"dt: expected a positive number (time between frames), got {dt!r}")
    return float(dt)


def _check_velocity(velocity, shape, name: str = "velocity") -> np.ndarray:
    try:
        v = np.asarray(velocity, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a (3, H, W) array of numbers") from None
    if v.shape != (3,) + tuple(shape):
        raise InputError(f"{name}: expected shape (3, {shape[0]}, {shape[1]}) µm/time (Z, Y, X), got {v.shape}")
    return v


def _split(v: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    vn = np.einsum("khw,khw->hw", v, n)
    return v - vn[None] * n, vn


# --------------------------------------------------------------------------------------------
# velocity
# --------------------------------------------------------------------------------------------
def _dilate(mask: np.ndarray, r: int) -> np.ndarray:
    from scipy import ndimage as ndi

    if r <= 0:
        return mask
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    return ndi.binary_dilation(mask, structure=(yy**2 + xx**2) <= r * r)


def surface_velocity(
    p0: Projection,
    p1: Projection,
    dt: float = 1.0,
    *,
    method: str = "optical_flow",
    channel=0,
    layer=None,
    margin: int | None = None,
    return_image_motion: bool = False,
    **options,
):
    """3D tissue velocity at each pixel of projection ``p0`` from the motion to ``p1``.

    Parameters
    ----------
    p0, p1 : Projection
        Consecutive frames (t and t + dt) of one movie, same size and grid, each with its own
        positions and normals (its own frame's surface). The UV maps should correspond
        (e.g. carried from frame to frame by :func:`~napari_tissue_cartography.propagate_uv`).
    dt : float, default 1.0
        Time between the frames; the velocity is in µm per this time unit.
    method : {"optical_flow", "ilk", "piv"}
        Image motion: ``"optical_flow"`` scikit-image's TV-L1 (``optical_flow_tvl1``, robust,
        dense); ``"ilk"`` its iterative Lucas-Kanade (``optical_flow_ilk``, several times
        faster, smoother); ``"piv"`` OpenPIV's windowed cross-correlation (needs ``openpiv``;
        options ``window_size`` (default 32 px), ``overlap`` (window / 2),
        ``search_area_size`` (1.5 × window); the vectors of the window grid are interpolated
        back onto every pixel, constant beyond the outermost window centres).
    channel : int or str, default 0
        Channel that carries the texture followed.
    layer : int, optional
        Layer of the projection (default the one nearest offset 0).
    margin : int, optional
        Pixels next to the layout's border or a seam left out (NaN), where the image motion
        is unreliable; default ``max(3, ceil(1.5 × the 95th percentile of |motion|))``.
    return_image_motion : bool
        Also return the (2, H, W) image motion (rows, cols) in pixels per frame.
    **options
        Passed to the image-motion estimator (e.g. ``attachment``, ``num_warp`` of TV-L1,
        ``radius`` of ILK).

    Returns
    -------
    velocity : (3, H, W) float64
        µm per time unit, (Z, Y, X) components, at each pixel of ``p0``; NaN outside the
        layout, near its border and seams, and where the motion leaves the layout. Split it
        into tangential and normal parts with ``p0``'s normals.
    motion : (2, H, W) float64
        Only with ``return_image_motion``.
    """
    from .measure._common import _bilinear

    p0 = _check_projection(p0, "p0")
    p1 = _check_projection(p1, "p1")
    if min(p0.shape) < 2:  # the image motion takes gradients along both grid axes
        raise InputError(f"p0: a grid of {p0.shape[0]} x {p0.shape[1]} pixels; the flow needs at least 2 x 2")
    if p0.shape != p1.shape or p0.grid != p1.grid:
        raise InputError(
            f"p1: expected the size and grid of p0 ({p0.shape}, {p0.grid!r}), got ({p1.shape}, {p1.grid!r})"
        )
    dt = _check_dt(dt)
    if method not in METHODS:
        raise InputError(f"method: expected one of {METHODS}, got {method!r}")
    if margin is not None and not (isinstance(margin, (int, np.integer)) and not isinstance(margin, bool) and margin >= 0):
        raise InputError(f"margin: expected a non-negative integer number of pixels, got {margin!r}")

    a, b = _image(p0, channel, layer), _image(p1, channel, layer)
    i0, i1 = _normalise_pair(a, b)
    motion = _image_motion(i0, i1, method, options)
    if not np.all(np.isfinite(motion)):
        raise ComputationError(f"surface_velocity: the {method} image motion has non-finite values")

    pos0 = np.asarray(p0.positions, dtype=np.float64)
    pos1 = np.asarray(p1.positions, dtype=np.float64)
    h, w = p0.shape
    inside0 = np.isfinite(pos0[0]) & np.isfinite(a)
    # border and seams of frame t's layout: the image motion there mixes both sides
    bad = ~inside0
    for ax in range(2):
        okf, okb = _continuity(pos0, ax)
        bad |= ~(okf | okb) & inside0
        sf = np.sqrt(np.sum((_shift(pos0, 1, ax + 1) - pos0) ** 2, axis=0))
        sb = np.sqrt(np.sum((pos0 - _shift(pos0, -1, ax + 1)) ** 2, axis=0))
        with np.errstate(invalid="ignore"):
            bad |= np.isfinite(sf) & np.isfinite(sb) & ((sf > _JUMP_RATIO * sb) | (sb > _JUMP_RATIO * sf))
    speed = np.hypot(motion[0], motion[1])
    if margin is None:
        p95 = float(np.percentile(speed[inside0], 95)) if inside0.any() else 0.0
        margin = max(3, int(np.ceil(1.5 * p95)))
    # the image's own edge is a border too (a lat-long map's seam lies on it)
    edge = np.zeros((h, w), bool)
    edge[[0, -1], :] = edge[:, [0, -1]] = True
    keep = inside0 & ~_dilate(bad | edge, int(margin))

    rr, cc = np.nonzero(keep)
    rc = np.stack([rr + motion[0, rr, cc], cc + motion[1, rr, cc]], 1)
    valid1 = np.isfinite(pos1[0]).astype(np.float64)
    in1 = (rc[:, 0] >= 0) & (rc[:, 0] <= h - 1) & (rc[:, 1] >= 0) & (rc[:, 1] <= w - 1)
    # every corner of the bilinear cell in frame t+1's layout
    frac = _bilinear(np.where(np.isfinite(pos1[0]), valid1, 0.0)[None], rc)[:, 0]
    q1 = _bilinear(pos1, rc)  # (N, 3)
    ok = in1 & (frac > 1 - 1e-9) & np.all(np.isfinite(q1), axis=1)
    # a displacement across a seam of frame t+1: the chord from P₁(r) differs from J₁ · f
    from .measure import pixel_jacobian

    jac1 = pixel_jacobian(p1)
    lin = (jac1[0][:, rr, cc] * motion[0, rr, cc] + jac1[1][:, rr, cc] * motion[1, rr, cc]).T
    chord = q1 - pos1[:, rr, cc].T
    step = np.sqrt(np.einsum("akn,akn->n", jac1[:, :, rr, cc], jac1[:, :, rr, cc]) / 2)
    with np.errstate(invalid="ignore"):
        err = np.linalg.norm(chord - lin, axis=1)
        ok &= np.isfinite(err) & (err <= 0.5 * np.linalg.norm(lin, axis=1) + 0.5 * step)
    v = np.full((3, h, w), np.nan)
    v[:, rr[ok], cc[ok]] = ((q1[ok] - pos0[:, rr[ok], cc[ok]].T) / dt).T
    if return_image_motion:
        return v, motion
    return v


# --------------------------------------------------------------------------------------------
# derivatives
# --------------------------------------------------------------------------------------------
def velocity_divergence(projection: Projection, velocity, *, mesh: Mesh | None = None) -> np.ndarray:
    """Surface divergence of the tangential part of a velocity on a projection, (H, W), 1/time.

    ``div_Γ v_t = g^{ab} ∂_a P · ∂_b v_t`` with ``v_t = v - (v·n̂) n̂`` (the projection's
    normals), the pixel Jacobian ``∂_a P`` and metric ``g`` of the projection's map
    (distortion accounted for) and finite differences of ``v_t`` along the pixel grid
    (central; one-sided at seams and the layout's edge).

    Parameters
    ----------
    projection : Projection
        The frame the velocity lives on (``p0`` of :func:`surface_velocity`).
    velocity : (3, H, W) array_like
        µm/time, (Z, Y, X) components; NaN at a pixel gives NaN there (its neighbours
        take one-sided differences).
    mesh : Mesh, optional
        The projection's mesh: the exact per-face Jacobian of its UV map is used.

    Returns
    -------
    (H, W) float64, 1/time; NaN outside the layout and where a neighbour is missing.
    """
    geo = _Geometry(projection, mesh)
    v = _check_velocity(velocity, projection.shape)
    vt, _ = _split(v, geo.normals)
    return geo.divergence(vt)


def velocity_curl(projection: Projection, velocity, *, mesh: Mesh | None = None) -> np.ndarray:
    """Normal component of the curl of a velocity on a projection, (H, W), 1/time.

    ``curl_n v = div_Γ(v × n̂)`` (the normal part of v drops out); positive for a
    counter-clockwise circulation seen from the side the normals point to. A rigid rotation
    ``ω × x`` of a sphere with outward normals gives ``2 ω·n̂``; the vorticity is the same
    number. Arguments as :func:`velocity_divergence`.
    """
    geo = _Geometry(projection, mesh)
    v = _check_velocity(velocity, projection.shape)
    return geo.divergence(np.cross(v, geo.normals, axis=0))


def area_rate(projection: Projection, velocity, *, mesh: Mesh | None = None, mean_curvature=None) -> np.ndarray:
    """Relative rate of change of the surface's area element, (H, W), 1/time.

    ``(1/dA) d(dA)/dt = div_Γ v_t + 2 H v_n``, H the mean curvature (positive for a sphere
    with outward normals, as :func:`~napari_tissue_cartography.curvature`), ``v_n = v·n̂``.
    A sphere growing at dR/dt gives ``2 (dR/dt) / R``.

    Parameters
    ----------
    projection, velocity, mesh
        As :func:`velocity_divergence`. With ``mesh``, H is the mesh's per-vertex mean
        curvature (:func:`~napari_tissue_cartography.curvature`) mapped onto the grid
        (:func:`~napari_tissue_cartography.vertex_field_to_uv`); without, H is estimated from
        the projection's normals, ``H = ½ div_Γ n̂``.
    mean_curvature : (H, W) array_like, optional
        H on the grid, 1/µm (overrides both).
    """
    geo = _Geometry(projection, mesh)
    v = _check_velocity(velocity, projection.shape)
    return _area_rate(geo, v, mean_curvature)


def velocity_to_pixels(projection: Projection, velocity, *, mesh: Mesh | None = None) -> np.ndarray:
    """The tangential part of a velocity as a motion on the projection's pixel grid, (2, H, W).

    ``a = g⁻¹ Jᵀ v`` (rows, cols) pixels per time unit: the image-plane vector whose image
    through the map's Jacobian ``J`` is the tangential velocity (the least-squares inverse of
    ``v_t = J a``; the normal part drops out). What a 2D arrow on the map shows.

    Parameters
    ----------
    projection, velocity, mesh
        As :func:`velocity_divergence` (velocity µm/time, (Z, Y, X) components).

    Returns
    -------
    (2, H, W) float64, pixels per time unit along (rows, cols); NaN where the velocity or the
    map is undefined.
    """
    geo = _Geometry(projection, mesh)
    v = _check_velocity(velocity, projection.shape)
    b = np.einsum("akhw,khw->ahw", geo.jac, v)  # J_a · v
    return np.einsum("abhw,bhw->ahw", geo.ginv, b)


def _area_rate(geo: _Geometry, v: np.ndarray, mean_curvature=None) -> np.ndarray:
    vt, vn = _split(v, geo.normals)
    if mean_curvature is None:
        hm = geo.mean_curvature()
    else:
        try:
            hm = np.asarray(mean_curvature, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"mean_curvature: expected a {geo.pos.shape[1:]} array of numbers (1/µm on the grid), "
                             f"got {type(mean_curvature).__name__}") from None
        if hm.shape != geo.pos.shape[1:]:
            raise InputError(f"mean_curvature: expected shape {geo.pos.shape[1:]} (1/µm on the grid), got {hm.shape}")
    return geo.divergence(vt) + 2.0 * hm * vn


def flow_maps(p0: Projection, p1: Projection, dt: float = 1.0, *, mesh: Mesh | None = None,
              method: str = "optical_flow", **kw) -> dict:
    """Velocity and its maps for one frame pair.

    Parameters
    ----------
    p0, p1 : Projection
        Frames t and t+1 on the same grid, each with its own positions (µm, Z, Y, X).
    dt : float
        Time between the frames (the unit of the rates).
    mesh : Mesh, optional
        Frame t's mesh: the exact Jacobian and its libigl mean curvature for ``area_rate``.
    method : {"optical_flow", "ilk", "piv"}
        Image motion (see :func:`surface_velocity`).
    **kw
        Further keywords of :func:`surface_velocity` (``channel``, ``layer``, ``margin``, PIV
        options).

    Returns
    -------
    dict
        ``velocity`` (3, H, W) µm/time, ``normal_velocity`` (H, W) µm/time (along p0's
        normals), ``divergence``, ``curl``, ``area_rate`` (H, W) 1/time, ``motion`` (2, H, W)
        pixels per frame (rows, cols). ``mesh`` (frame t's mesh) gives the exact Jacobian and
        the mesh's curvature; keywords go to :func:`surface_velocity`.
    """
    v, motion = surface_velocity(p0, p1, dt, method=method, return_image_motion=True, **kw)
    geo = _Geometry(p0, mesh)
    vt, vn = _split(v, geo.normals)
    return {
        "velocity": v,
        "normal_velocity": vn,
        "divergence": geo.divergence(vt),
        "curl": geo.divergence(np.cross(v, geo.normals, axis=0)),
        "area_rate": _area_rate(geo, v),
        "motion": motion,
    }


# --------------------------------------------------------------------------------------------
# movies
# --------------------------------------------------------------------------------------------
def _summary_row(k: int, maps: dict, proj: Projection, mesh, seconds: float) -> dict:
    from .measure import area_factor

    try:
        area = area_factor(proj, mesh=mesh)
    except InputError:
        area = np.ones(proj.shape)
    ok = np.isfinite(maps["divergence"]) & np.isfinite(maps["curl"]) & np.isfinite(maps["normal_velocity"]) & np.isfinite(area)
    wsum = float(area[ok].sum())

    def mean(x):
        return float((x[ok] * area[ok]).sum() / wsum) if wsum > 0 else float("nan")

    speed = np.sqrt(np.einsum("khw,khw->hw", maps["velocity"], maps["velocity"]))
    ar = maps["area_rate"]
    return {
        "pair": k, "t0": k, "t1": k + 1,
        "mean_divergence": mean(maps["divergence"]),
        "mean_abs_curl": mean(np.abs(maps["curl"])),
        "mean_normal_velocity": mean(maps["normal_velocity"]),
        "mean_abs_normal_velocity": mean(np.abs(maps["normal_velocity"])),
        "mean_speed": mean(speed),
        "mean_area_rate": mean(np.where(np.isfinite(ar), ar, 0.0)),
        "valid_fraction": float(ok.sum() / max(int(proj.mask.sum()), 1)),
        "seconds": seconds,
    }


FLOW_ARRAYS = ("velocity", "normal_velocity", "divergence", "curl", "area_rate")


def flow_movie(
    source,
    dt: float = 1.0,
    *,
    method: str = "optical_flow",
    meshes=None,
    write: bool = True,
    progress=None,
    cancel=None,
    **kw,
):
    """Velocities and their maps for every frame pair of a movie, and a per-pair summary table.

    Parameters
    ----------
    source : movie store (path or ``MovieStore``) or sequence of Projection
        A store written by :func:`~napari_tissue_cartography.batch_project`, or the frames.
        For a store, each frame's transferred mesh (when stored) gives the exact Jacobian and
        the curvature.
    dt : float
        Time between frames (the velocity's unit is µm per this unit).
    method : str
        See :func:`surface_velocity`.
    meshes : sequence of Mesh, optional
        With a sequence of projections: the mesh of each frame (or None).
    write : bool, default True
        For a store: write ``velocity`` (T-1, 3, H, W), ``normal_velocity``, ``divergence``,
        ``curl``, ``area_rate`` (T-1, H, W) and the table into it (each pair atomically:
        its ``flow_status`` is set last). The store is locked meanwhile.
    progress : callable, optional
        ``progress(done, total, message)`` after each pair.
    cancel : threading.Event or callable, optional
        Checked before each pair; a cancelled run raises :class:`~.errors.Cancelled` (the
        pairs already written stay complete).
    **kw
        Passed to :func:`surface_velocity` (``channel``, ``margin``, estimator options).

    Returns
    -------
    table : pandas.DataFrame
        One row per pair: ``pair``, ``t0``, ``t1``, area-weighted ``mean_divergence``,
        ``mean_abs_curl``, ``mean_normal_velocity``, ``mean_abs_normal_velocity``,
        ``mean_speed``, ``mean_area_rate``, ``valid_fraction`` (share of layout pixels with a
        velocity) and ``seconds``; a pair whose frame failed (or whose flow raised an expected
        error) has an ``error`` message instead, NaN maps and, in a store, ``flow_status`` 0.
    maps : dict
        name -> (T-1, ...) array: numpy arrays for a sequence of projections, the store's
        (lazy, zarr) arrays for a store.
    """
    import pandas as pd

    from .io.zarr import MovieStore, lock_store
    from .transfer.propagate import _cancelled

    # bad arguments are the caller's error, not a failed frame: refuse them before any pair
    if method not in METHODS:
        raise InputError(f"method: expected one of {METHODS}, got {method!r}")
    _check_dt(dt)
    store = None
    fd = None
    if isinstance(source, MovieStore) or isinstance(source, (str, bytes)) or hasattr(source, "__fspath__"):
        path = source.path if isinstance(source, MovieStore) else source
        from .io.zarr import open_movie

        store = open_movie(path)
        n = store.n_frames
        if write:
            fd = lock_store(store.path)
            try:
                store = MovieStore(store.path, "r+")
            except BaseException:
                import os

                os.close(fd)
                raise

        def frame(t):
            return store.projection(t), store.mesh(t)
    else:
        try:
            frames = list(source)
        except TypeError:
            raise InputError("source: expected a movie store (path) or a sequence of Projection") from None
        for i, p in enumerate(frames):
            _check_projection(p, f"source[{i}]")
            # one grid for the whole movie: refused before any pair, not a failed pair at the end
            if i and (p.shape != frames[0].shape or p.grid != frames[0].grid):
                raise InputError(f"source[{i}]: expected the size and grid of source[0] ({frames[0].shape}, "
                                 f"{frames[0].grid!r}), got ({p.shape}, {p.grid!r})")
        n = len(frames)
        if meshes is not None:
            meshes = list(meshes)
            if len(meshes) != n:
                raise InputError(f"meshes: expected {n} meshes (one per frame) or None, got {len(meshes)}")

        def frame(t):
            return frames[t], (meshes[t] if meshes is not None else None)

    if n < 2:
        if fd is not None:
            import os

            os.close(fd)
        raise InputError(f"source: a flow needs at least 2 frames, got {n}")
    if store is not None and write:
        store.clear_flow_status()  # pairs of an earlier run count only once rewritten
    from .errors import EXPECTED_ERRORS

    rows, out = [], {}
    try:
        cur = None
        for k in range(n - 1):
            if _cancelled(cancel):
                raise Cancelled(f"flow_movie: cancelled after {k} of {n - 1} frame pairs")
            t0 = time.perf_counter()
            try:
                cur = frame(k) if cur is None else cur
                nxt = frame(k + 1)
                maps = flow_maps(cur[0], nxt[0], dt, mesh=cur[1], method=method, **kw)
            except EXPECTED_ERRORS as e:
                # a failed frame (or pair) leaves its pairs not done; the movie goes on
                log.warning("flow_movie: frame pair %d -> %d failed: %s", k, k + 1, e)
                rows.append({"pair": k, "t0": k, "t1": k + 1, "error": str(e)})
                cur = None
                if progress is not None:
                    progress(k + 1, n - 1, f"frame pair {k}→{k + 1} failed")
                continue
            sec = time.perf_counter() - t0
            rows.append(_summary_row(k, maps, cur[0], cur[1], sec))
            if store is not None and write:
                store.write_flow(k, {nm: maps[nm] for nm in FLOW_ARRAYS}, n_pairs=n - 1,
                                 parameters={"dt": dt, "method": method, **{a: b for a, b in kw.items() if np.isscalar(b)}},
                                 summary=rows[-1])
            else:
                for nm in FLOW_ARRAYS:
                    out.setdefault(nm, np.full((n - 1,) + maps[nm].shape, np.nan, np.float32))[k] = maps[nm]
            cur = nxt
            if progress is not None:
                progress(k + 1, n - 1, f"frame pair {k}→{k + 1}")
    finally:
        if fd is not None:
            import os

            os.close(fd)
    table = pd.DataFrame(rows)
    if store is not None and write:
        out = store.flow_arrays()
    return table, out
