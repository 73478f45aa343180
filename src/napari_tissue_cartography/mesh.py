"""Mesh utilities every stage needs: normals, areas, cleanup, components, orientation, seams.

Pure functions over arrays or :class:`~napari_tissue_cartography.types.Mesh`. Orientation is
the right-hand rule of the cross product in the stored (Z, Y, X) order.
"""

from __future__ import annotations

import hashlib

import numpy as np

import warnings

from . import _geometry
from ._geometry import (  # noqa: F401 -- the array primitives' one home; public here
    boundary_edges,
    compact_faces,
    edge_keys,
    face_normals,
    vertex_adjacency,
)
from ._geometry import face_components, triangle_corners
from .errors import InputError
from .types import Mesh

__all__ = [
    "check_mesh",
    "compact_faces",
    "vertex_adjacency",
    "face_normals",
    "face_areas",
    "vertex_normals",
    "corner_normals_to_vertex_normals",
    "remove_unreferenced_vertices",
    "connected_components",
    "largest_component",
    "signed_volume",
    "orient_outward",
    "orient_consistently",
    "split_seams",
    "boundary_edges",
    "edge_keys",
    "boundary_loops",
    "mesh_hash",
    "surface_area",
]


def check_mesh(mesh, what: str = "mesh") -> Mesh:
    """``mesh`` if it is a :class:`Mesh` with at least one face, else an :class:`InputError`
    naming ``what``."""
    if not isinstance(mesh, Mesh):
        raise InputError(f"{what}: expected a napari_tissue_cartography.Mesh, got {type(mesh).__name__}")
    if mesh.n_faces == 0:
        raise InputError(f"{what}: the mesh has no faces")
    return mesh


# -- the public array functions, with their arguments checked (the _geometry primitives trust
#    their input: a negative index there silently wraps around)


def _vertices_faces(vertices, faces):
    from ._validate import index_array, points

    v = points(vertices, "vertices", 3)
    return v, index_array(faces, "faces", len(v))


def face_areas(vertices, faces) -> np.ndarray:
    """Triangle areas (µm² for µm vertices), (F,) float64.

    Raises :class:`InputError` for faces that are not (F, 3) integer indices into ``vertices``.
    """
    v, f = _vertices_faces(vertices, faces)
    return _geometry.face_areas(v, f)


def vertex_normals(vertices, faces, raw_face_normals=None) -> np.ndarray:
    """Unit vertex normals, (V, 3): the area-weighted mean of the normals of the faces around.

    A vertex whose faces are all degenerate (zero area) gets a zero normal, with an
    :class:`~napari_tissue_cartography.errors.InputWarning`; unreferenced vertices get zero.
    """
    v, f = _vertices_faces(vertices, faces)
    n = _geometry.vertex_normals(v, f, raw_face_normals)
    if len(f):
        used = np.zeros(len(v), bool)
        used[f.ravel()] = True
        zero = used & ~(np.linalg.norm(n, axis=1) > 0)
        if zero.any():
            from .errors import InputWarning

            warnings.warn(
                f"vertex_normals: {int(zero.sum())} vertex(es) lie only on degenerate (zero-area) faces "
                f"and get a zero normal (first: vertex {int(np.argmax(zero))})",
                InputWarning,
                stacklevel=2,
            )
    return n


def boundary_loops(faces, n_vertices: int | None = None) -> list[np.ndarray]:
    """Boundary loops of a triangle mesh, each an array of vertex indices in order."""
    from ._validate import count, index_array

    f = np.asarray(faces)
    if n_vertices is None:
        n = int(f.max()) + 1 if f.size and np.issubdtype(f.dtype, np.number) and np.all(np.isfinite(f)) else 0
    else:
        n = count(n_vertices, "n_vertices", 0)
    f = index_array(f, "faces", max(n, 1) if n_vertices is None else n)
    return _geometry.boundary_loops(f, n if n_vertices is not None else None)


def surface_area(mesh: Mesh) -> float:
    """Total area of a mesh, µm²."""
    return float(face_areas(mesh.vertices, mesh.faces).sum())


