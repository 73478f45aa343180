"""Mesh cleanup: small components, small holes, boundary vertices."""

from __future__ import annotations

import numpy as np

from .._geometry import boundary_edges, boundary_loops, face_areas
from .._validate import as_int, nonneg_real
from ..errors import InputError
from ..mesh import connected_components, submesh
from ..types import Mesh


def _boundary_vertex_mask(n_vertices: int, faces) -> np.ndarray:
    b = np.zeros(n_vertices, dtype=bool)
    if len(faces) == 0:
        return b
    b[boundary_edges(faces).ravel()] = True
    return b


def remove_small_components(mesh: Mesh, min_faces: int = 0, min_area: float = 0.0) -> Mesh:
    """Drop connected components with fewer than ``min_faces`` faces or less than ``min_area`` µm².

    Parameters
    ----------
    mesh : Mesh
    min_faces : int
        Smallest face count kept (>= 0).
    min_area : float
        Smallest area kept, µm² (>= 0).

    Raises
    ------
    InputError
        A negative, NaN or non-numeric threshold; no component left.
    """
    min_faces = as_int(min_faces, "min_faces", lo=0, expected="a non-negative integer number of faces")
    min_area = nonneg_real(min_area, "min_area", " µm²")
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

    Raises
    ------
    InputError
        ``max_hole_edges`` not an integer >= 0.
    """
    max_hole_edges = as_int(max_hole_edges, "max_hole_edges", lo=0, expected="a non-negative integer number of edges")
    loops = [lp for lp in boundary_loops(mesh.faces) if 3 <= len(lp) <= max_hole_edges]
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
