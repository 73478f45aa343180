"""Snap a coarse surface onto the signal: move each vertex along its normal to the intensity
maximum (or the steepest edge) of its profile, regularised over the mesh.

As napari-stress's surface refinement: sample the volume along every vertex normal within
``±search_um``, pick the target on each profile to sub-sample precision, weight it by the
profile's contrast, smooth the displacement field (a screened Laplacian: weak or empty profiles
follow their neighbours) and move the vertices. Faces, UVs and the vertex order are kept, so a
UV map made on the coarse mesh stays valid.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_finite_real, as_int
from ..errors import ComputationError, InputError
from ..types import Mesh, as_volume

__all__ = ["refine_to_signal"]

_TARGETS = ("max", "edge", "falling_edge", "rising_edge")


def _peak(f: np.ndarray, offs: np.ndarray, step: float):
    """Sub-sample offset of the maximum of each row of ``f`` (V, L) and the row's contrast."""
    ok = np.isfinite(f)
    g = np.where(ok, f, -np.inf)
    i = np.argmax(g, axis=1)
    r = np.arange(len(f))
    best = g[r, i]
    nl = f.shape[1]
    ic = np.clip(i, 1, nl - 2)
    fm, f0, fp = g[r, ic - 1], g[r, ic], g[r, ic + 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        den = fm - 2 * f0 + fp
        delta = np.where(np.isfinite(den) & (den < 0), 0.5 * (fm - fp) / den, 0.0)
    delta = np.clip(np.nan_to_num(delta), -0.5, 0.5)
    inner = (i >= 1) & (i <= nl - 2)
    off = offs[i] + np.where(inner, delta, 0.0) * step
    with np.errstate(invalid="ignore"):
        lo = np.where(ok, f, np.inf).min(axis=1)
        contrast = np.where(np.isfinite(best) & np.isfinite(lo), best - lo, 0.0)
    return off, contrast


def refine_to_signal(
    mesh: Mesh,
    volume,
    *,
    search_um,
    step_um=None,
    target: str = "max",
    channel=0,
    spacing=None,
    sigma_um=None,
    smoothness: float = 2.0,
    iterations: int = 2,
    min_contrast: float = 0.1,
) -> Mesh:
    """Move a mesh along its normals onto the signal; same faces, UVs and vertex order.

    Parameters
    ----------
    mesh : Mesh
        µm (Z, Y, X); its normals give the search directions (outward for meshes made by this
        package).
    volume : Volume or array_like
        (C, Z, Y, X) or (Z, Y, X) intensities; a plain array takes ``spacing=``.
    search_um : float
        Half-length of the search along each normal, µm: targets within ``±search_um`` of the
        current surface.
    step_um : float, optional
        Sampling step along the normal, µm. Default: a third of the smallest voxel side.
    target : {"max", "edge", "falling_edge", "rising_edge"}
        What to land on: the intensity maximum (a membrane, a shell of nuclei), the steepest
        change of either sign (``"edge"``), the steepest decrease along the normal
        (``"falling_edge"``: bright inside, dark outside with outward normals, the boundary of
        a solid object) or increase (``"rising_edge"``).
    channel : int or str
        Channel to follow.
    spacing : (3,) float, optional
        µm per voxel (Z, Y, X); overrides the volume's.
    sigma_um : float, optional
        Gaussian smoothing of the channel before sampling, µm (against noise). Default none.
    smoothness : float, default 2
        Regularisation λ of the displacement field ``d``: minimises
        ``Σ w (d - d₀)² + λ dᵀ L d`` (``L`` the uniform graph Laplacian, ``w`` the profile's
        contrast relative to the median contrast, clipped to [0, 1]). 0: each vertex moves to
        its own target.
    iterations : int, default 2
        Rounds of search and move (the normals are recomputed between rounds).
    min_contrast : float in [0, 1], default 0.1
        Profiles whose contrast is below this fraction of the median contrast do not pull
        their vertex (weight 0); they follow their neighbours.

    Returns
    -------
    Mesh
        A copy with moved vertices (and fresh normals); faces and UV map unchanged.
        ``mesh.name`` is kept.

    Raises
    ------
    InputError
        Bad arguments; a mesh outside the volume (no profile has signal).
    ComputationError
        The regularised solve failed (non-finite displacements).
    """
    from ..mesh import check_mesh
    from .._project import project_vertices
    from .._geometry import uniform_laplacian

    mesh = check_mesh(mesh)
    vol = as_volume(volume, spacing)
    search = as_finite_real(search_um, "search_um", "a positive number of µm", lo=0, lo_open=True)
    step = float(vol.spacing.min()) / 3 if step_um is None else as_finite_real(
        step_um, "step_um", "a positive number of µm", lo=0, lo_open=True)
    if search / step > 2000:
        raise InputError(f"step_um: {step} µm gives more than 4000 samples per profile over ±{search} µm; use a larger step")
    if target not in _TARGETS:
        raise InputError(f"target: expected one of {_TARGETS}, got {target!r}")
    lam = as_finite_real(smoothness, "smoothness", "a finite number >= 0", lo=0)
    n_it = as_int(iterations, "iterations", lo=1, hi=100)
    mc = as_finite_real(min_contrast, "min_contrast", "a fraction in [0, 1]", lo=0, hi=1)
    if mesh.n_vertices == 0:
        raise InputError("mesh: has no vertices")

    from .._validate import channel_array

    data, _ = channel_array(vol, channel)
    data = np.asarray(data, dtype=np.float32)
    if sigma_um is not None:
        from scipy.ndimage import gaussian_filter

        s = as_finite_real(sigma_um, "sigma_um", "a number of µm >= 0", lo=0)
        if s > 0:
            data = gaussian_filter(data, s / vol.spacing, mode="nearest")
    n_half = int(np.ceil(search / step))
    offs = np.arange(-n_half, n_half + 1) * step
    if target != "max":  # derivative samples between the profile samples
        offs_d = 0.5 * (offs[1:] + offs[:-1])

    import scipy.sparse as sps
    from scipy.sparse.linalg import spsolve

    L = -uniform_laplacian(mesh.n_vertices, mesh.faces)  # positive semi-definite
    L = 0.5 * (L + L.T)
    v = mesh.vertices.copy()
    cur = mesh
    import warnings

    for _ in range(n_it):
        with warnings.catch_warnings():  # "no overlap" is reported below as an InputError
            warnings.simplefilter("ignore", UserWarning)
            prof = project_vertices(data, cur, offs, spacing=vol.spacing)[0]  # (L, V)
        if not np.isfinite(prof).any():
            raise InputError(
                f"mesh/volume: no profile within ±{search} µm of the mesh has signal: every sample is "
                "outside the volume (is the mesh in µm (Z, Y, X), and the spacing right?)"
            )
        f = prof.T.astype(np.float64)
        if target == "max":
            d0, con = _peak(f, offs, step)
        else:
            df = np.diff(f, axis=1) / step
            if target == "edge":
                df = np.abs(df)
            elif target == "falling_edge":
                df = -df
            d0, con = _peak(df, offs_d, step)
        good = np.isfinite(d0) & (con > 0)
        if not good.any():
            raise InputError(
                f"mesh/volume: no profile within ±{search} µm of the mesh has signal (is the mesh inside "
                "the volume, in µm (Z, Y, X), and the spacing right?)"
            )
        medc = float(np.median(con[good]))
        w = np.clip(con / medc, 0.0, 1.0) if medc > 0 else good.astype(float)
        w = np.where(good & (w >= mc), w, 0.0)
        d0 = np.where(w > 0, d0, 0.0)
        if lam > 0:
            A = (sps.diags(w + 1e-6) + lam * L).tocsc()
            d = spsolve(A, w * d0)
        else:
            d = d0
        if not np.all(np.isfinite(d)):
            raise ComputationError("refine_to_signal: the regularised displacement is not finite")
        v = v + d[:, None] * cur.normals
        cur = mesh.copy(vertices=v)
    return cur
