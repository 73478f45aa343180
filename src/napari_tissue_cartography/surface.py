"""Surface meshing and mesh cleanup: marching cubes, smoothing, remeshing, holes, quality.

Every mesh made here is in µm, (Z, Y, X) axis order, voxel ``i`` at ``i * spacing + origin``
(see ``CONTRACT.md``), with faces counter-clockwise seen from outside (normals point *out of
the object*).

What "outward" means for a scalar volume: the object is the region on one side of the level.
``inside="bright"`` (masks, probability maps, bright stains) takes the values above the level;
``inside="dark"`` the values below (a dark lumen in bright tissue); ``inside="auto"`` (default)
takes bool masks and float data within [0, 1] (probability maps) as bright inside, and for
other data treats the side holding most of the volume's border voxels as the outside, which
is right for any object that does not fill most of the border, bright or dark. Normals point from the object
into its surroundings: from high to low values for a bright object, from low to high for a
dark one.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp
from scipy import ndimage as ndi

from .mesh import (
    boundary_edges,
    boundary_loops,
    compact_faces,
    connected_components,
    face_areas,
    largest_component as _largest_component,
    orient_outward,
    remove_unreferenced_vertices,
    signed_volume,
    submesh,
    vertex_adjacency,
    vertex_normals,
)
from .segmentation import _as_real, _channel_array, _check_finite, binary_close, fill_holes, smooth
from .errors import InputError
from .types import Mesh

__all__ = [
    "marching_cubes",
    "mesh_thin_shell",
    "smooth_taubin",
    "remesh_isotropic",
    "decimate",
    "remove_small_components",
    "fill_small_holes",
    "triangle_quality",
    "mesh_quality",
]


# -- marching cubes ------------------------------------------------------------------------------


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

    Returns
    -------
    Mesh
        Vertices (V, 3) µm, faces counter-clockwise seen from outside (signed volume > 0 for a
        closed surface).

    Raises
    ------
    InputError
        2D input, NaN values, a constant (empty or full) volume, a level outside the range.
    """
    data, sp_ = _channel_array(volume_or_array, channel, spacing)
    org = np.asarray(origin, dtype=np.float64).reshape(-1)
    if org.shape != (3,) or not np.all(np.isfinite(org)):
        raise InputError(f"origin: expected 3 finite µm values (Z, Y, X), got {origin!r}")
    is_bool = data.dtype == bool
    if is_bool:
        data = data.view(np.uint8)
    elif data.dtype.kind not in "uif":
        raise InputError(f"volume: expected a numeric or bool array, got dtype {data.dtype}")
    if smooth_sigma is not None and np.any(np.asarray(smooth_sigma) > 0):
        _check_finite(data)
        data = smooth(data, smooth_sigma, sp_)
    # per-slice extremes: the range now, the object's Z extent below (fewer passes)
    flat = data.reshape(data.shape[0], -1)
    zmin, zmax = flat.min(axis=1), flat.max(axis=1)
    lo, hi = float(zmin.min()), float(zmax.max())
    if not (np.isfinite(lo) and np.isfinite(hi)):
        _check_finite(data)  # NaN propagates through min/max; this names the first bad voxel
    if lo == hi:
        if is_bool:
            what = "empty (no True voxel)" if lo == 0 else "full (every voxel True)"
            raise InputError(f"mask: the mask is {what}; there is no surface to mesh")
        raise InputError(f"volume: the data is constant ({lo}) everywhere; there is no surface to mesh")
    if level is None:
        level = _default_level(data, lo, hi, is_bool)
    level = _as_real(level, "level", "a number (the iso-value) or None")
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
    step_size = int(step_size)
    if step_size < 1:
        raise InputError(f"step_size: expected a positive integer, got {step_size}")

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

    verts, faces, _, _ = _sk_mc(
        work,
        level,
        step_size=step_size,
        allow_degenerate=True,  # zero-area faces are removed below, more cheaply
        gradient_direction="descent" if dark else "ascent",  # counter-clockwise seen from outside
        mask=wmask,
    )
    if not allow_degenerate:
        verts, faces = _merge_corner_vertices(verts, faces)
    v = verts.astype(np.float64)
    v += np.asarray(first, dtype=np.float64)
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


