"""Helpers every UV-map family shares: argument checks, the topology gate, normalisation into
the unit square, principal frames, charts and the mirror fix.

Coordinates follow ``docs/conventions.md``: vertices µm in (Z, Y, X) order, UVs in the unit
square with ``v`` going up.
"""

from __future__ import annotations

import numbers

import numpy as np

from .._geometry import (
    chain_loops,
    edge_keys,
    face_areas,
    face_components,
    signed_uv_area,
    topology,
    unique_edges,
)
from ..errors import ComputationError, InputError
from ..mesh import check_mesh
from ..types import Mesh

DISK_METHODS = ("harmonic", "lscm", "arap", "slim")
#: boundary choices of a disk map (``"free"`` for LSCM, ARAP and SLIM only)
DISK_BOUNDARIES = ("free", "circle", "square")


# ------------------------------------------------------------------------------------------
# argument checks
# ------------------------------------------------------------------------------------------
def check_uv_mesh(mesh, what: str) -> Mesh:
    """``mesh`` if it is a :class:`Mesh` with faces, finite vertices and faces in range.

    :class:`Mesh` validates its arrays when it is made, but they are plain attributes: this
    catches a mesh edited in place (``mesh.faces = ...``) before an index error or a NaN
    reaches a solver. ``what`` names the argument (``"uv_disk: mesh"``).
    """
    mesh = check_mesh(mesh, what)
    v = np.asarray(mesh.vertices)
    f = np.asarray(mesh.faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise InputError(f"{what}.vertices: expected shape (V, 3) µm (Z, Y, X), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise InputError(f"{what}.faces: expected (F, 3) integer vertex indices, got {f.shape} {f.dtype}")
    if f.min() < 0 or f.max() >= len(v):
        bad = int(np.argmax(np.any((f < 0) | (f >= len(v)), axis=1)))
        raise InputError(f"{what}.faces: face {bad} {f[bad].tolist()} indexes outside the {len(v)} vertices")
    fin = np.isfinite(v).all(axis=1)
    if not fin.all():
        bad = int(np.argmin(fin))
        raise InputError(f"{what}.vertices: vertex {bad} has a non-finite coordinate {v[bad].tolist()}")
    if mesh.uv is not None:
        uv = np.asarray(mesh.uv)
        uvf = np.asarray(mesh.uv_faces)
        if uvf.shape != f.shape or (uvf.size and (uvf.min() < -1 or uvf.max() >= len(uv))):
            raise InputError(f"{what}.uv_faces: expected ({len(f)}, 3) indices into the {len(uv)} UVs (-1: no UV)")
        if not np.isfinite(uv).all():
            raise InputError(f"{what}.uv: non-finite UV coordinates")
    return mesh


def check_margin(margin, what: str) -> float:
    """The margin as a float in [0, 0.5) (UV units), else an InputError naming it."""
    if isinstance(margin, bool) or not isinstance(margin, numbers.Real) or not 0 <= float(margin) < 0.5:
        raise InputError(f"{what}: margin must be a number in [0, 0.5) (UV units), got {margin!r}")
    return float(margin)


def check_int(value, name: str, what: str, minimum: int = 0) -> int:
    """``value`` as an int >= ``minimum`` (integral floats such as 20.0 pass), else an
    InputError naming ``name``."""
    ok = not isinstance(value, bool) and isinstance(value, numbers.Real)
    if ok:
        x = float(value)
        ok = np.isfinite(x) and x == int(x) and int(x) >= minimum
    if not ok:
        raise InputError(f"{what}: {name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_real(value, name: str, what: str) -> float:
    """``value`` as a finite float, else an InputError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not np.isfinite(float(value)):
        raise InputError(f"{what}: {name} must be a finite number, got {value!r}")
    return float(value)


def as_axis(axis, name: str = "axis") -> np.ndarray:
    """A unit (Z, Y, X) vector from an axis index (0 Z, 1 Y, 2 X) or a 3-vector."""
    if np.ndim(axis) == 0 and axis is not None:
        try:
            k = float(axis)
        except (TypeError, ValueError):
            k = None
        if isinstance(axis, bool) or k not in (0, 1, 2):
            raise InputError(f"{name}: expected 0 (Z), 1 (Y), 2 (X) or a 3-vector, got {axis!r}")
        a = np.zeros(3)
        a[int(k)] = 1.0
        return a
    try:
        a = np.asarray(axis, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != (3,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) == 0:
        raise InputError(f"{name}: expected a non-zero (Z, Y, X) vector or an axis index, got {axis!r}")
    return a / np.linalg.norm(a)


# ------------------------------------------------------------------------------------------
# topology gate
# ------------------------------------------------------------------------------------------
def require_topology(faces, n_vertices: int, what: str, consistent: bool = True) -> dict:
    """:func:`.._geometry.topology`, raising an InputError for what no UV map accepts:
    no faces, a face repeating a vertex, a non-manifold edge or vertex and (with
    ``consistent``) an inconsistent winding, which would otherwise surface later as a
    confusing "not a disk" or "not a tube"."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(f) == 0:
        raise InputError(f"{what}: the mesh has no faces")
    top = topology(f, n_vertices)
    if len(top["degenerate_faces"]):
        raise InputError(f"{what}: face {int(top['degenerate_faces'][0])} repeats a vertex (degenerate connectivity)")
    nme = top["non_manifold_edges"]
    if len(nme):
        a, b = (int(x) for x in nme[0])
        n_on = int(np.sum(np.isin(f, (a, b)).sum(axis=1) == 2))
        raise InputError(
            f"{what}: non-manifold edge ({a}, {b}) is shared by {n_on} faces; a UV map needs an "
            "edge-manifold surface (at most 2 faces per edge)"
        )
    if len(top["non_manifold_vertices"]):
        raise InputError(
            f"{what}: vertex {int(top['non_manifold_vertices'][0])} is non-manifold (its faces form several "
            "fans, e.g. two surfaces touching at a point); split it or remove the faces first"
        )
    if consistent and not top["consistent"]:
        raise InputError(
            f"{what}: the faces' winding is inconsistent (an edge is used twice in the same direction by "
            "its two faces); fix it with ntc.mesh.orient_consistently (or ntc.orient_outward) first"
        )
    return top


def require_area(vertices: np.ndarray, faces: np.ndarray, what: str) -> float:
    """The mesh's 3D area (µm²), or an InputError when every face is degenerate (zero area:
    the map, its normals and its principal axes are undefined)."""
    a = face_areas(vertices, faces)
    total = float(a.sum())
    ext = float(np.ptp(vertices[np.unique(faces)], axis=0).max()) if len(faces) else 0.0
    # relative to the extent: rounding leaves ~1e-16 ext² on flat slivers
    if not total > 1e-12 * max(ext, 1e-300) ** 2:
        raise InputError(
            f"{what}: the surface has zero area ({len(faces)} faces, all degenerate: collinear or "
            "coincident corners); there is no surface to parametrise"
        )
    return total


def cut_topology(faces, n_vertices: int) -> dict:
    """``euler``, ``n_boundary_loops`` and ``n_components`` of a mesh cut from a checked one
    (manifold and consistent by construction): the part of :func:`.._geometry.topology` a
    cut needs, without its vertex-manifold test (libigl's, about 5x the rest on 40k faces)."""
    f = np.asarray(faces, dtype=np.int64)
    a, b = f.ravel(), f[:, [1, 2, 0]].ravel()
    _, inv, cnt = np.unique(edge_keys(a, b, n_vertices), return_inverse=True, return_counts=True)
    once = cnt[inv.ravel()] == 1
    n_used = int(np.count_nonzero(np.bincount(f.ravel(), minlength=n_vertices)))
    return dict(
        euler=n_used - len(cnt) + len(f),
        n_boundary_loops=len(chain_loops(np.stack([a[once], b[once]], axis=1), n_vertices)),
        n_components=face_components(f, n_vertices)[0],
    )


# ------------------------------------------------------------------------------------------
# graphs, frames, charts
# ------------------------------------------------------------------------------------------
def edge_graph(vertices: np.ndarray, faces: np.ndarray):
    """Symmetric CSR graph of the mesh edges weighted by their 3D length (µm), for
    :func:`scipy.sparse.csgraph.dijkstra`."""
    import scipy.sparse as sp

    n = len(vertices)
    e = unique_edges(faces, n)
    w = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    # zero-length edges would vanish from a sparse matrix: keep them with a tiny weight
    w = np.maximum(w, 1e-12)
    i = np.concatenate([e[:, 0], e[:, 1]])
    j = np.concatenate([e[:, 1], e[:, 0]])
    return sp.csr_matrix((np.concatenate([w, w]), (i, j)), shape=(n, n))


def principal_frame(vertices: np.ndarray, faces: np.ndarray):
    """Area-weighted centroid and principal axes (columns, largest variance first)."""
    a = face_areas(vertices, faces)
    cen = vertices[faces].mean(axis=1)
    w = a / max(a.sum(), 1e-300)
    c = (w[:, None] * cen).sum(axis=0)
    d = cen - c
    cov = (w[:, None, None] * d[:, :, None] * d[:, None, :]).sum(axis=0)
    evals, evecs = np.linalg.eigh(cov)
    evecs = evecs[:, ::-1]
    # a deterministic sign: the largest component of each axis is positive
    big = evecs[np.argmax(np.abs(evecs), axis=0), np.arange(3)]
    return c, evecs * np.sign(big)


def orthonormal_frame(axis: np.ndarray):
    """Unit vectors e1, e2 with (e1, e2, axis) right-handed."""
    a = axis / np.linalg.norm(axis)
    t = np.zeros(3)
    t[int(np.argmin(np.abs(a)))] = 1.0
    e1 = np.cross(t, a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    return e1, e2


def uv_charts(uv_faces: np.ndarray, n_uv: int) -> tuple[int, np.ndarray]:
    """Charts (connected components of faces sharing UV vertices) of a UV map."""
    return face_components(uv_faces, n_uv)


def fix_mirror(uv: np.ndarray, uv_faces: np.ndarray, per_chart: bool = False) -> np.ndarray:
    """Mirror u (of each chart, within its box) when its area-weighted orientation is negative."""
    uv = uv.copy()
    sa = signed_uv_area(uv, uv_faces)
    if not per_chart:
        if sa.sum() < 0:
            uv[:, 0] = -uv[:, 0]
        return uv
    n, lab = uv_charts(uv_faces, len(uv))
    tot = np.bincount(lab, weights=sa, minlength=n)
    for c in np.flatnonzero(tot < 0):
        idx = np.unique(uv_faces[lab == c])
        lo, hi = uv[idx, 0].min(), uv[idx, 0].max()
        uv[idx, 0] = lo + hi - uv[idx, 0]
    return uv


def require_finite_uv(uv, what: str, step: str) -> np.ndarray:
    """``uv`` as float64, or a ComputationError when the solver returned non-finite values."""
    uv = np.asarray(uv, dtype=np.float64)
    if not np.all(np.isfinite(uv)):
        raise ComputationError(
            f"{what}: the {step} produced non-finite UVs (degenerate triangles, or a singular system)"
        )
    return uv


def with_uv(mesh: Mesh, uv: np.ndarray, uv_faces: np.ndarray) -> Mesh:
    return mesh.copy(uv=np.asarray(uv, np.float64), uv_faces=np.asarray(uv_faces, np.int64))


# ------------------------------------------------------------------------------------------
# normalisation into the unit square
# ------------------------------------------------------------------------------------------
def normalize_uv(uv, margin: float = 0.0):
    """Fit UV coordinates into the unit square, keeping the aspect ratio, centred.

    Parameters
    ----------
    uv : (T, 2) array_like or Mesh
        UV coordinates (any scale), or a mesh whose ``uv`` is normalised (faces in use only).
    margin : float
        Empty border on each side, in UV units (0 <= margin < 0.5).

    Returns
    -------
    (T, 2) float64 array, or a new Mesh when a Mesh was given.
    """
    margin = check_margin(margin, "normalize_uv")
    if isinstance(uv, Mesh):
        if uv.uv is None:
            raise InputError("normalize_uv: mesh has no UV map")
        uvf = uv.uv_faces
        used = np.unique(uvf[uvf >= 0])
        new = uv.uv.copy()
        new[used] = normalize(uv.uv[used], margin)
        return uv.copy(uv=new, uv_faces=uvf.copy())
    try:
        arr = np.asarray(uv, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"normalize_uv: uv must be a (T, 2) array of numbers, got {type(uv).__name__}") from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"normalize_uv: uv must be (T, 2), got shape {arr.shape}")
    return normalize(arr, margin)


def normalize(uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
    if len(uv) == 0:
        return uv.copy()
    if not np.all(np.isfinite(uv)):
        raise InputError("normalize_uv: uv has non-finite coordinates")
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    ext = float((hi - lo).max())
    if ext <= 0:
        raise InputError("normalize_uv: all UV coordinates coincide (zero extent)")
    s = (1.0 - 2 * margin) / ext
    out = (uv - (lo + hi) / 2) * s + 0.5
    return np.clip(out, 0.0, 1.0)  # clip only rounding (1 + 1e-16)


def normalize_used(uv: np.ndarray, faces: np.ndarray, margin: float) -> np.ndarray:
    """Normalise the rows ``faces`` use; unreferenced rows (vertices no face uses) get 0 so
    that a stray vertex does not shrink the map."""
    used = np.unique(faces)
    if len(used) == len(uv):
        return normalize(uv, margin)
    out = np.zeros_like(uv, dtype=np.float64)
    out[used] = normalize(uv[used], margin)
    return out


def as_vertex_indices(values, name: str, what: str, n_vertices: int) -> np.ndarray:
    """``values`` as a flat int64 array of vertex indices in ``[0, n_vertices)``, else an
    InputError naming ``name`` (non-integral, non-finite or out-of-range entries)."""
    try:
        a = np.asarray(values).reshape(-1)
        if a.dtype == bool or not (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)):
            raise TypeError
    except (TypeError, ValueError):
        raise InputError(f"{what}: {name} must be vertex indices (integers), got {values!r}") from None
    if np.issubdtype(a.dtype, np.floating) and a.size and (not np.all(np.isfinite(a)) or np.any(a != np.round(a))):
        raise InputError(f"{what}: {name} must be whole vertex indices, got {values!r}")
    a = a.astype(np.int64)
    if a.size and (a.min() < 0 or a.max() >= n_vertices):
        raise InputError(f"{what}: {name} index out of range [0, {n_vertices})")
    return a