def corner_normals_to_vertex_normals(n_vertices: int, faces, corner_normals, normal_faces) -> np.ndarray:
    """btc's rule for per-vertex normals from an OBJ's ``vn``.

    Per face the mean of its corner normals, then per vertex the mean over the faces around it,
    then normalised. Faces without normals are ignored; vertices with none get zero.
    """
    f = np.asarray(faces, dtype=np.int64)
    nf = np.asarray(normal_faces, dtype=np.int64)
    cn = np.asarray(corner_normals, dtype=np.float64)
    has = np.all(nf >= 0, axis=1)
    f = f[has]
    nfh = nf[has]
    per_face = (cn[nfh[:, 0]] + cn[nfh[:, 1]] + cn[nfh[:, 2]]) / 3.0  # (F, 3); cheaper than a gather + mean
    count = np.bincount(f.ravel(), minlength=n_vertices).astype(np.float64)
    n = np.stack(
        [np.bincount(f.ravel(), weights=np.repeat(per_face[:, d], 3), minlength=n_vertices) for d in range(3)],
        axis=1,
    )
    n = np.divide(n, count[:, None], out=np.zeros_like(n), where=count[:, None] > 0)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)


def remove_unreferenced_vertices(mesh: Mesh) -> tuple[Mesh, np.ndarray]:
    """Drop vertices no face uses (and UVs no face uses).

    Returns
    -------
    mesh : Mesh
    old_to_new : (V_old,) int64
        New index of each old vertex, -1 where removed.
    """
    used = np.zeros(mesh.n_vertices, dtype=bool)
    used[mesh.faces.ravel()] = True
    old_to_new = np.full(mesh.n_vertices, -1, dtype=np.int64)
    old_to_new[used] = np.arange(used.sum())
    kw = {}
    if mesh.uv is not None:
        uused = np.zeros(len(mesh.uv), dtype=bool)
        uf = mesh.uv_faces
        uused[uf[uf >= 0]] = True
        umap = np.full(len(mesh.uv), -1, dtype=np.int64)
        umap[uused] = np.arange(uused.sum())
        kw["uv"] = mesh.uv[uused]
        kw["uv_faces"] = np.where(uf >= 0, umap[np.maximum(uf, 0)], -1)
    out = Mesh(
        mesh.vertices[used],
        old_to_new[mesh.faces],
        normals=None if not mesh.has_file_normals else mesh.normals[used],
        corner_normals=mesh.corner_normals,
        normal_faces=mesh.normal_faces,
        face_polygon=mesh.face_polygon,
        objects=mesh.objects,
        name=mesh.name,
        **kw,
    )
    return out, old_to_new


def connected_components(mesh: Mesh) -> tuple[int, np.ndarray]:
    """Connected components by shared vertices.

    Returns
    -------
    n : int
    face_labels : (F,) int64
        Component of each face, 0..n-1, ordered by decreasing face count.
    """
    return face_components(mesh.faces, mesh.n_vertices)


def submesh(mesh: Mesh, face_mask) -> Mesh:
    """The faces selected by ``face_mask`` (bool (F,) or indices), unreferenced vertices dropped."""
    idx = np.arange(mesh.n_faces)[face_mask]
    kw = {}
    if mesh.uv is not None:
        kw = dict(uv=mesh.uv, uv_faces=mesh.uv_faces[idx])
    m = Mesh(
        mesh.vertices,
        mesh.faces[idx],
        normals=mesh.normals if mesh.has_file_normals else None,
        name=mesh.name,
        **kw,
    )
    return remove_unreferenced_vertices(m)[0]


def largest_component(mesh: Mesh) -> Mesh:
    """The connected component with the most faces."""
    n, lab = connected_components(mesh)
    if n <= 1:
        return mesh
    return submesh(mesh, lab == 0)


def signed_volume(vertices, faces) -> float:
    """Signed enclosed volume (µm³); positive for outward (counter-clockwise) orientation."""
    a, b, c = triangle_corners(vertices, faces)
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def orient_consistently(mesh: Mesh) -> Mesh:
    """Flip faces so that neighbours agree (each edge used in opposite directions).

    A breadth-first walk over the face adjacency of each component (``igl.bfs_orient``) that
    keeps the orientation of the component's first face. Faces meeting only across a
    non-manifold edge are oriented independently; for a non-orientable component the result
    is as consistent as the walk can make it.
    """
    import igl

    f = mesh.faces
    nf = len(f)
    if nf == 0:
        return mesh
    ff, comp = igl.bfs_orient(np.ascontiguousarray(f, dtype=np.int64))
    # bfs_orient reverses a face's corner order (c, b, a): compare as sets of directed edges
    flip = _reversed(f, ff)
    # keep each component's first face as it is (bfs_orient may reverse a whole component)
    comp = np.asarray(comp, dtype=np.int64).ravel()
    first = np.full(int(comp.max()) + 1, nf, dtype=np.int64)
    np.minimum.at(first, comp, np.arange(nf))
    flip ^= flip[first][comp]
    if not flip.any():
        return mesh
    return _flip_faces(mesh, flip)