def mesh_thin_shell(
    shell_mask,
    spacing=None,
    *,
    closing=0.0,
    surface="outer",
    method="fill",
    origin=(0.0, 0.0, 0.0),
    poisson_depth: int = 7,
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
        ignored: Poisson passes through the middle of the shell.
    origin : (3,) float
        µm position of voxel 0.
    **marching_kwargs
        Passed to :func:`marching_cubes` (e.g. ``smooth_sigma``, ``step_size``).

    Returns
    -------
    Mesh
        Closed, outward oriented.

    Raises
    ------
    InputError
        When the shell does not enclose a cavity (raise ``closing``) or touches nothing.
    """
    m, sp_ = _channel_array(shell_mask, 0, spacing, name="shell_mask")
    m = np.asarray(m, dtype=bool)
    if not m.any():
        raise InputError("shell_mask: the mask is empty; there is no shell to mesh")
    shell = binary_close(m, closing, sp_) if closing else m
    filled = fill_holes(shell)
    lumen = filled & ~shell
    if not lumen.any():
        raise InputError(
            "shell_mask: the shell encloses no cavity (it has gaps, or is cut by the volume border); "
            "raise closing= to bridge gaps of about 2*closing µm"
        )
    if method == "poisson":
        return _poisson_shell(shell, filled, sp_, np.asarray(origin, float), poisson_depth)
    if method != "fill":
        raise InputError(f"method: expected 'fill' or 'poisson', got {method!r}")
    if surface == "outer":
        return marching_cubes(filled, 0.5, sp_, origin=origin, inside="bright", **marching_kwargs)
    if surface == "middle":
        d_out = ndi.distance_transform_edt(filled, sampling=sp_)
        d_lum = ndi.distance_transform_edt(~lumen, sampling=sp_)
        g = (d_out - d_lum).astype(np.float32)  # > 0 inside the mid-sheet
        return marching_cubes(g, 0.0, sp_, origin=origin, inside="bright", **marching_kwargs)
    raise InputError(f"surface: expected 'outer' or 'middle', got {surface!r}")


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


# -- smoothing -----------------------------------------------------------------------------------


def _boundary_vertex_mask(n_vertices: int, faces) -> np.ndarray:
    b = np.zeros(n_vertices, dtype=bool)
    if len(faces) == 0:
        return b
    b[boundary_edges(faces).ravel()] = True
    return b


def smooth_taubin(
    mesh: Mesh,
    iterations: int = 10,
    lamb: float = 0.5,
    mu: float = -0.53,
    *,
    weights="uniform",
    fixed_boundary: bool = True,
) -> Mesh:
    """Taubin (lambda|mu) smoothing: removes noise without the shrinkage of plain Laplacian steps.

    Each iteration moves every vertex by ``lamb`` times its Laplacian, then by ``mu``
    (negative, ``|mu|`` slightly above ``lamb``) times the new Laplacian, so low frequencies
    (the shape, its volume) survive and high frequencies (voxel steps) are damped.

    Parameters
    ----------
    mesh : Mesh
    iterations : int
    lamb, mu : float
        Step sizes, ``0 < lamb < -mu``.
    weights : {"uniform", "cotan"}
        Umbrella (neighbour mean) or cotangent weights (from the input geometry, negative
        weights clipped to 0), each normalised per vertex.
    fixed_boundary : bool
        Keep boundary vertices in place (open meshes).

    Returns
    -------
    Mesh
        Same faces (and UVs), new vertex positions.
    """
    if not (lamb > 0 and mu < 0):
        raise InputError(f"lamb, mu: expected lamb > 0 > mu, got {lamb}, {mu}")
    v = mesh.vertices.copy()
    nv = len(v)
    if weights == "uniform":
        w = vertex_adjacency(nv, mesh.faces)
    elif weights == "cotan":
        import igl

        L = igl.cotmatrix(v, mesh.faces).tocsr()
        w = L - sp.diags(L.diagonal())
        w.data = np.maximum(w.data, 0.0)
        w.eliminate_zeros()
    else:
        raise InputError(f"weights: expected 'uniform' or 'cotan', got {weights!r}")
    deg = np.asarray(w.sum(axis=1)).ravel()
    inv = np.divide(1.0, deg, out=np.zeros_like(deg), where=deg > 0)
    p = sp.diags(inv) @ w  # row-normalised: p @ v is the weighted neighbour mean
    free = (deg > 0)[:, None]
    if fixed_boundary:
        free = free & ~_boundary_vertex_mask(nv, mesh.faces)[:, None]
    for _ in range(int(iterations)):
        for s in (lamb, mu):
            v = v + s * np.where(free, p @ v - v, 0.0)
    return mesh.copy(vertices=v)


# -- decimation ----------------------------------------------------------------------------------


def _have(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None


def decimate(mesh: Mesh, target_faces: int, *, method="auto") -> Mesh:
    """Reduce a triangle mesh to about ``target_faces`` faces by edge collapses.

    Parameters
    ----------
    mesh : Mesh
        Edge-manifold triangle mesh. UVs are dropped (with a warning).
    target_faces : int
    method : {"auto", "igl", "qslim", "fast_simplification"}
        ``"igl"``: libigl's shortest-edge collapse to the midpoint (keeps triangles regular);
        ``"qslim"``: libigl's quadric error collapse (keeps shape, triangles less regular);
        ``"fast_simplification"``: the optional package's quadric simplification (fastest).
        ``"auto"``: fast_simplification when installed, else "igl".

    Returns
    -------
    Mesh
        Oriented like the input.
    """
    target_faces = int(target_faces)
    if target_faces < 4:
        raise InputError(f"target_faces: expected at least 4, got {target_faces}")
    if mesh.uv is not None:
        warnings.warn("decimate: the UV map is dropped (collapses do not keep seams)", stacklevel=2)
    if target_faces >= mesh.n_faces:
        return Mesh(mesh.vertices, mesh.faces, name=mesh.name)
    if method == "auto":
        method = "fast_simplification" if _have("fast_simplification") else "igl"
    v, f = mesh.vertices, mesh.faces
    if method == "fast_simplification":
        import fast_simplification

        v2, f2 = fast_simplification.simplify(
            v.astype(np.float32), f.astype(np.int32), target_reduction=1.0 - target_faces / len(f)
        )
        out = Mesh(np.asarray(v2, dtype=np.float64), np.asarray(f2, dtype=np.int64), name=mesh.name)
        out = remove_unreferenced_vertices(out)[0]
    elif method in ("igl", "qslim"):
        import igl

        if not igl.is_edge_manifold(f)[0]:
            raise InputError("mesh: libigl's decimation needs an edge-manifold mesh (an edge with > 2 faces found)")
        fun = igl.decimate if method == "igl" else igl.qslim
        res = fun(v, np.asarray(f, dtype=np.int32, order="F"), int(target_faces))
        v2, f2 = res[0], res[1]
        out = Mesh(np.asarray(v2, dtype=np.float64), np.asarray(f2, dtype=np.int64), name=mesh.name)
    else:
        raise InputError(f"method: expected 'auto', 'igl', 'qslim' or 'fast_simplification', got {method!r}")
    # collapses keep the orientation; guard a closed mesh against a flipped result all the same
    closed = not _boundary_vertex_mask(len(v), f).any()
    if closed and signed_volume(v, f) * signed_volume(out.vertices, out.faces) < 0:
        out = Mesh(out.vertices, out.faces[:, ::-1], name=mesh.name)
    return out


# -- isotropic remeshing -------------------------------------------------------------------------


def _edge_structure(f: np.ndarray, nv: int):
    """Half-edges (corner order), unique-edge keys, counts, and interior edge pairs."""
    he0 = f.reshape(-1)
    he1 = f[:, [1, 2, 0]].reshape(-1)
    opp = f[:, [2, 0, 1]].reshape(-1)
    key = np.minimum(he0, he1) * nv + np.maximum(he0, he1)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    first = np.flatnonzero(np.concatenate([[True], ks[1:] != ks[:-1]]))
    uk = ks[first]
    cnt = np.diff(np.append(first, len(ks)))
    return he0, he1, opp, order, uk, first, cnt


def _flip_pass(v: np.ndarray, f: np.ndarray, rng, criterion="valence") -> tuple[np.ndarray, int]:
    """One vectorised pass of edge flips on a vertex-disjoint set of improving edges.

    ``criterion="valence"``: Botsch-Kobbelt's rule (flip when it brings the valences of the
    four vertices closer to 6, 4 on the boundary); ``"delaunay"``: flip when the two opposite
    angles sum to more than pi. Flips never create an existing edge, a vertex of valence < 3,
    or a fold (the new triangles must face the same side as the old pair).
    """
    nv = len(v)
    he0, he1, opp, order, uk, start, cnt = _edge_structure(f, nv)
    val = np.bincount(np.concatenate([uk // nv, uk % nv]), minlength=nv)
    bnd = np.zeros(nv, dtype=bool)
    bk = uk[cnt == 1]
    bnd[bk // nv] = True
    bnd[bk % nv] = True
    sel = cnt == 2
    h1 = order[start[sel]]
    h2 = order[start[sel] + 1]
    ok = he0[h1] == he1[h2]  # consistently oriented pair
    h1, h2 = h1[ok], h2[ok]
    a, b, c, d = he0[h1], he1[h1], opp[h1], opp[h2]
    if criterion == "valence":
        tgt = np.where(bnd, 4, 6)

        def dev(x, t):
            return np.abs(x - t)

        gain = (
            dev(val[a], tgt[a]) + dev(val[b], tgt[b]) + dev(val[c], tgt[c]) + dev(val[d], tgt[d])
            - dev(val[a] - 1, tgt[a]) - dev(val[b] - 1, tgt[b]) - dev(val[c] + 1, tgt[c]) - dev(val[d] + 1, tgt[d])
        ).astype(np.float64)
    else:

        def ang(o, p, q):
            x = v[p] - v[o]
            y = v[q] - v[o]
            cs = np.einsum("ij,ij->i", x, y) / (np.linalg.norm(x, axis=1) * np.linalg.norm(y, axis=1) + 1e-300)
            return np.arccos(np.clip(cs, -1.0, 1.0))

        gain = ang(c, a, b) + ang(d, a, b) - np.pi
    cand = (gain > 1e-9) & (c != d) & (val[a] > 3) & (val[b] > 3)
    nk = np.minimum(c, d) * nv + np.maximum(c, d)
    pos = np.minimum(np.searchsorted(uk, nk), len(uk) - 1)
    cand &= uk[pos] != nk  # the new edge must not exist already
    idx = np.flatnonzero(cand)
    if len(idx) == 0:
        return f, 0
    a_, b_, c_, d_ = a[idx], b[idx], c[idx], d[idx]
    n0 = np.cross(v[b_] - v[a_], v[c_] - v[a_]) + np.cross(v[a_] - v[b_], v[d_] - v[b_])
    na = np.cross(v[d_] - v[a_], v[c_] - v[a_])
    nb = np.cross(v[b_] - v[d_], v[c_] - v[d_])
    geo = (np.einsum("ij,ij->i", na, n0) > 0) & (np.einsum("ij,ij->i", nb, n0) > 0)
    idx = idx[geo]
    if len(idx) == 0:
        return f, 0
    pr = gain[idx] + rng.random(len(idx)) * 1e-3
    best = np.full(nv, -np.inf)
    for x in (a, b, c, d):
        np.maximum.at(best, x[idx], pr)
    keep = np.ones(len(idx), dtype=bool)
    for x in (a, b, c, d):
        keep &= best[x[idx]] == pr
    s = idx[keep]
    f = f.copy()
    f1, f2 = h1[s] // 3, h2[s] // 3
    f[f1] = np.stack([a[s], d[s], c[s]], axis=1)
    f[f2] = np.stack([d[s], b[s], c[s]], axis=1)
    return f, len(s)


def _tangential_relax(v: np.ndarray, f: np.ndarray, fixed: np.ndarray, step: float = 1.0) -> np.ndarray:
    """Move each vertex toward the area-weighted centroid of its one-ring, in its tangent plane."""
    nv = len(v)
    fa = face_areas(v, f)
    cen = v[f].mean(axis=1)
    # one-ring centroid weighted by the incident faces' areas (Botsch-Kobbelt use vertex areas)
    w = np.bincount(f.ravel(), weights=np.repeat(fa, 3), minlength=nv)
    g = np.stack(
        [np.bincount(f.ravel(), weights=np.repeat(fa * cen[:, k], 3), minlength=nv) for k in range(3)], axis=1
    )
    g = np.divide(g, w[:, None], out=v.copy(), where=w[:, None] > 0)
    n = vertex_normals(v, f)
    d = g - v
    d -= n * np.einsum("ij,ij->i", d, n)[:, None]
    d[fixed] = 0.0
    return v + step * d


def _split_long(v: np.ndarray, f: np.ndarray, max_len: float):
    """Split, at their midpoints, interior edges longer than ``max_len`` (one split per face)."""
    nv = len(v)
    he0, he1, opp, order, uk, first, cnt = _edge_structure(f, nv)
    sel = cnt == 2
    h1 = order[first[sel]]
    h2 = order[first[sel] + 1]
    ok = he0[h1] == he1[h2]
    h1, h2 = h1[ok], h2[ok]
    a, b = he0[h1], he1[h1]
    ln = np.linalg.norm(v[a] - v[b], axis=1)
    idx = np.flatnonzero(ln > max_len)
    if len(idx) == 0:
        return v, f, 0
    pr = ln[idx] + 1e-9 * max_len * np.arange(len(idx)) / len(idx)
    f1, f2 = h1[idx] // 3, h2[idx] // 3
    best = np.full(len(f), -np.inf)
    np.maximum.at(best, f1, pr)
    np.maximum.at(best, f2, pr)
    s_ = idx[(best[f1] == pr) & (best[f2] == pr)]
    a, b = he0[h1[s_]], he1[h1[s_]]
    c, d = opp[h1[s_]], opp[h2[s_]]
    f1, f2 = h1[s_] // 3, h2[s_] // 3
    m = nv + np.arange(len(s_))
    v = np.concatenate([v, 0.5 * (v[a] + v[b])])
    f = f.copy()
    f[f1] = np.stack([a, m, c], axis=1)
    f[f2] = np.stack([b, m, d], axis=1)
    extra = np.concatenate([np.stack([m, b, c], axis=1), np.stack([m, a, d], axis=1)])
    return v, np.concatenate([f, extra]), len(s_)


def _ring_max(adj: sp.csr_matrix, x: np.ndarray) -> np.ndarray:
    """Per vertex, the max of ``x`` over the vertex and its one-ring."""
    vals = x[adj.indices]
    out = x.copy()
    rows = np.flatnonzero(np.diff(adj.indptr) > 0)
    out[rows] = np.maximum(out[rows], np.maximum.reduceat(vals, adj.indptr[rows]))
    return out


def _collapse_short(v: np.ndarray, f: np.ndarray, min_len: float, fixed: np.ndarray, max_new=None):
    """Collapse, to their midpoints, edges shorter than ``min_len``, a well-separated set at a time.

    Winners are the shortest candidate within the one-rings of both ends, so two collapses
    never share a face or a neighbour's link; each obeys the link condition (exactly two common
    neighbours) and must not fold a surrounding face.
    """
    nv = len(v)
    _, _, _, _, uk, _, cnt = _edge_structure(f, nv)
    a = uk // nv
    b = uk % nv
    ln = np.linalg.norm(v[a] - v[b], axis=1)
    idx = np.flatnonzero((ln < min_len) & (cnt == 2) & ~fixed[a] & ~fixed[b])
    if len(idx) == 0:
        return v, f, 0
    adj = vertex_adjacency(nv, f)
    common = np.asarray(adj[a[idx]].multiply(adj[b[idx]]).sum(axis=1)).ravel()
    idx = idx[common == 2]
    if len(idx) == 0:
        return v, f, 0
    pr = -ln[idx] + 1e-9 * np.arange(len(idx)) / len(idx) * min_len  # unique priorities
    best = np.full(nv, -np.inf)
    np.maximum.at(best, a[idx], pr)
    np.maximum.at(best, b[idx], pr)
    nb = _ring_max(adj, best)
    idx = idx[(np.maximum(nb[a[idx]], nb[b[idx]]) == pr)]
    if len(idx) == 0:
        return v, f, 0
    aa, bb = a[idx], b[idx]
    mid = 0.5 * (v[aa] + v[bb])
    if max_new is not None:
        # Botsch-Kobbelt: no collapse may create an edge longer than the split threshold
        far = np.zeros(len(idx))
        for ends in (aa, bb):
            ring = adj[ends].tocoo()
            dd = np.linalg.norm(v[ring.col] - mid[ring.row], axis=1)
            np.maximum.at(far, ring.row, dd)
        okl = far <= max_new
        aa, bb, idx, mid = aa[okl], bb[okl], idx[okl], mid[okl]
        if len(idx) == 0:
            return v, f, 0
    remap = np.arange(nv)
    remap[bb] = aa
    owner = np.full(nv, -1, dtype=np.int64)
    owner[aa] = np.arange(len(idx))
    owner[bb] = np.arange(len(idx))
    v2 = v.copy()
    v2[aa] = mid
    f2 = remap[f]
    touched = (owner[f] >= 0).any(axis=1)
    keepf = (f2[:, 0] != f2[:, 1]) & (f2[:, 1] != f2[:, 2]) & (f2[:, 2] != f2[:, 0])
    chk = np.flatnonzero(touched & keepf)
    n_old = np.cross(v[f[chk, 1]] - v[f[chk, 0]], v[f[chk, 2]] - v[f[chk, 0]])
    n_new = np.cross(v2[f2[chk, 1]] - v2[f2[chk, 0]], v2[f2[chk, 2]] - v2[f2[chk, 0]])
    cosang = np.einsum("ij,ij->i", n_old, n_new) / (
        np.linalg.norm(n_old, axis=1) * np.linalg.norm(n_new, axis=1) + 1e-300
    )
    bad_face = cosang < 0.5
    if bad_face.any():
        own = owner[f[chk[bad_face]]].max(axis=1)
        reject = np.zeros(len(idx), dtype=bool)
        reject[own] = True
        if reject.all():
            return v, f, 0
        return _apply_collapses(v, f, aa[~reject], bb[~reject])
    return v2, f2[keepf], len(idx)


def _apply_collapses(v, f, aa, bb):
    v = v.copy()
    v[aa] = 0.5 * (v[aa] + v[bb])
    remap = np.arange(len(v))
    remap[bb] = aa
    f = remap[f]
    good = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    return v, f[good], len(aa)


def _compact(v, f):
    used, f = compact_faces(f, len(v))
    return v[used], f


def remesh_isotropic(
    mesh: Mesh,
    target_edge_length: float,
    iterations: int = 6,
    *,
    method="builtin",
    project: bool = True,
    seed: int = 0,
    decimator="igl",
) -> Mesh:
    """Isotropic remeshing to a target edge length: near-equilateral triangles, valence 6.

    Parameters
    ----------
    mesh : Mesh
        Manifold triangle mesh (closed or with boundary). UVs are dropped.
    target_edge_length : float
        µm.
    iterations : int
        Improvement rounds.
    method : {"builtin", "pymeshlab", "gpytoolbox"}
        ``"builtin"`` (no extra dependency): Botsch-Kobbelt style, built from vectorised
        steps: midpoint subdivision until edges are short enough, edge-collapse decimation to
        the face count of an equilateral tiling (``area / (sqrt(3)/4 L^2)``), then per round
        valence-driven edge flips, collapse of edges shorter than ``0.5 L``, tangential
        relaxation toward the area-weighted one-ring centroid and projection back onto the
        input surface, and a final Delaunay flip pass. Boundary vertices stay on the input
        boundary. ``"pymeshlab"``: MeshLab's isotropic explicit remeshing (optional extra;
        ``featuredeg=180`` so that no edge is treated as a crease). ``"gpytoolbox"``:
        ``remesh_botsch`` (optional extra).
    project : bool
        Project relaxed vertices back onto the input surface (builtin).
    seed : int
        Tie-breaking of simultaneous flips (builtin); the result is deterministic for a seed.
    decimator : str
        The :func:`decimate` method of the builtin route's coarsening step. ``"igl"``
        (shortest-edge collapse) leaves the most regular triangles; ``"fast_simplification"``
        is quicker but its quadric collapses leave uneven edges that the rounds only partly
        even out.

    Returns
    -------
    Mesh
        Oriented like the input (an inward-wound file mesh stays inward; see
        :func:`~napari_tissue_cartography.orient_outward`).
    """
    L = float(target_edge_length)
    if not np.isfinite(L) or L <= 0:
        raise InputError(f"target_edge_length: expected a positive µm value, got {target_edge_length!r}")
    if mesh.n_faces == 0:
        raise InputError("mesh: no faces to remesh")
    if mesh.uv is not None:
        warnings.warn("remesh_isotropic: the UV map is dropped (remeshing changes the triangulation)", stacklevel=2)
    area = float(face_areas(mesh.vertices, mesh.faces).sum())
    n_target = area / (np.sqrt(3) / 4 * L * L)
    if n_target > 2e7:
        raise InputError(
            f"target_edge_length: {L} µm would give about {n_target:.3g} faces for {area:.4g} µm²; "
            "pick a longer edge"
        )
    closed = not _boundary_vertex_mask(mesh.n_vertices, mesh.faces).any()
    sv_in = signed_volume(mesh.vertices, mesh.faces)
    if method == "pymeshlab":
        out = _remesh_pymeshlab(mesh, L, iterations)
    elif method == "gpytoolbox":
        out = _remesh_gpytoolbox(mesh, L, iterations)
    elif method == "builtin":
        out = _remesh_builtin(mesh, L, iterations, project, seed, decimator)
    else:
        raise InputError(f"method: expected 'builtin', 'pymeshlab' or 'gpytoolbox', got {method!r}")
    if closed and sv_in * signed_volume(out.vertices, out.faces) < 0:
        out = Mesh(out.vertices, out.faces[:, ::-1], name=mesh.name)
    return out


def _remesh_builtin(mesh: Mesh, L: float, iterations: int, project: bool, seed: int, decimator="igl") -> Mesh:
    import igl

    v0 = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    f0 = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    rng = np.random.default_rng(seed)
    area = float(face_areas(v0, f0).sum())
    target_faces = max(int(round(area / (np.sqrt(3) / 4 * L * L))), 8)
    v, f = v0, f0
    e = v[f[:, [1, 2, 0]]] - v[f]
    mean_edge = float(np.linalg.norm(e, axis=2).mean())
    # refine: midpoint subdivision keeps the geometry, each step halves the edges
    while mean_edge > 1.25 * L or len(f) < target_faces:
        v, f = igl.upsample(v, f, 1)
        mean_edge /= 2.0
    if len(f) > 1.02 * target_faces:
        m = decimate(Mesh(v, f), target_faces, method=decimator)
        v, f = m.vertices, m.faces
    tree = None
    if project:
        tree = igl.AABB()
        tree.init(v0, f0)
    for _ in range(int(iterations)):
        v, f, _n = _split_long(v, f, 4.0 / 3.0 * L)
        fixed = _boundary_vertex_mask(len(v), f)
        v, f, _n = _collapse_short(v, f, 0.8 * L, fixed, max_new=4.0 / 3.0 * L)
        fixed = np.concatenate([fixed, np.zeros(len(v) - len(fixed), dtype=bool)])
        for _k in range(2):
            f, _n = _flip_pass(v, f, rng, "valence")
        v = _tangential_relax(v, f, fixed)
        if tree is not None:
            _, _, v = tree.squared_distance(v0, f0, v)
    for _k in range(2):
        f, _n = _flip_pass(v, f, rng, "delaunay")
    v, f = _compact(v, f)
    return Mesh(v, f, name=mesh.name)


def _remesh_pymeshlab(mesh: Mesh, L: float, iterations: int) -> Mesh:
    try:
        import pymeshlab
    except ImportError as e:
        raise InputError("method='pymeshlab' needs the optional package pymeshlab (pip install pymeshlab)") from e
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=mesh.vertices, face_matrix=mesh.faces.astype(np.int32)))
    ms.meshing_isotropic_explicit_remeshing(
        iterations=int(iterations),
        targetlen=pymeshlab.PureValue(L) if hasattr(pymeshlab, "PureValue") else pymeshlab.AbsoluteValue(L),
        featuredeg=180,
        adaptive=False,
    )
    out = ms.current_mesh()
    return Mesh(out.vertex_matrix(), out.face_matrix(), name=mesh.name)


def _remesh_gpytoolbox(mesh: Mesh, L: float, iterations: int) -> Mesh:
    try:
        import gpytoolbox
    except ImportError as e:
        raise InputError("method='gpytoolbox' needs the optional package gpytoolbox (pip install gpytoolbox)") from e
    v, f = gpytoolbox.remesh_botsch(
        mesh.vertices.astype(np.float64), mesh.faces.astype(np.int32), i=int(iterations), h=L, project=True
    )
    return Mesh(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64), name=mesh.name)


# -- components and holes ------------------------------------------------------------------------


def remove_small_components(mesh: Mesh, min_faces: int = 0, min_area: float = 0.0) -> Mesh:
    """Drop connected components with fewer than ``min_faces`` faces or less than ``min_area`` µm².

    Raises
    ------
    InputError
        When no component is left.
    """
    n, lab = connected_components(mesh)
    if n <= 1 and min_faces <= mesh.n_faces:
        if n == 1 and min_area > 0 and face_areas(mesh.vertices, mesh.faces).sum() < min_area:
            raise InputError(f"min_area: the only component is smaller than {min_area} µm²")
        return mesh
    counts = np.bincount(lab, minlength=n)
    areas = np.bincount(lab, weights=face_areas(mesh.vertices, mesh.faces), minlength=n)
    keep = (counts >= min_faces) & (areas >= min_area)
    if not keep.any():
        raise InputError(
            f"min_faces/min_area: no component has >= {min_faces} faces and >= {min_area} µm² "
            f"(largest: {int(counts.max())} faces, {float(areas.max()):.4g} µm²)"
        )
    if keep.all():
        return mesh
    return submesh(mesh, keep[lab])


def fill_small_holes(mesh: Mesh, max_hole_edges: int = 50) -> Mesh:
    """Close boundary loops of at most ``max_hole_edges`` edges.

    Each loop gets a new vertex at its centroid and a fan of triangles (a 3-edge loop gets a
    single triangle), oriented like the surrounding faces. New faces have no UV (``-1`` in
    ``uv_faces`` when the mesh has a UV map).
    """
    loops = [lp for lp in boundary_loops(mesh.faces) if 3 <= len(lp) <= int(max_hole_edges)]
    if not loops:
        return mesh
    v = [mesh.vertices]
    new_faces = []
    nv = mesh.n_vertices
    for lp in loops:
        nxt = np.roll(lp, -1)
        if len(lp) == 3:
            new_faces.append(lp[::-1][None, :])
            continue
        c = nv
        nv += 1
        v.append(mesh.vertices[lp].mean(axis=0, keepdims=True))
        # boundary edge lp[i] -> lp[i+1] belongs to a face; the filling face runs it backwards
        new_faces.append(np.stack([nxt, lp, np.full(len(lp), c)], axis=1))
    nf = np.concatenate(new_faces).astype(np.int64)
    kw = {}
    if mesh.uv is not None:
        kw = dict(uv=mesh.uv, uv_faces=np.concatenate([mesh.uv_faces, np.full((len(nf), 3), -1)]))
    return Mesh(np.concatenate(v), np.concatenate([mesh.faces, nf]), name=mesh.name, **kw)


# -- quality -------------------------------------------------------------------------------------


def triangle_quality(vertices, faces, measure="radius_ratio") -> np.ndarray:
    """(F,) triangle quality in [0, 1], 1 for equilateral, 0 for degenerate.

    ``"radius_ratio"``: ``2 r / R`` (inradius over circumradius),
    ``(a+b-c)(b+c-a)(c+a-b) / (a b c)``; ``"area_edge"``: ``4 sqrt(3) A / (a² + b² + c²)``.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    a = np.linalg.norm(p1 - p2, axis=1)
    b = np.linalg.norm(p2 - p0, axis=1)
    c = np.linalg.norm(p0 - p1, axis=1)
    if measure == "radius_ratio":
        num = (a + b - c) * (b + c - a) * (c + a - b)
        den = a * b * c
        q = np.divide(num, den, out=np.zeros_like(num), where=den > 0)
    elif measure == "area_edge":
        area = 0.5 * np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1)
        den = a * a + b * b + c * c
        q = np.divide(4.0 * np.sqrt(3.0) * area, den, out=np.zeros_like(den), where=den > 0)
    else:
        raise InputError(f"measure: expected 'radius_ratio' or 'area_edge', got {measure!r}")
    return np.clip(q, 0.0, 1.0)


