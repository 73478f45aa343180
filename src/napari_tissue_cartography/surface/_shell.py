"""Thin-shell segmentations (the voxels *of* a sheet): fill and march, or Poisson.

A closed shell encloses a cavity (its lumen); an *open* sheet (a surface the volume border
cuts, e.g. an epithelium seen in a cropped field of view) encloses none but splits the volume
in two sides. Both are meshed the same way, from the two regions the sheet separates: the
outside (the larger region for an open sheet) and the lumen (the other side)."""

from __future__ import annotations

import numpy as np
from scipy import ndimage as ndi

from .._validate import as_int, channel_array
from ..errors import InputError
from ..mesh import largest_component as _largest_component
from ..mesh import orient_outward
from ..segmentation import binary_close, fill_holes
from ..types import Mesh
from ._marching import marching_cubes

#: Largest octree depth of method="poisson" (the octree has up to 8**depth cells).
MAX_POISSON_DEPTH = 12


def mesh_thin_shell(
    shell_mask,
    spacing=None,
    *,
    closing=0.0,
    surface="outer",
    method="fill",
    origin=(0.0, 0.0, 0.0),
    poisson_depth: int = 7,
    open_at_border: bool = False,
    **marching_kwargs,
) -> Mesh:
    """Mesh a thin-shell segmentation: the voxels *of* a surface, not the solid inside it.

    Marching cubes of a shell mask gives two nested sheets (its outer and inner faces). The
    default route closes gaps, fills the enclosed cavity and marches the resulting solid.

    Parameters
    ----------
    shell_mask : (Z, Y, X) bool
        Voxels of the shell (e.g. a thresholded membrane channel).
    spacing : (3,) float, optional
        µm per voxel (Z, Y, X).
    closing : float
        Radius, µm, of a morphological closing applied first: bridges gaps in the shell up to
        about ``2 * closing`` µm, so that it encloses its cavity.
    surface : {"outer", "middle"}
        ``"outer"``: the outer face of the filled shell. ``"middle"``: the sheet midway between
        the outside and the cavity, from Euclidean distance maps (about half-voxel accuracy).
    method : {"fill", "poisson"}
        ``"fill"``: fill and march (no extra dependency). ``"poisson"``: screened Poisson
        reconstruction (pymeshlab, optional extra) through the shell voxel centres, with
        normals from the filled solid; ``poisson_depth`` is its octree depth. ``surface`` is
        ignored: Poisson passes through the middle of the shell. Closed shells only.
    origin : (3,) float
        µm position of voxel 0.
    open_at_border : bool, default False
        Leave the surface open where the volume ends (no vertex on the border planes), for a
        closed shell cut by the field of view too. Open sheets (no cavity) are always meshed
        open. For an open sheet ``"outer"`` is the face towards the larger side.
    **marching_kwargs
        Passed to :func:`marching_cubes` (e.g. ``smooth_sigma``, ``step_size``).

    Returns
    -------
    Mesh
        Closed, outward oriented; an open sheet: open, normals towards the larger side.

    Raises
    ------
    InputError
        An unknown ``method`` / ``surface``, a ``poisson_depth`` outside [1, 12]; a shell that
        neither encloses a cavity nor splits the volume in two (raise ``closing``), an open
        sheet with ``method="poisson"``, or an empty mask.
    """
    if method not in ("fill", "poisson"):
        raise InputError(f"method: expected 'fill' or 'poisson', got {method!r}")
    if surface not in ("outer", "middle"):
        raise InputError(f"surface: expected 'outer' or 'middle', got {surface!r}")
    if method == "poisson":
        # the octree has up to 8**depth cells: depth 12 is already far finer than any voxel grid
        poisson_depth = as_int(poisson_depth, "poisson_depth", lo=1, hi=MAX_POISSON_DEPTH,
                               expected=f"an integer octree depth in [1, {MAX_POISSON_DEPTH}]")
    m, sp_ = channel_array(shell_mask, 0, spacing, name="shell_mask")
    m = np.asarray(m, dtype=bool)
    if not m.any():
        raise InputError("shell_mask: the mask is empty; there is no shell to mesh")
    shell = binary_close(m, closing, sp_) if closing else m
    filled = fill_holes(shell)
    lumen = filled & ~shell
    if lumen.any() and not open_at_border:
        if method == "poisson":
            return _poisson_shell(shell, filled, sp_, np.asarray(origin, float), poisson_depth)
        return _march_sides(filled, lumen, surface, sp_, origin, False, marching_kwargs)
    # an open sheet (or a shell to leave open at the border): the two largest regions the
    # sheet separates are its outside and its lumen
    sides, n = ndi.label(~shell)
    if n < 2:
        raise InputError(
            "shell_mask: the shell encloses no cavity and does not split the volume in two (it has gaps); "
            "raise closing= to bridge gaps of about 2*closing µm"
        )
    if method == "poisson":
        raise InputError("method: 'poisson' makes closed surfaces; this sheet is open (cut by the volume border): "
                         "use method='fill'")
    counts = np.bincount(sides.ravel())
    counts[0] = 0
    outside_id, lumen_id = np.argsort(counts)[::-1][:2]
    return _march_sides(sides != outside_id, sides == lumen_id, surface, sp_, origin, True, marching_kwargs)


def _march_sides(filled, lumen, surface, sp_, origin, open_at_border, marching_kwargs) -> Mesh:
    """March the outer face of ``filled`` (everything but the outside) or the mid-sheet
    between the outside and ``lumen``."""
    kw = dict(marching_kwargs)
    if open_at_border:
        kw["open_at_border"] = True
    if surface == "outer":
        return marching_cubes(filled, 0.5, sp_, origin=origin, inside="bright", **kw)
    # surface == "middle": equidistant from the outside and the lumen
    d_out = ndi.distance_transform_edt(filled, sampling=sp_)
    d_lum = ndi.distance_transform_edt(~lumen, sampling=sp_)
    g = (d_out - d_lum).astype(np.float32)  # > 0 on the lumen's side of the mid-sheet
    return marching_cubes(g, 0.0, sp_, origin=origin, inside="bright", **kw)


def _poisson_shell(shell, filled, sp_, origin, depth) -> Mesh:
    try:
        import pymeshlab
    except ImportError as e:  # optional extra
        raise InputError(
            "method='poisson' needs the optional package pymeshlab (pip install pymeshlab); "
            "method='fill' needs nothing extra"
        ) from e
    # outward normals: minus the gradient of a smoothed indicator of the filled solid
    ind = ndi.gaussian_filter(filled.astype(np.float32), sigma=1.5 / (sp_ / sp_.min()))
    grads = np.gradient(ind, *sp_)
    idx = np.argwhere(shell)
    n = -np.stack([g[shell] for g in grads], axis=1).astype(np.float64)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    ok = ln[:, 0] > 0
    pts = idx[ok] * sp_ + origin
    n = n[ok] / ln[ok]
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=pts, v_normals_matrix=n))
    # one thread: MeshLab's OpenMP loop slows down >10x when the cores are shared
    ms.generate_surface_reconstruction_screened_poisson(depth=int(depth), preclean=True, threads=1)
    out = ms.current_mesh()
    mesh = Mesh(out.vertex_matrix(), out.face_matrix())
    mesh = _largest_component(mesh)
    return orient_outward(mesh)