def _reversed(f: np.ndarray, g: np.ndarray) -> np.ndarray:
    """(F,) bool: face ``g`` is ``f`` with its winding reversed (not just rotated)."""
    same = np.zeros(len(f), dtype=bool)
    for r in range(3):
        same |= np.all(np.roll(f, r, axis=1) == g, axis=1)
    return ~same


def _flip_faces(mesh: Mesh, flip: np.ndarray) -> Mesh:
    def sw(a):
        if a is None:
            return None
        a = a.copy()
        a[flip] = a[flip][:, [0, 2, 1]]
        return a

    out = mesh.copy()
    out.faces = sw(mesh.faces)
    out.uv_faces = sw(mesh.uv_faces)
    out.normal_faces = sw(mesh.normal_faces)
    out.face_polygon = None if flip.any() else mesh.face_polygon
    out._cache = {}
    return out


def orient_outward(mesh: Mesh) -> Mesh:
    """Orient every connected component counter-clockwise seen from outside.

    Faces are first made consistent, then each closed (or nearly closed) component whose
    signed volume is negative is flipped whole. For an open surface the sign of the volume
    relative to its centroid decides, which is the intuitive "outside" for cups and tubes.
    File normals, when present, are flipped with the faces.
    """
    m = orient_consistently(mesh)
    n, lab = connected_components(m)
    flip = np.zeros(m.n_faces, dtype=bool)
    for c in range(n):
        sel = lab == c
        v = m.vertices - m.vertices[np.unique(m.faces[sel])].mean(axis=0)
        if signed_volume(v, m.faces[sel]) < 0:
            flip |= sel
    if not flip.any():
        return m
    out = _flip_faces(m, flip)
    if mesh.has_file_normals and flip.all():
        out._normals = -m.normals
        if out.corner_normals is not None:
            out.corner_normals = -out.corner_normals
    elif mesh.has_file_normals:
        out._normals = None
    return out


def split_seams(mesh: Mesh) -> tuple[Mesh, np.ndarray, np.ndarray]:
    """One vertex per distinct (vertex, uv) pair, so that per-vertex UVs can texture the mesh.

    napari's Surface ``texcoords`` are per vertex; a seam (a vertex with several UV copies)
    needs duplicated vertices.

    Returns
    -------
    split : Mesh
        ``uv`` has one row per vertex and ``uv_faces == faces``.
    new_to_old : (V_new,) int64
        Original vertex of each new vertex.
    old_to_new : list of arrays
        For each original vertex, its copies (use ``first_copy`` for a single index).
    """
    if mesh.uv is None:
        raise InputError("split_seams: the mesh has no UV map")
    uvf = mesh.uv_faces.copy()
    missing = uvf < 0
    # faces without UV get a private "no uv" id so that they share plain vertices
    uvf[missing] = -1
    pairs = np.stack([mesh.faces.ravel(), uvf.ravel()], axis=1)
    uniq, inv = np.unique(pairs, axis=0, return_inverse=True)
    inv = inv.ravel()
    new_to_old = uniq[:, 0]
    uv_new = np.where(uniq[:, 1:2] >= 0, mesh.uv[np.maximum(uniq[:, 1], 0)], np.nan)
    faces_new = inv.reshape(-1, 3)
    # vertices not used by any face keep a copy so indices stay meaningful
    unused = np.setdiff1d(np.arange(mesh.n_vertices), new_to_old)
    if len(unused):
        new_to_old = np.concatenate([new_to_old, unused])
        uv_new = np.concatenate([uv_new, np.full((len(unused), 2), np.nan)])
    uv_fill = np.nan_to_num(uv_new, nan=0.0)
    split = Mesh(
        mesh.vertices[new_to_old],
        faces_new,
        uv=uv_fill,
        uv_faces=np.where(missing, -1, faces_new),
        normals=mesh.normals[new_to_old],
        name=mesh.name,
    )
    order = np.argsort(new_to_old, kind="stable")
    bounds = np.searchsorted(new_to_old[order], np.arange(mesh.n_vertices + 1))
    old_to_new = [order[bounds[i] : bounds[i + 1]] for i in range(mesh.n_vertices)]
    return split, new_to_old, old_to_new


def mesh_hash(mesh: Mesh) -> str:
    """A short stable hash of geometry and UVs, for provenance in sidecars."""
    h = hashlib.sha256()
    for a in (mesh.vertices, mesh.faces, mesh.uv, mesh.uv_faces):
        if a is not None:
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]
