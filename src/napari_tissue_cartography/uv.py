"""UV maps: computed parametrisations, seams and cuts, and the quality of a map.

Every function here is pure: it returns a new :class:`~napari_tissue_cartography.types.Mesh`
with ``uv`` and ``uv_faces`` set and leaves ``vertices`` and ``faces`` of the input as they
are. A seam (a cut through a closed surface, the wrap of a cylindrical map, a chart border)
never changes ``faces``: it is expressed through ``uv_faces``, where a vertex on the seam has
several UV copies.

Every map is normalised into the unit square with its aspect ratio kept (physical
proportions: a cylinder of radius r and length L becomes a 2πr : L rectangle), centred.

Orientation. Disk, seam and tube maps are counter-clockwise in UV for the faces' winding, so
a mesh oriented outward (see :func:`~napari_tissue_cartography.mesh.orient_outward`) is seen
from outside. Axis-aligned projections follow the image convention (u along the image
columns, v up), like napari shows the volume. Cylindrical and spherical maps are seen from
outside the axis whatever the winding. Mirrored maps are legal everywhere;
:func:`uv_quality` counts flipped triangles relative to the majority orientation.

Maps
----
- :func:`uv_disk`: a disk-topology surface (one boundary loop) with libigl: harmonic (boundary
  on a circle), LSCM, ARAP or SLIM;
- :func:`uv_from_seam`: a closed genus-0 surface cut open along a vertex path
  (:func:`geodesic_path` through points snapped with :func:`closest_vertices`, or between
  the :func:`principal_poles`), then
  :func:`uv_disk`; the cut itself is :func:`cut_along_path`;
- :func:`uv_tube`: a tube (two boundary loops, or closed with two caps) to a rectangle;
- :func:`uv_axis`, :func:`uv_cylindrical`, :func:`uv_spherical`: the projections of btc's
  Blender workflow (view / cylinder / sphere projection), with proper seams and poles;
- :func:`uv_atlas`: an automatic multi-chart atlas with xatlas, or packing of existing charts.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components as _cc
from scipy.sparse.csgraph import dijkstra

from ._geometry import chain_loops as _chain_loops
from .mesh import boundary_loops, compact_faces, face_areas
from .mesh import check_mesh as _check_mesh
from .mesh import edge_keys as _edge_key
from .errors import InputError
from .types import Mesh

__all__ = [
    "uv_quality",
    "face_to_vertex",
    "normalize_uv",
    "uv_disk",
    "closest_vertices",
    "principal_poles",
    "geodesic_path",
    "cut_along_path",
    "uv_from_seam",
    "uv_tube",
    "uv_axis",
    "uv_cylindrical",
    "uv_spherical",
    "uv_atlas",
]

#: above this many faces :func:`uv_atlas` warns that xatlas will be slow (minutes)
ATLAS_WARN_FACES = 60_000

_DISK_METHODS = ("harmonic", "lscm", "arap", "slim")


# ------------------------------------------------------------------------------------------
# small geometry helpers
# ------------------------------------------------------------------------------------------
def _signed_uv_area(uv: np.ndarray, uv_faces: np.ndarray) -> np.ndarray:
    """(F,) signed UV area, positive for counter-clockwise corners (u right, v up)."""
    a, b, c = uv[uv_faces[:, 0]], uv[uv_faces[:, 1]], uv[uv_faces[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def _unique_edges(faces: np.ndarray, n_vertices: int | None = None) -> np.ndarray:
    """(E, 2) undirected edges (smaller index first), sorted."""
    f = np.asarray(faces, dtype=np.int64)
    n = int(f.max()) + 1 if n_vertices is None else n_vertices
    k = np.unique(_edge_key(f.ravel(), f[:, [1, 2, 0]].ravel(), n))
    return np.stack([k // n, k % n], axis=1)


def _edge_graph(vertices: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    """Symmetric sparse graph of the mesh edges weighted by their 3D length (µm)."""
    e = _unique_edges(faces, len(vertices))
    w = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    # zero-length edges would vanish from a sparse matrix: keep them with a tiny weight
    w = np.maximum(w, 1e-12)
    n = len(vertices)
    g = sp.coo_matrix((np.concatenate([w, w]), (np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]]))), shape=(n, n))
    return g.tocsr()


def _face_components(faces: np.ndarray, n_vertices: int) -> tuple[int, np.ndarray]:
    """Connected components of faces sharing a vertex: (count, (F,) label 0..count-1)."""
    f = np.asarray(faces, dtype=np.int64)
    if len(f) == 0:
        return 0, np.zeros(0, np.int64)
    i = np.concatenate([f[:, 0], f[:, 1]])
    j = np.concatenate([f[:, 1], f[:, 2]])
    g = sp.coo_matrix((np.ones(len(i), np.int8), (i, j)), shape=(n_vertices, n_vertices))
    _, vlab = _cc(g, directed=False)
    uniq, lab = np.unique(vlab[f[:, 0]], return_inverse=True)
    return len(uniq), lab.astype(np.int64)


def _topology(faces: np.ndarray, n_vertices: int, what: str = "mesh", check_vertices: bool = True) -> dict:
    """Counts that decide which maps apply; raises on non-manifold input.

    ``check_vertices=False`` skips the vertex-manifold test (0.1 s on 40k faces) for meshes
    derived from an already checked one.
    """
    f = np.asarray(faces, dtype=np.int64)
    if len(f) == 0:
        raise InputError(f"{what}: the mesh has no faces")
    a = f.ravel()
    b = f[:, [1, 2, 0]].ravel()
    if np.any(a == b):
        bad = int(np.argmax(a == b) // 3)
        raise InputError(f"{what}: face {bad} repeats a vertex (degenerate connectivity)")
    key = _edge_key(a, b, n_vertices)
    uk, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    if np.any(cnt > 2):
        k = int(uk[np.argmax(cnt > 2)])
        raise InputError(
            f"{what}: non-manifold edge ({k // n_vertices}, {k % n_vertices}) is shared by "
            f"{int(cnt.max())} faces; a UV map needs an edge-manifold surface (at most 2 faces per edge)"
        )
    # an interior edge used twice in the same direction: inconsistent winding
    two = cnt[inv] == 2
    fwd = np.bincount(inv[two], weights=(a[two] < b[two]).astype(float), minlength=len(uk))
    consistent = bool(np.all(fwd[cnt == 2] == 1))
    used = np.unique(f)
    import igl

    vm = igl.is_vertex_manifold(f) if check_vertices else np.ones(n_vertices, bool)
    if not np.all(vm[used]):
        bad = int(used[np.argmax(~vm[used])])
        raise InputError(
            f"{what}: vertex {bad} is non-manifold (its faces form several fans, e.g. two "
            "surfaces touching at a point); split it or remove the faces first"
        )
    n_comp, _ = _face_components(f, n_vertices)
    one = cnt[inv] == 1
    loops = _chain_loops(np.stack([a[one], b[one]], axis=1), n_vertices)
    chi = len(used) - len(uk) + len(f)
    return dict(euler=int(chi), loops=loops, n_components=int(n_comp), consistent=consistent)


def _principal_frame(vertices: np.ndarray, faces: np.ndarray):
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


def _orthonormal_frame(axis: np.ndarray):
    """Unit vectors e1, e2 with (e1, e2, axis) right-handed."""
    a = axis / np.linalg.norm(axis)
    t = np.zeros(3)
    t[int(np.argmin(np.abs(a)))] = 1.0
    e1 = np.cross(t, a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    return e1, e2


def _as_axis(axis, name="axis") -> np.ndarray:
    if isinstance(axis, (int, np.integer)) or (np.ndim(axis) == 0 and axis is not None):
        k = int(axis)
        if k not in (0, 1, 2):
            raise InputError(f"{name}: expected 0 (Z), 1 (Y), 2 (X) or a 3-vector, got {axis!r}")
        a = np.zeros(3)
        a[k] = 1.0
        return a
    a = np.asarray(axis, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) == 0:
        raise InputError(f"{name}: expected a non-zero (Z, Y, X) vector or an axis index, got {axis!r}")
    return a / np.linalg.norm(a)


def _uv_charts(uv_faces: np.ndarray, n_uv: int) -> tuple[int, np.ndarray]:
    """Charts (connected components of faces sharing UV vertices) of a UV map."""
    return _face_components(uv_faces, n_uv)


def _fix_mirror(uv: np.ndarray, uv_faces: np.ndarray, per_chart: bool = False) -> np.ndarray:
    """Mirror u (of each chart, within its box) when its area-weighted orientation is negative."""
    uv = uv.copy()
    sa = _signed_uv_area(uv, uv_faces)
    if not per_chart:
        if sa.sum() < 0:
            uv[:, 0] = -uv[:, 0]
        return uv
    n, lab = _uv_charts(uv_faces, len(uv))
    tot = np.bincount(lab, weights=sa, minlength=n)
    for c in np.flatnonzero(tot < 0):
        idx = np.unique(uv_faces[lab == c])
        lo, hi = uv[idx, 0].min(), uv[idx, 0].max()
        uv[idx, 0] = lo + hi - uv[idx, 0]
    return uv


def _with_uv(mesh: Mesh, uv: np.ndarray, uv_faces: np.ndarray) -> Mesh:
    return mesh.copy(uv=np.asarray(uv, np.float64), uv_faces=np.asarray(uv_faces, np.int64))


# ------------------------------------------------------------------------------------------
# quality
# ------------------------------------------------------------------------------------------
def uv_quality(mesh: Mesh) -> dict:
    """Distortion of a UV map: area, angle (conformal) and flipped triangles.

    Per face the Jacobian ``J`` of the affine map from the 3D triangle (in its own plane,
    µm) to the UV triangle has singular values ``σ1 >= σ2``.

    * Angle distortion: the quasi-conformal ratio ``σ1 / σ2`` (1 for a conformal face, the
      stretch ratio for an affine stretch).
    * Area distortion: ``log(r)`` with ``r = (A_uv / ΣA_uv) / (A_3d / ΣA_3d)``, the ratio of
      the face's share of the UV area to its share of the 3D area. 0 means the face keeps its
      share; ``+log 2`` means it takes twice its share of UV pixels. A global scale does
      not count.
    * Flipped: the UV orientation disagrees with the majority (by 3D area) of the faces;
      a consistently mirrored map has no flipped triangles.

    Faces without UV (``uv_faces == -1``) and faces of zero 3D area get NaN (and are never
    flipped); they are left out of the statistics.

    Parameters
    ----------
    mesh : Mesh
        With ``uv`` and ``uv_faces``.

    Returns
    -------
    dict
        Scalars: ``n_faces``, ``n_faces_without_uv``, ``n_flipped``, ``n_degenerate_uv``
        (UV area 0), ``mirrored`` (majority clockwise in UV), ``area_log_mean``,
        ``area_log_std``, ``area_log_min``, ``area_log_max`` (unweighted over faces),
        ``area_log_abs_mean`` (3D-area weighted mean of ``|log r|``),
        ``conformal_mean`` (3D-area weighted), ``conformal_p95``, ``conformal_max``,
        ``uv_per_um`` (UV units per µm: ``sqrt(ΣA_uv / ΣA_3d)``), ``n_charts``,
        ``n_uv_boundary_loops``, ``n_uv_outside`` (UV rows in use outside [0, 1]²).
        Per-face arrays (F,): ``area_distortion_per_face`` (``log r``),
        ``area_ratio_per_face`` (``r``), ``conformal_distortion_per_face`` (``σ1/σ2``),
        ``flipped`` (bool). Use :func:`face_to_vertex` to colour vertices.
    """
    mesh = _check_mesh(mesh, "uv_quality: mesh")
    if mesh.uv is None:
        raise InputError("uv_quality: mesh has no UV map (uv is None); compute one with ntc.uv_disk / uv_atlas / ...")
    F = mesh.n_faces
    has = np.all(mesh.uv_faces >= 0, axis=1)
    v = mesh.vertices
    f = mesh.faces[has]
    uvf = mesh.uv_faces[has]
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    e1, e2 = b - a, c - a
    l1 = np.linalg.norm(e1, axis=1)
    area3 = 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)
    ok3 = (area3 > 0) & (l1 > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        t1 = e1 / l1[:, None]
        x2 = np.einsum("ij,ij->i", e2, t1)
        y2 = 2 * area3 / l1  # height of c over edge ab, > 0
        uv = mesh.uv
        q1 = uv[uvf[:, 1]] - uv[uvf[:, 0]]
        q2 = uv[uvf[:, 2]] - uv[uvf[:, 0]]
        # J maps the local 3D edge frame (l1, 0), (x2, y2) onto q1, q2: J = Q P^-1
        j00 = q1[:, 0] / l1
        j10 = q1[:, 1] / l1
        j01 = (q2[:, 0] - j00 * x2) / y2
        j11 = (q2[:, 1] - j10 * x2) / y2
        s_plus = 0.5 * np.hypot(j00 + j11, j10 - j01)
        s_minus = 0.5 * np.hypot(j00 - j11, j10 + j01)
        sig1 = s_plus + s_minus
        sig2 = np.abs(s_plus - s_minus)
        conf = sig1 / sig2
    suv = _signed_uv_area(uv, uvf)
    auv = np.abs(suv)
    okv = ok3 & np.isfinite(suv)
    tot3 = area3[okv].sum()
    totuv = auv[okv].sum()
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = (auv / totuv) / (area3 / tot3)
        logr = np.log(ratio)
    # majority orientation by 3D area; zero-area UV faces are degenerate, not flipped
    pos = area3[okv & (suv > 0)].sum()
    neg = area3[okv & (suv < 0)].sum()
    mirrored = bool(neg > pos)
    flipped_sub = okv & ((suv > 0) if mirrored else (suv < 0))
    degenerate = okv & (suv == 0)

    def full(x, fill=np.nan, dtype=np.float64):
        out = np.full(F, fill, dtype=dtype)
        out[has] = x
        return out

    conf = np.where(okv & ~degenerate, conf, np.inf)
    conf = np.where(okv, conf, np.nan)
    logr = np.where(okv, logr, np.nan)
    ratio = np.where(okv, ratio, np.nan)
    fin_l = np.isfinite(logr)
    fin_c = np.isfinite(conf)
    w = area3[fin_l]

    def stat(fn, x, default=np.nan):
        return float(fn(x)) if len(x) else default

    used = np.unique(uvf)
    uvu = uv[used]
    n_charts = _uv_charts(uvf, len(uv))[0] if len(uvf) else 0
    out = dict(
        n_faces=int(F),
        n_faces_without_uv=int((~has).sum()),
        n_flipped=int(flipped_sub.sum()),
        n_degenerate_uv=int(degenerate.sum()),
        mirrored=mirrored,
        area_log_mean=stat(np.mean, logr[fin_l]),
        area_log_std=stat(np.std, logr[fin_l]),
        area_log_min=stat(np.min, logr[fin_l]),
        area_log_max=stat(np.max, logr[fin_l]),
        area_log_abs_mean=float((np.abs(logr[fin_l]) * w).sum() / w.sum()) if w.sum() > 0 else np.nan,
        conformal_mean=float((conf[fin_c] * area3[fin_c]).sum() / area3[fin_c].sum()) if fin_c.any() else np.nan,
        conformal_p95=stat(lambda x: np.percentile(x, 95, method="higher"), conf[okv]) if okv.any() else np.nan,
        conformal_max=stat(np.max, conf[okv]),
        uv_per_um=float(np.sqrt(totuv / tot3)) if tot3 > 0 else np.nan,
        n_charts=int(n_charts),
        n_uv_boundary_loops=len(boundary_loops(uvf, len(uv))) if len(uvf) else 0,
        n_uv_outside=int(np.sum(np.any((uvu < 0) | (uvu > 1), axis=1))),
        area_distortion_per_face=full(logr),
        area_ratio_per_face=full(ratio),
        conformal_distortion_per_face=full(conf),
        flipped=full(flipped_sub, False, bool),
    )
    return out


def face_to_vertex(mesh: Mesh, per_face) -> np.ndarray:
    """Average a per-face quantity onto the vertices, weighted by 3D face area.

    NaN faces are ignored; a vertex whose faces are all NaN gets NaN.

    Parameters
    ----------
    mesh : Mesh
    per_face : (F,) or (F, K) array_like

    Returns
    -------
    (V,) or (V, K) float64
    """
    x = np.asarray(per_face, dtype=np.float64)
    if x.shape[:1] != (mesh.n_faces,):
        raise InputError(f"face_to_vertex: per_face has {x.shape[:1]} rows, expected {mesh.n_faces} (one per face)")
    x2 = x.reshape(mesh.n_faces, -1)
    a = face_areas(mesh.vertices, mesh.faces)
    out = np.empty((mesh.n_vertices, x2.shape[1]))
    idx = mesh.faces.ravel()
    for k in range(x2.shape[1]):
        ok = np.isfinite(x2[:, k])
        w = np.where(ok, a, 0.0)
        num = np.bincount(idx, weights=np.repeat(np.where(ok, x2[:, k], 0.0) * w, 3), minlength=mesh.n_vertices)
        den = np.bincount(idx, weights=np.repeat(w, 3), minlength=mesh.n_vertices)
        # a vertex with only zero-area faces: plain mean of its finite faces
        cnt = np.bincount(idx, weights=np.repeat(ok.astype(float), 3), minlength=mesh.n_vertices)
        num0 = np.bincount(idx, weights=np.repeat(np.where(ok, x2[:, k], 0.0), 3), minlength=mesh.n_vertices)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[:, k] = np.where(den > 0, num / den, np.where(cnt > 0, num0 / cnt, np.nan))
    return out.reshape((mesh.n_vertices,) + x.shape[1:])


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
    if not 0 <= margin < 0.5:
        raise InputError(f"normalize_uv: margin must be in [0, 0.5), got {margin!r}")
    if isinstance(uv, Mesh):
        if uv.uv is None:
            raise InputError("normalize_uv: mesh has no UV map")
        uvf = uv.uv_faces
        used = np.unique(uvf[uvf >= 0])
        new = uv.uv.copy()
        new[used] = _normalize(uv.uv[used], margin)
        return uv.copy(uv=new, uv_faces=uvf.copy())
    arr = np.asarray(uv, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"normalize_uv: uv must be (T, 2), got shape {arr.shape}")
    return _normalize(arr, margin)


def _normalize(uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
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


# ------------------------------------------------------------------------------------------
# disk maps
# ------------------------------------------------------------------------------------------
def _disk_param(V: np.ndarray, F: np.ndarray, method: str, boundary: str, n_iter: int, what: str) -> np.ndarray:
    """UV of a compact disk mesh (every vertex used, one boundary loop), raw scale."""
    import igl

    bnd = boundary_loops(F, len(V))[0]  # in face winding order: the disk lies to its left
    # the circle gets the 3D perimeter's radius so that every method has a physical scale
    perim = np.linalg.norm(V[bnd] - V[np.roll(bnd, -1)], axis=1).sum()
    radius = perim / (2 * np.pi)
    circle = igl.map_vertices_to_circle(np.asfortranarray(V), bnd.astype(np.int32)) * radius
    circle = np.ascontiguousarray(circle)
    if method == "harmonic":
        if boundary != "circle":
            raise InputError(f"{what}: method='harmonic' needs boundary='circle' (a free boundary is 'lscm', 'arap' or 'slim')")
        uv = igl.harmonic(V, F, bnd, circle, 1)
    elif method == "lscm":
        if boundary == "circle":
            b, bc = bnd, circle
        else:
            # two pinned boundary vertices far apart fix translation, rotation and scale
            d = np.linalg.norm(V[bnd] - V[bnd[0]], axis=1)
            j = int(np.argmax(d))
            b = np.array([bnd[0], bnd[j]], np.int64)
            bc = np.array([[0.0, 0.0], [d[j], 0.0]])
        uv, _ = igl.lscm(V, F, b, bc)
    else:
        init = igl.harmonic(V, F, bnd, circle, 1)
        if method == "arap":
            if boundary == "free":
                # start at the 3D area: the local-global iterations then only fix shapes
                a_uv = np.abs(_signed_uv_area(init, F)).sum()
                init = init * np.sqrt(face_areas(V, F).sum() / max(a_uv, 1e-300))
            data = igl.ARAPData()
            # the dynamic variant (libigl's tutorial setting) diverges on closed-surface cuts
            data.with_dynamics = False
            data.max_iter = int(n_iter)
            if boundary == "circle":
                b, bc = bnd.astype(np.int32), circle
            else:
                # one pinned vertex removes the translation null space of the global solve
                b, bc = bnd[:1].astype(np.int32), init[bnd[:1]]
            igl.arap_precomputation(V, F, 2, b, data)
            uv = igl.arap_solve(bc, data, init)
        else:  # slim
            if boundary == "circle":
                b, bc, soft = bnd.astype(np.int32), np.asfortranarray(circle), 1e5
            else:
                b, bc, soft = np.zeros(0, np.int32), np.zeros((0, 2), order="F"), 0.0
            data = igl.slim_precompute(
                np.asfortranarray(V),
                np.asfortranarray(F.astype(np.int32)),
                np.asfortranarray(init),
                igl.SYMMETRIC_DIRICHLET,
                b,
                bc,
                soft,
            )
            uv = np.ascontiguousarray(igl.slim_solve(data, int(n_iter)))
    uv = np.asarray(uv, dtype=np.float64)
    if not np.all(np.isfinite(uv)):
        raise InputError(f"{what}: the {method} solve produced non-finite UVs (degenerate triangles or a disconnected mesh?)")
    return uv


def _require_disk(top: dict, what: str):
    nl = len(top["loops"])
    if top["n_components"] != 1:
        raise InputError(f"{what}: the mesh has {top['n_components']} connected components; a disk map needs one (use ntc.largest_component)")
    if nl != 1 or top["euler"] != 1:
        hint = ""
        if nl == 0 and top["euler"] == 2:
            hint = " It is a closed (sphere-like) surface: cut it open with uv_from_seam, or use uv_spherical / uv_atlas."
        elif nl == 2 and top["euler"] == 0:
            hint = " It is a tube (cylinder topology): use uv_tube."
        raise InputError(
            f"{what}: the mesh is not a disk: {nl} boundary loops and Euler characteristic "
            f"{top['euler']} (a disk has 1 and 1).{hint}"
        )


def uv_disk(mesh: Mesh, method: str = "lscm", boundary: str | None = None, n_iter: int = 20, margin: float = 0.0) -> Mesh:
    """Parametrise a disk-topology surface (one boundary loop, Euler characteristic 1).

    Parameters
    ----------
    mesh : Mesh
        An edge- and vertex-manifold, connected mesh with one boundary loop. Vertices that no
        face uses get no UV.
    method : {"lscm", "harmonic", "arap", "slim"}
        ``"harmonic"``: cotangent-harmonic map with the boundary on a circle (arc-length
        spacing; ``igl.harmonic``). ``"lscm"``: least-squares conformal map (``igl.lscm``); free
        boundary pinned at two far-apart boundary vertices, or the boundary on the circle.
        ``"arap"``: as-rigid-as-possible (``igl.arap_solve``, local-global, ``n_iter``
        iterations, static) from the harmonic map scaled to the 3D area. ``"slim"``: symmetric-Dirichlet energy with SLIM
        (``igl.slim_solve``, ``n_iter`` iterations) from the harmonic map; it keeps the map free
        of flips.
    boundary : {"free", "circle"}, optional
        Default: ``"circle"`` for harmonic, ``"free"`` otherwise.
    n_iter : int
        Iterations of ARAP / SLIM.
    margin : float
        Border left in the unit square (UV units).

    Returns
    -------
    Mesh
        Same vertices and faces, ``uv`` one row per used vertex, normalised into the unit
        square (aspect kept), counter-clockwise for the faces' winding.
    """
    what = "uv_disk"
    mesh = _check_mesh(mesh, f"{what}: mesh")
    if method not in _DISK_METHODS:
        raise InputError(f"{what}: method must be one of {_DISK_METHODS}, got {method!r}")
    if boundary is None:
        boundary = "circle" if method == "harmonic" else "free"
    if boundary not in ("free", "circle"):
        raise InputError(f"{what}: boundary must be 'free' or 'circle', got {boundary!r}")
    top = _topology(mesh.faces, mesh.n_vertices, f"{what}: mesh")
    _require_disk(top, f"{what}: mesh")
    used, fc = compact_faces(mesh.faces, mesh.n_vertices)
    uv = _disk_param(mesh.vertices[used], fc, method, boundary, n_iter, what)
    uv = _fix_mirror(uv, fc)
    return _with_uv(mesh, _normalize(uv, margin), fc)


# ------------------------------------------------------------------------------------------
# seams: picking, paths, cuts
# ------------------------------------------------------------------------------------------
def closest_vertices(mesh: Mesh, points, max_distance: float | None = None) -> np.ndarray:
    """Snap 3D points (µm, Z, Y, X) to mesh vertices.

    Each point goes to the nearest corner of its closest surface triangle.

    Parameters
    ----------
    mesh : Mesh
    points : (N, 3) or (3,) array_like
        µm, (Z, Y, X), e.g. points picked in napari on the Surface layer.
    max_distance : float, optional
        µm; a point farther from the surface is an error. Default 5 % of the diagonal of the
        mesh's bounding box.

    Returns
    -------
    (N,) int64 vertex indices
    """
    import igl

    mesh = _check_mesh(mesh, "closest_vertices: mesh")
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 1:
        p = p[None]
    if p.ndim != 2 or p.shape[1] != 3 or not np.all(np.isfinite(p)):
        raise InputError(f"closest_vertices: points must be finite (N, 3) µm (Z, Y, X), got shape {p.shape}")
    if max_distance is None:
        max_distance = 0.05 * float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    d2, fi, cp = igl.point_mesh_squared_distance(p, mesh.vertices, mesh.faces)
    d = np.sqrt(d2)
    far = d > max_distance
    if far.any():
        k = int(np.argmax(far))
        raise InputError(
            f"closest_vertices: point {k} {p[k].tolist()} is {d[k]:.3g} µm from the surface "
            f"(max_distance {max_distance:.3g} µm); pick points on the mesh (µm, Z, Y, X)"
        )
    corners = mesh.faces[fi]  # (N, 3)
    dc = np.linalg.norm(mesh.vertices[corners] - cp[:, None, :], axis=2)
    return corners[np.arange(len(p)), np.argmin(dc, axis=1)].astype(np.int64)


def principal_poles(mesh: Mesh) -> np.ndarray:
    """The two extreme vertices along the surface's principal (longest) axis.

    The natural ends of a pole-to-pole seam on an elongated embryo
    (``uv_from_seam(mesh, geodesic_path(mesh, principal_poles(mesh)))``) or of a closed tube.
    The axis is that of the area-weighted covariance, its sign fixed so that its largest
    component is positive; the first pole is at the low end.

    Returns
    -------
    (2,) int64 vertex indices
    """
    mesh = _check_mesh(mesh, "principal_poles: mesh")
    c, ax = _principal_frame(mesh.vertices, mesh.faces)
    used = np.unique(mesh.faces)
    h = (mesh.vertices[used] - c) @ ax[:, 0]
    return np.array([used[np.argmin(h)], used[np.argmax(h)]], dtype=np.int64)


def geodesic_path(mesh: Mesh, vertex_indices, closed: bool = False) -> np.ndarray:
    """Shortest edge path through the given vertices, in order.

    Dijkstra on the mesh's edge graph (edge weights = 3D lengths, µm); the result follows
    mesh edges, so it can serve as a seam for :func:`cut_along_path`. It is a discrete
    geodesic: longer than the exact one by a few percent on irregular meshes.

    Parameters
    ----------
    mesh : Mesh
    vertex_indices : sequence of int
        At least two vertices (e.g. from :func:`closest_vertices`).
    closed : bool
        Also join the last vertex back to the first.

    Returns
    -------
    (N,) int64 vertex path; consecutive entries share an edge.
    """
    mesh = _check_mesh(mesh, "geodesic_path: mesh")
    idx = np.asarray(vertex_indices, dtype=np.int64).reshape(-1)
    if len(idx) < 2:
        raise InputError(f"geodesic_path: vertex_indices needs at least 2 vertices, got {len(idx)}")
    if idx.min() < 0 or idx.max() >= mesh.n_vertices:
        raise InputError(f"geodesic_path: vertex index out of range [0, {mesh.n_vertices})")
    g = _edge_graph(mesh.vertices, mesh.faces)
    stops = list(idx) + ([idx[0]] if closed else [])
    src = np.unique(stops[:-1])
    _, pred = dijkstra(g, directed=False, indices=src, return_predecessors=True)
    row = {int(s): k for k, s in enumerate(src)}
    path = [int(stops[0])]
    for s, t in zip(stops[:-1], stops[1:]):
        if s == t:
            continue
        pr = pred[row[int(s)]]
        seg = [int(t)]
        while seg[-1] != s:
            nxt = pr[seg[-1]]
            if nxt < 0:
                raise InputError(f"geodesic_path: vertices {int(s)} and {int(t)} are not connected on the mesh")
            seg.append(int(nxt))
        path.extend(seg[::-1][1:])
    return np.asarray(path, dtype=np.int64)


def _corner_copies(faces: np.ndarray, n_vertices: int, cut_keys: np.ndarray):
    """Split the corners around each vertex into wedges separated by cut (or boundary) edges.

    Returns ``(new_faces, new_to_old)``: corner ``(f, k)`` uses copy ``new_faces[f, k]`` of
    vertex ``new_to_old[new_faces[f, k]]``; copies are sorted by original vertex.
    """
    f = np.asarray(faces, np.int64)
    nf = len(f)
    ka = np.array([0, 1, 2])
    kb = np.array([1, 2, 0])
    # half-edge (face, k): from corner k to corner k+1
    hf = np.repeat(np.arange(nf), 3)
    hk = np.tile(ka, nf)
    va = f[hf, hk]
    vb = f[hf, kb[hk]]
    key = _edge_key(va, vb, n_vertices)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    same = ks[1:] == ks[:-1]
    h1, h2 = order[:-1][same], order[1:][same]
    keep = ~np.isin(ks[:-1][same], cut_keys)
    h1, h2 = h1[keep], h2[keep]
    # corner ids: 3 f + k. join the corners at va and at vb of the two faces on the edge
    c1a = 3 * hf[h1] + hk[h1]
    c1b = 3 * hf[h1] + kb[hk[h1]]
    # in face 2 find the corner holding va of half-edge 1 (works for either winding)
    f2 = hf[h2]
    k2a = np.argmax(f[f2] == va[h1][:, None], axis=1)
    k2b = np.argmax(f[f2] == vb[h1][:, None], axis=1)
    c2a = 3 * f2 + k2a
    c2b = 3 * f2 + k2b
    i = np.concatenate([c1a, c1b])
    j = np.concatenate([c2a, c2b])
    g = sp.coo_matrix((np.ones(len(i), np.int8), (i, j)), shape=(3 * nf, 3 * nf))
    _, lab = _cc(g, directed=False)
    vert_of_corner = f.ravel()
    # renumber copies sorted by (original vertex, label)
    pair = vert_of_corner.astype(np.int64) * (lab.max() + 1) + lab
    uniq, inv = np.unique(pair, return_inverse=True)
    new_to_old = uniq // (lab.max() + 1)
    return inv.reshape(nf, 3).astype(np.int64), new_to_old.astype(np.int64)


def _path_keys(mesh: Mesh, path: np.ndarray, what: str) -> np.ndarray:
    n = mesh.n_vertices
    f = mesh.faces
    ekeys = np.unique(_edge_key(f.ravel(), f[:, [1, 2, 0]].ravel(), n))
    pk = _edge_key(path[:-1], path[1:], n)
    missing = ~np.isin(pk, ekeys)
    if missing.any():
        k = int(np.argmax(missing))
        raise InputError(
            f"{what}: path_vertices {int(path[k])} -> {int(path[k + 1])} (entries {k}, {k + 1}) "
            "is not an edge of the mesh; a seam must follow edges (use geodesic_path)"
        )
    return pk


def cut_along_path(mesh: Mesh, path_vertices) -> tuple[Mesh, np.ndarray]:
    """Cut a surface open along a vertex path so that it becomes a disk.

    The typical case is a closed genus-0 surface (an embryo) cut along a seam from pole to
    pole; a tube cut along a path from one boundary loop to the other, or a disk slit from
    its boundary, work too. Vertices on the seam are duplicated (one copy per side).

    Parameters
    ----------
    mesh : Mesh
        Edge- and vertex-manifold, connected.
    path_vertices : sequence of int
        A simple chain of mesh edges (consecutive vertices share an edge, no vertex twice),
        e.g. from :func:`geodesic_path`.

    Returns
    -------
    cut : Mesh
        The disk: vertices ``mesh.vertices[new_to_old]`` and faces indexing them (same face
        order as ``mesh``); no UV. Its faces are the ``uv_faces`` of a UV map of the cut.
    new_to_old : (V_cut,) int64
        Original vertex of each vertex of ``cut`` (sorted).

    Raises
    ------
    InputError
        The path is not a chain of edges, visits a vertex twice, is closed (it would cut the
        surface in two), or the cut surface is not a disk (e.g. a torus, or a tube path that
        does not join its two ends).
    """
    what = "cut_along_path"
    mesh = _check_mesh(mesh, f"{what}: mesh")
    path = np.asarray(path_vertices, dtype=np.int64).reshape(-1)
    if len(path) < 2:
        raise InputError(f"{what}: path_vertices needs at least 2 vertices (one edge), got {len(path)}")
    if path.min() < 0 or path.max() >= mesh.n_vertices:
        raise InputError(f"{what}: path_vertices index out of range [0, {mesh.n_vertices})")
    if path[0] == path[-1]:
        raise InputError(f"{what}: path_vertices is closed (starts and ends at vertex {int(path[0])}); a closed seam cuts the surface into two pieces, not into a disk")
    u, cnt = np.unique(path, return_counts=True)
    if np.any(cnt > 1):
        raise InputError(
            f"{what}: path_vertices visits vertex {int(u[np.argmax(cnt > 1)])} {int(cnt.max())} times; a seam must "
            "be a simple path (with geodesic_path: pick the points in order along the seam, so that the "
            "segments between them do not cross or retrace each other)"
        )
    top = _topology(mesh.faces, mesh.n_vertices, f"{what}: mesh")
    if top["n_components"] != 1:
        raise InputError(f"{what}: the mesh has {top['n_components']} connected components; cut one (ntc.largest_component)")
    pk = _path_keys(mesh, path, what)
    new_faces, new_to_old = _corner_copies(mesh.faces, mesh.n_vertices, pk)
    cut = Mesh(mesh.vertices[new_to_old], new_faces, name=mesh.name)
    ct = _topology(new_faces, len(new_to_old), f"{what}: cut mesh", check_vertices=False)
    if ct["n_components"] != 1 or len(ct["loops"]) != 1 or ct["euler"] != 1:
        raise InputError(
            f"{what}: cutting along the path does not give a disk (Euler characteristic "
            f"{ct['euler']}, {len(ct['loops'])} boundary loops, {ct['n_components']} pieces; a disk has 1, 1, 1). "
            f"The mesh has Euler characteristic {top['euler']} and {len(top['loops'])} boundary loops: on a closed "
            "genus-0 surface any open simple path works; on a tube the path must run from one boundary loop to the other"
        )
    return cut, new_to_old


def uv_from_seam(mesh: Mesh, path_vertices, method: str = "harmonic", boundary: str | None = None, n_iter: int = 20, margin: float = 0.0) -> Mesh:
    """Cut a closed surface open along a seam and map the resulting disk.

    ``cut_along_path`` then ``uv_disk``. For a sphere-like embryo, a seam from pole to pole
    (``geodesic_path(mesh, closest_vertices(mesh, [pole_a, pole_b]))``) gives a map with the
    seam on its boundary (each seam vertex has one UV copy per side).

    Parameters
    ----------
    mesh : Mesh
    path_vertices : sequence of int
        The seam (a simple chain of edges).
    method, boundary, n_iter, margin
        As in :func:`uv_disk`. The default, harmonic with the boundary on a circle, has no
        flipped triangles on well-shaped meshes; ``"slim"`` reduces the area distortion
        near the seam ends.

    Returns
    -------
    Mesh
        ``vertices`` and ``faces`` of ``mesh``; ``uv_faces`` index the seam copies.
    """
    what = "uv_from_seam"
    mesh = _check_mesh(mesh, f"{what}: mesh")
    cut, _ = cut_along_path(mesh, path_vertices)
    if method not in _DISK_METHODS:
        raise InputError(f"{what}: method must be one of {_DISK_METHODS}, got {method!r}")
    if boundary is None:
        boundary = "circle" if method == "harmonic" else "free"
    uv = _disk_param(cut.vertices, cut.faces, method, boundary, n_iter, what)
    uv = _fix_mirror(uv, cut.faces)
    return _with_uv(mesh, _normalize(uv, margin), cut.faces)


# ------------------------------------------------------------------------------------------
# tubes
# ------------------------------------------------------------------------------------------
def _loop_length(V, loop):
    return float(np.linalg.norm(V[loop] - V[np.roll(loop, -1)], axis=1).sum())


def _tube_caps(mesh: Mesh, ends, cap_size: float, what: str):
    """Split a closed tube into (cap A faces, body faces, cap B faces) by the normalised
    geodesic coordinate s = d_A / (d_A + d_B) from the two end vertices."""
    V, Fa = mesh.vertices, mesh.faces
    if ends is None:
        ends = principal_poles(mesh)
    ends = np.asarray(ends, dtype=np.int64).reshape(-1)
    if ends.shape != (2,) or ends.min() < 0 or ends.max() >= mesh.n_vertices or ends[0] == ends[1]:
        raise InputError(f"{what}: ends must be two distinct vertex indices, got {ends.tolist()}")
    if not 0 < cap_size < 0.5:
        raise InputError(f"{what}: cap_size must be in (0, 0.5), got {cap_size!r}")
    g = _edge_graph(V, Fa)
    d = dijkstra(g, directed=False, indices=ends)
    with np.errstate(invalid="ignore"):
        s = d[0] / (d[0] + d[1])
    sf = s[Fa].mean(axis=1)
    label = np.ones(len(Fa), np.int64)  # 1 body
    for k, (sel, end) in enumerate(((sf < cap_size, ends[0]), (sf > 1 - cap_size, ends[1]))):
        # the cap is the connected piece of low-s faces around its end vertex
        sub = np.flatnonzero(sel)
        n, lab = _face_components(Fa[sub], mesh.n_vertices)
        has_end = np.any(Fa[sub] == end, axis=1)
        if not has_end.any():
            raise InputError(f"{what}: cap {k} around end vertex {int(end)} is empty; increase cap_size")
        label[sub[lab == lab[np.argmax(has_end)]]] = 0 if k == 0 else 2
    # body faces with all three corners on a cap's rim would be flattened (v constant on
    # the rim): give them to the cap, until there are none
    for _ in range(50):
        moved = False
        for k in (0, 2):
            on_cap = np.zeros(mesh.n_vertices, bool)
            on_cap[Fa[label == k].ravel()] = True
            ear = (label == 1) & on_cap[Fa].all(axis=1)
            if ear.any():
                label[ear] = k
                moved = True
        if not moved:
            break
    return label, ends


def uv_tube(
    mesh: Mesh,
    ends=None,
    caps: str = "separate",
    cap_size: float = 0.1,
    margin: float = 0.0,
) -> Mesh:
    """Map a tube to a rectangle: u around, v along, aspect circumference : length.

    The tube is cut along the shortest edge path between its two ends; ``v`` is harmonic with
    ``v = 0`` and ``1`` on the two end loops, ``u`` harmonic with ``u = 0`` and ``1`` on the two
    sides of the cut (free on the loops). The rectangle is scaled to ``C × L`` with
    ``C = sqrt(A / ∫|∇u|²)`` and ``L = sqrt(A / ∫|∇v|²)``, ``A`` the tube's area: exactly the
    circumference and length of a cylinder, energy-weighted averages on other tubes (a
    tapering or bulging tube is not a rectangle, so its map has some conformal distortion).

    Parameters
    ----------
    mesh : Mesh
        Either an open tube (two boundary loops, Euler characteristic 0), or a closed
        genus-0 surface elongated like a tube (e.g. the *Drosophila* midgut), whose two caps
        are cut off along level sets of the normalised geodesic distance between its ends.
    ends : (2,) int, optional
        Closed tubes: the vertices at the two tips. Default: the extreme vertices along
        the principal axis. Open tubes: ``v = 0`` on the loop nearer ``ends[0]``; default the
        loop lower along the principal axis (oriented with its largest component positive).
    caps : {"separate", "none"}
        Closed tubes only: ``"separate"`` maps each cap to its own disk (harmonic, true
        scale) beside the rectangle; ``"none"`` leaves the cap faces without UV
        (``uv_faces == -1``, a partial map).
    cap_size : float
        Closed tubes only: the caps are the faces whose normalised geodesic coordinate
        ``s = d_A / (d_A + d_B)`` is below ``cap_size`` (resp. above ``1 - cap_size``).
    margin : float
        Border in the unit square, UV units.

    Returns
    -------
    Mesh
        Same vertices and faces; v = 0 at the first end (loop or cap), counter-clockwise
        for the faces' winding.
    """
    import igl

    what = "uv_tube"
    mesh = _check_mesh(mesh, f"{what}: mesh")
    if caps not in ("separate", "none"):
        raise InputError(f"{what}: caps must be 'separate' or 'none', got {caps!r}")
    V, Fa = mesh.vertices, mesh.faces
    n = mesh.n_vertices
    top = _topology(Fa, n, f"{what}: mesh")
    if top["n_components"] != 1:
        raise InputError(f"{what}: the mesh has {top['n_components']} connected components; use ntc.largest_component")
    if not top["consistent"]:
        raise InputError(f"{what}: the faces are not consistently oriented; fix them with ntc.orient_outward first")
    closed = len(top["loops"]) == 0 and top["euler"] == 2
    if not closed and not (len(top["loops"]) == 2 and top["euler"] == 0):
        raise InputError(
            f"{what}: the mesh is not a tube: {len(top['loops'])} boundary loops and Euler characteristic "
            f"{top['euler']} (an open tube has 2 and 0, a closed one 0 and 2)"
        )
    if closed:
        label, ends = _tube_caps(mesh, ends, cap_size, what)
    else:
        label = np.ones(len(Fa), np.int64)
    body = np.flatnonzero(label == 1)
    bt = _topology(Fa[body], n, f"{what}: tube body")
    if bt["n_components"] != 1 or len(bt["loops"]) != 2 or bt["euler"] != 0:
        raise InputError(
            f"{what}: without its caps the surface is not a tube ({len(bt['loops'])} boundary loops, Euler "
            f"characteristic {bt['euler']}, {bt['n_components']} pieces); try another cap_size or ends"
        )
    loop_a, loop_b = bt["loops"]
    if not closed:
        # v = 0 at the loop nearer ends[0], or lower along the principal axis
        if ends is not None:
            e0 = np.asarray(ends, dtype=np.int64).reshape(-1)
            if len(e0) < 1 or e0[0] < 0 or e0[0] >= n:
                raise InputError(f"{what}: ends must hold vertex indices, got {ends!r}")
            da = np.linalg.norm(V[loop_a] - V[e0[0]], axis=1).min()
            db = np.linalg.norm(V[loop_b] - V[e0[0]], axis=1).min()
            swap = db < da
        else:
            c0, ax = _principal_frame(V, Fa)
            swap = ((V[loop_b] - c0) @ ax[:, 0]).mean() < ((V[loop_a] - c0) @ ax[:, 0]).mean()
        if swap:
            loop_a, loop_b = loop_b, loop_a
    else:
        # loop A is the one bounding cap 0
        cap0_verts = np.unique(Fa[label == 0])
        if not np.isin(loop_a, cap0_verts).all():
            loop_a, loop_b = loop_b, loop_a
    # seam: shortest edge path from loop A to loop B over the body
    g = _edge_graph(V, Fa[body])
    dist, pred, src = dijkstra(g, directed=False, indices=loop_a, min_only=True, return_predecessors=True)
    tgt = int(loop_b[np.argmin(dist[loop_b])])
    if not np.isfinite(dist[tgt]):
        raise InputError(f"{what}: the two ends of the tube are not connected")
    path = [tgt]
    while pred[path[-1]] >= 0:
        path.append(int(pred[path[-1]]))
    path = np.asarray(path[::-1], np.int64)  # from loop A to loop B
    cut_keys = _edge_key(path[:-1], path[1:], n)
    if closed:
        for lp in (loop_a, loop_b):
            cut_keys = np.concatenate([cut_keys, _edge_key(lp, np.roll(lp, -1), n)])
    new_faces, new_to_old = _corner_copies(Fa, n, cut_keys)
    nc = len(new_to_old)
    Vc = V[new_to_old]
    # --- body: harmonic v (along) and u (around)
    Fb = new_faces[body]
    used_b, Fbc = compact_faces(Fb, nc)
    Vb = Vc[used_b]
    old_b = new_to_old[used_b]
    ia = np.flatnonzero(np.isin(old_b, loop_a))
    ib = np.flatnonzero(np.isin(old_b, loop_b))
    v_al = igl.harmonic(Vb, Fbc, np.concatenate([ia, ib]), np.concatenate([np.zeros(len(ia)), np.ones(len(ib))])[:, None], 1)[:, 0]
    # the two sides of the seam: corners of the faces left of the directed seam edges
    fb_old = Fa[body]
    seam_keys = path[:-1] * n + path[1:]
    left = []
    for k in range(3):
        k1 = (k + 1) % 3
        hit = np.isin(fb_old[:, k] * n + fb_old[:, k1], seam_keys)
        left += [Fbc[hit, k], Fbc[hit, k1]]
    on_seam = np.flatnonzero(np.isin(old_b, path))
    iL = np.unique(np.concatenate(left))
    iR = np.setdiff1d(on_seam, iL)
    if len(iL) != len(path) or len(iR) != len(path):
        raise InputError(f"{what}: could not separate the two sides of the seam (is the mesh consistently oriented?)")
    u_al = igl.harmonic(Vb, Fbc, np.concatenate([iL, iR]), np.concatenate([np.ones(len(iL)), np.zeros(len(iR))])[:, None], 1)[:, 0]
    # physical size from the Dirichlet energies: for a cylinder of circumference C and
    # length L, ∫|∇u|² = A / C² and ∫|∇v|² = A / L² (exact there, a mean elsewhere)
    area = face_areas(V, Fa[body]).sum()
    lap = igl.cotmatrix(Vb, Fbc)
    e_u = max(float(-u_al @ (lap @ u_al)), 1e-300)
    e_v = max(float(-v_al @ (lap @ v_al)), 1e-300)
    circ = float(np.sqrt(area / e_u))
    length = float(np.sqrt(area / e_v))
    uvb = np.stack([u_al * circ, v_al * length], axis=1)
    if _signed_uv_area(uvb, Fbc).sum() < 0:
        uvb[:, 0] = circ - uvb[:, 0]
    uv = np.zeros((nc, 2))
    uv[used_b] = uvb
    uvf = new_faces.copy()
    if closed:
        if caps == "none":
            uvf[label != 1] = -1
        else:
            gap = 0.03 * max(circ, length)
            x0 = circ + gap
            placed = []
            for k, lp in ((0, loop_a), (2, loop_b)):
                sel = np.flatnonzero(label == k)
                ct = _topology(Fa[sel], n, f"{what}: cap {k // 2}")
                if ct["n_components"] != 1 or len(ct["loops"]) != 1 or ct["euler"] != 1:
                    raise InputError(f"{what}: cap {k // 2} is not a disk; try another cap_size or ends")
                used_c, Fcc = compact_faces(new_faces[sel], nc)
                uvc = _disk_param(Vc[used_c], Fcc, "harmonic", "circle", 0, what)
                uvc = _fix_mirror(uvc, Fcc)
                r = _loop_length(V, lp) / (2 * np.pi)
                placed.append((used_c, uvc, r))
            (ua, uva, ra), (ub, uvbb, rb) = placed
            if 2 * ra + gap + 2 * rb <= length:  # stack the caps beside the rectangle
                ca = (x0 + ra, ra)
                cb = (x0 + rb, length - rb)
            else:
                ca = (x0 + ra, ra)
                cb = (x0 + 2 * ra + gap + rb, rb)
            uv[ua] = uva + np.asarray(ca)
            uv[ub] = uvbb + np.asarray(cb)
    used = np.unique(uvf[uvf >= 0])
    remap = np.full(nc, -1, np.int64)
    remap[used] = np.arange(len(used))
    uvf = np.where(uvf >= 0, remap[np.maximum(uvf, 0)], -1)
    return _with_uv(mesh, _normalize(uv[used], margin), uvf)


# ------------------------------------------------------------------------------------------
# projections (btc's Blender workflow: view / cylinder / sphere projection)
# ------------------------------------------------------------------------------------------
def uv_axis(mesh: Mesh, axis: int = 0, directions=None, margin: float = 0.0) -> Mesh:
    """Orthographic projection along a coordinate axis (Blender's "project from view").

    The two remaining axes (rows, columns) in (Z, Y, X) order give ``u`` = the column axis
    and ``v`` = minus the row axis, so that the UV image looks like napari's view of the
    volume along ``axis`` (e.g. ``axis=0``: u = X, v = -Y, the usual Z projection). Seamless
    and distortion-free for a height field over that plane; a surface that folds over along
    the projection (front and back) gets a warning.

    Parameters
    ----------
    mesh : Mesh
    axis : {0, 1, 2}
        Projection direction: 0 = Z, 1 = Y, 2 = X.
    directions : ((3,), (3,)) array_like, optional
        Instead of ``axis``: the (Z, Y, X) directions that become ``u`` and ``v``
        (btc's ``project_from_axis(mesh, axis1, axis2)``), normalised.
    margin : float

    Returns
    -------
    Mesh
        One UV per vertex (``uv_faces == faces``).
    """
    mesh = _check_mesh(mesh, "uv_axis: mesh")
    if directions is not None:
        d = np.asarray(directions, dtype=np.float64)
        if d.shape != (2, 3) or not np.all(np.isfinite(d)) or np.any(np.linalg.norm(d, axis=1) == 0):
            raise InputError(f"uv_axis: directions must be two non-zero (Z, Y, X) vectors, got {directions!r}")
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        if abs(d[0] @ d[1]) > 1 - 1e-9:
            raise InputError("uv_axis: the two directions are parallel")
        uv = mesh.vertices @ d.T
        axis_txt = "the projection"
    else:
        if axis not in (0, 1, 2):
            raise InputError(f"uv_axis: axis must be 0 (Z), 1 (Y) or 2 (X), got {axis!r}")
        r, c = [k for k in range(3) if k != axis]
        uv = np.stack([mesh.vertices[:, c], -mesh.vertices[:, r]], axis=1)
        axis_txt = f"axis {axis}"
    sa = _signed_uv_area(uv, mesh.faces)
    a = face_areas(mesh.vertices, mesh.faces)
    major = np.sign((np.sign(sa) * a).sum()) or 1.0
    folded = (np.sign(sa) == -major) & (np.abs(sa) > 1e-12 * max(a.max(), 1e-300))
    if folded.any():
        warnings.warn(
            f"uv_axis: {int(folded.sum())} of {mesh.n_faces} faces fold back along {axis_txt} "
            "(the surface is not a height field over that plane): their UV triangles overlap others",
            stacklevel=2,
        )
    return _with_uv(mesh, normalize_uv(uv, margin), mesh.faces.copy())


def _axis_frame(mesh: Mesh, axis, center, what: str):
    """Centre and unit axis: the given axis or the principal one, through the given centre or
    the area centroid. Without a given centre the axis is re-aimed through the two extreme
    vertices along it when these lie close to it (closed surfaces), so that the poles are
    vertices: a pole that falls inside a face would smear that face across the map."""
    V, Fa = mesh.vertices, mesh.faces
    c0, ax = _principal_frame(V, Fa)
    if center is not None:
        c = np.asarray(center, dtype=np.float64).reshape(-1)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise InputError(f"{what}: center must be a finite (Z, Y, X) point in µm, got {center!r}")
    else:
        c = c0
    a = _as_axis(axis, f"{what}: axis") if axis is not None else ax[:, 0]
    if center is None:
        used = np.unique(Fa)
        h = (V[used] - c) @ a
        p0, p1 = V[used[np.argmin(h)]], V[used[np.argmax(h)]]
        rho = np.linalg.norm((V[used] - c) - np.outer(h, a), axis=1)
        r_mean = rho.mean()
        rad = lambda p: np.linalg.norm((p - c) - ((p - c) @ a) * a)  # noqa: E731
        if max(rad(p0), rad(p1)) < 0.25 * r_mean:
            a = (p1 - p0) / np.linalg.norm(p1 - p0)
            c = p0 + ((c - p0) @ a) * a
    return c, a


def _wrap_uv(mesh: Mesh, u: np.ndarray, v: np.ndarray, polar: np.ndarray, what: str):
    """Per-corner (u, v) with the wrap of u at 1 -> 0 cut as a seam and polar vertices
    getting one copy per face (u = mean of the face's other corners).

    ``u`` in [0, 1) per vertex. Returns (uv, uv_faces) with u possibly up to ~1 + one face.
    """
    Fa = mesh.faces
    cu = u[Fa].copy()
    cv = v[Fa].copy()
    cp = polar[Fa]
    big = np.where(cp, -np.inf, cu).max(axis=1)
    small = np.where(cp, np.inf, cu).min(axis=1)
    wrap = (big - small) > 0.5
    shift = wrap[:, None] & (cu < 0.5) & ~cp
    cu = cu + shift
    npol = (~cp).sum(axis=1)
    mean_u = np.where(cp, 0.0, cu).sum(axis=1) / np.maximum(npol, 1)
    cu = np.where(cp, mean_u[:, None], cu)
    still = (np.where(cp, -np.inf, cu).max(axis=1) - np.where(cp, np.inf, cu).min(axis=1)) > 0.5
    if still.any():
        warnings.warn(
            f"{what}: {int(still.sum())} faces surround the axis without a vertex on it; their UV "
            "triangles are smeared (pass an axis/center through vertices, or remesh)",
            stacklevel=3,
        )
    nf = len(Fa)
    corner = np.arange(3 * nf).reshape(nf, 3)
    nv = mesh.n_vertices
    key = np.where(cp, 2 * nv + corner, Fa * 2 + shift)
    uniq, first, inv = np.unique(key.ravel(), return_index=True, return_inverse=True)
    uv = np.stack([cu.ravel()[first], cv.ravel()[first]], axis=1)
    return uv, inv.reshape(nf, 3).astype(np.int64)


def _axis_coordinates(mesh: Mesh, axis, center, what: str):
    """Centre ``c``, offsets ``d = v - c`` and the coordinates (x, y, h, rho) of every vertex in
    the frame of the (aimed) axis: h along it, (x, y) across it, rho = hypot(x, y)."""
    c, a = _axis_frame(mesh, axis, center, what)
    e1, e2 = _orthonormal_frame(a)
    d = mesh.vertices - c
    x, y, h = d @ e1, d @ e2, d @ a
    return c, d, x, y, h, np.hypot(x, y)


def uv_cylindrical(mesh: Mesh, axis=None, center=None, margin: float = 0.0) -> Mesh:
    """Cylindrical projection: u = angle around the axis, v = height along it.

    Seen from outside the axis, u increases counter-clockwise around ``axis`` and v
    towards ``+axis``. The wrap of the angle is a seam: faces that straddle it get duplicated
    UVs (u past 1), so no triangle is smeared across the map. Vertices on the axis (the
    poles of a closed surface) get one UV per face. The map is scaled to ``2π r̄ : height``,
    ``r̄`` the mean distance of the vertices from the axis, then normalised.

    Parameters
    ----------
    mesh : Mesh
    axis : int or (3,) array_like, optional
        Axis index (0 = Z, 1 = Y, 2 = X) or direction (Z, Y, X). Default: the principal
        (longest) axis of the surface. Without ``center``, the axis (given or principal) of
        a closed surface is aimed through its two extreme vertices along it when these lie
        near it, so that the poles are vertices.
    center : (3,) array_like, optional
        A point on the axis, µm. Default: the area-weighted centroid.
    margin : float

    Returns
    -------
    Mesh
    """
    what = "uv_cylindrical"
    mesh = _check_mesh(mesh, f"{what}: mesh")
    c, d, x, y, h, rho = _axis_coordinates(mesh, axis, center, what)
    scale = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    polar = rho <= 1e-9 * scale
    u = np.mod(np.arctan2(y, x) / (2 * np.pi), 1.0)
    used = np.unique(mesh.faces)
    r_mean = float(rho[used][~polar[used]].mean()) if (~polar[used]).any() else 1.0
    uv, uvf = _wrap_uv(mesh, u, h, polar, what)
    uv[:, 0] *= 2 * np.pi * r_mean
    return _with_uv(mesh, normalize_uv(uv, margin), uvf)


def uv_spherical(mesh: Mesh, center=None, axis=None, margin: float = 0.0) -> Mesh:
    """Spherical (latitude-longitude) projection: u = longitude / 2π, v = 1 - colatitude / π.

    Seen from outside, u increases counter-clockwise around ``axis`` and v towards the
    north pole (``+axis``). The longitude wrap is a seam with duplicated UVs; pole vertices
    get one UV per face, at the mean longitude of the face's other corners (as in a UV
    sphere). Aspect 2 : 1 (equator : meridian).

    Parameters
    ----------
    mesh : Mesh
    center : (3,) array_like, optional
        µm; default the area-weighted centroid.
    axis : int or (3,) array_like, optional
        Polar axis; default the principal (longest) axis. Without ``center``, the axis (given
        or principal) is aimed through the extreme vertices along it when they lie near it, so
        that the poles are vertices.
    margin : float

    Returns
    -------
    Mesh
    """
    what = "uv_spherical"
    mesh = _check_mesh(mesh, f"{what}: mesh")
    c, d, x, y, h, rho = _axis_coordinates(mesh, axis, center, what)
    r = np.linalg.norm(d, axis=1)
    if np.any(r[np.unique(mesh.faces)] == 0):
        raise InputError(f"{what}: a vertex lies at the centre {c.tolist()}; pass another center")
    theta = np.arctan2(rho, h)
    polar = rho <= 1e-9 * r
    u = np.mod(np.arctan2(y, x) / (2 * np.pi), 1.0)
    v = 1.0 - theta / np.pi
    uv, uvf = _wrap_uv(mesh, u, v, polar, what)
    uv = uv * np.array([2 * np.pi, np.pi])
    return _with_uv(mesh, normalize_uv(uv, margin), uvf)


# ------------------------------------------------------------------------------------------
# atlas
# ------------------------------------------------------------------------------------------
_XATLAS_CHILD = """
import os, sys
import numpy as np
import xatlas
d = np.load(sys.argv[1])
po = xatlas.PackOptions()
po.padding, po.resolution, po.bilinear = int(d["padding"]), int(d["resolution"]), True
atlas = xatlas.Atlas()
if "uv" in d:
    atlas.add_uv_mesh(d["uv"], d["faces"])
else:
    atlas.add_mesh(d["vertices"], d["faces"])
atlas.generate(pack_options=po)
vmap, idx, uvs = atlas[0]
np.savez(sys.argv[2], vmap=vmap, idx=idx, uvs=uvs, size=np.array([atlas.width, atlas.height]))
sys.stdout.flush()
os._exit(0)  # never run xatlas's destructor (see _xatlas_in_subprocess)
"""


def _xatlas_in_subprocess(arrays: dict, padding: int, resolution: int, what: str):
    """Run xatlas in a child process and return (vmap, idx, uvs, width, height).

    xatlas's thread-pool destructor (``TaskScheduler::~TaskScheduler``) can deadlock when an
    Atlas is destroyed soon after its worker threads start (seen on a loaded 2-core machine:
    the interpreter hung for good). The child process writes its result and leaves with
    ``os._exit``, so no Atlas is ever destroyed; a hung or crashed child cannot take the
    caller (or the napari viewer) with it.
    """
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory(prefix="ntc_xatlas_") as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, padding=padding, resolution=resolution, **arrays)
        r = subprocess.run(
            [sys.executable, "-c", _XATLAS_CHILD, str(src), str(dst)], capture_output=True, text=True
        )
        if r.returncode != 0 or not dst.exists():
            tail = (r.stderr or r.stdout).strip().splitlines()[-3:]
            raise InputError(f"{what}: xatlas failed (exit status {r.returncode}): {' '.join(tail)}")
        with np.load(dst) as out:
            w, h = out["size"].tolist()
            return out["vmap"], out["idx"], out["uvs"], float(w), float(h)


def uv_atlas(mesh: Mesh, pack_only: bool = False, padding: int = 2, resolution: int = 1024, margin: float = 0.0) -> Mesh:
    """Automatic multi-chart atlas with xatlas (charts, per-chart LSCM, packing).

    ``faces`` stay those of the input: xatlas's vertex mapping is used to express its seams
    through ``uv_faces``. Charts that xatlas returns mirrored are mirrored back (in place)
    so the whole atlas has one orientation. xatlas runs in a child process (its thread pool
    can deadlock on destruction; see :func:`_xatlas_in_subprocess`) and is slow on big
    meshes (a 40k-face mesh takes tens of seconds, see docs/benchmarks/uv.md): above
    :data:`ATLAS_WARN_FACES` faces it warns. For large surfaces prefer a seam or tube map.

    Parameters
    ----------
    mesh : Mesh
    pack_only : bool
        Keep the mesh's own UV charts (e.g. from :func:`uv_tube`) and only pack them (scale,
        rotate, translate) with xatlas.
    padding : int
        Texels between charts at ``resolution``.
    resolution : int
        Atlas size in texels that ``padding`` refers to.
    margin : float

    Returns
    -------
    Mesh
    """
    what = "uv_atlas"
    mesh = _check_mesh(mesh, f"{what}: mesh")
    if mesh.n_faces > ATLAS_WARN_FACES:
        warnings.warn(
            f"{what}: xatlas on {mesh.n_faces} faces may take minutes; consider uv_from_seam / uv_tube "
            "or a decimated mesh",
            stacklevel=2,
        )
    if pack_only:
        if not mesh.has_uv:
            raise InputError(f"{what}: pack_only=True needs a mesh with UVs on every face")
        arrays = dict(uv=mesh.uv.astype(np.float32), faces=mesh.uv_faces.astype(np.uint32))
    else:
        _topology(mesh.faces, mesh.n_vertices, f"{what}: mesh")
        arrays = dict(vertices=mesh.vertices.astype(np.float32), faces=mesh.faces.astype(np.uint32))
    vmap, idx, uvs, width, height = _xatlas_in_subprocess(arrays, int(padding), int(resolution), what)
    idx = idx.astype(np.int64)
    vmap = vmap.astype(np.int64)
    ref = mesh.uv_faces if pack_only else mesh.faces
    if idx.shape != ref.shape or not np.array_equal(vmap[idx], ref):
        raise InputError(f"{what}: xatlas changed the face order or connectivity; cannot map its UVs back")
    # xatlas normalises u by the atlas width and v by its height: undo to keep the aspect
    uv = uvs.astype(np.float64) * np.array([width, height], dtype=np.float64)
    uv = _fix_mirror(uv, idx, per_chart=True)
    return _with_uv(mesh, normalize_uv(uv, margin), idx)