def mesh_quality(mesh: Mesh) -> dict:
    """A report of triangle shape, edge lengths and topology.

    Keys
    ----
    n_vertices, n_faces, n_edges, n_unreferenced_vertices
    quality_min, quality_mean, quality_p01, frac_quality_below_0_5
        Radius ratio ``2 r / R`` (1 equilateral, 0 degenerate), see :func:`triangle_quality`.
    edge_min, edge_mean, edge_max, edge_std : µm
    n_degenerate_faces : faces of (near) zero area
    edge_manifold, vertex_manifold : bool; n_nonmanifold_edges (> 2 faces),
    n_nonmanifold_vertices (faces around a vertex not one fan)
    n_components, n_boundary_loops, n_boundary_edges, closed
    euler_characteristic : V - E + F (referenced vertices)
    genus : ``(2 C - B - chi) / 2`` summed over components (C components, B boundary loops);
        exact for an orientable manifold
    oriented : every interior edge is used once in each direction
    signed_volume : µm³; outward : signed volume > 0 (meaningful for closed meshes)
    area : µm²
    """
    v, f = mesh.vertices, mesh.faces
    nv_all, nf = len(v), len(f)
    used = np.zeros(nv_all, dtype=bool)
    used[f.ravel()] = True
    nv = int(used.sum())
    rep: dict = dict(n_vertices=nv_all, n_faces=nf, n_unreferenced_vertices=int(nv_all - nv))
    if nf == 0:
        rep.update(n_edges=0, closed=False, n_components=0)
        return rep
    he0 = f.reshape(-1)
    he1 = f[:, [1, 2, 0]].reshape(-1)
    key = np.minimum(he0, he1) * nv_all + np.maximum(he0, he1)
    uk, cnt = np.unique(key, return_counts=True)
    dkey = he0 * nv_all + he1
    n_dup_directed = len(dkey) - len(np.unique(dkey))
    q = triangle_quality(v, f)
    a_ = uk // nv_all
    b_ = uk % nv_all
    el = np.linalg.norm(v[a_] - v[b_], axis=1)
    fa = face_areas(v, f)
    n_comp, _ = connected_components(mesh)
    n_bedges = int((cnt == 1).sum())
    n_loops = len(boundary_loops(f)) if n_bedges else 0
    chi = nv - len(uk) + nf
    import igl

    vm = igl.is_vertex_manifold(f)
    n_nm_v = int((~np.asarray(vm, dtype=bool))[used].sum())
    sv = signed_volume(v, f)
    rep.update(
        n_edges=int(len(uk)),
        quality_min=float(q.min()),
        quality_mean=float(q.mean()),
        quality_p01=float(np.quantile(q, 0.01)),
        frac_quality_below_0_5=float((q < 0.5).mean()),
        edge_min=float(el.min()),
        edge_mean=float(el.mean()),
        edge_max=float(el.max()),
        edge_std=float(el.std()),
        n_degenerate_faces=int((fa <= 1e-12 * max(float(el.mean()) ** 2, 1e-300)).sum()),
        n_nonmanifold_edges=int((cnt > 2).sum()),
        edge_manifold=bool((cnt <= 2).all()),
        n_nonmanifold_vertices=n_nm_v,
        vertex_manifold=n_nm_v == 0,
        n_components=int(n_comp),
        n_boundary_edges=n_bedges,
        n_boundary_loops=int(n_loops),
        closed=n_bedges == 0,
        euler_characteristic=int(chi),
        genus=float((2 * n_comp - n_loops - chi) / 2.0),
        oriented=n_dup_directed == 0,
        signed_volume=float(sv),
        outward=bool(sv > 0),
        area=float(fa.sum()),
    )
    if rep["genus"] == int(rep["genus"]):
        rep["genus"] = int(rep["genus"])
    return rep
