"""Triangle quality and the mesh quality report."""

from __future__ import annotations

import numpy as np

from .._geometry import boundary_edges, boundary_loops, face_areas, topology, unique_edges
from .._validate import index_array
from ..errors import InputError
from ..mesh import signed_volume
from ..types import Mesh


def triangle_quality(vertices, faces, measure="radius_ratio") -> np.ndarray:
    """(F,) triangle quality in [0, 1], 1 for equilateral, 0 for degenerate.

    ``"radius_ratio"``: ``2 r / R`` (inradius over circumradius),
    ``(a+b-c)(b+c-a)(c+a-b) / (a b c)``; ``"area_edge"``: ``4 sqrt(3) A / (a² + b² + c²)``.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise InputError(f"vertices: expected shape (V, 3) µm (Z, Y, X), got {v.shape}")
    f = index_array(faces, "faces", len(v))  # no wrap-around of negative indices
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
    n_vertices (all, referenced or not), n_faces, n_edges, n_unreferenced_vertices
    quality_min, quality_mean, quality_p01, frac_quality_below_0_5
        Radius ratio ``2 r / R`` (1 equilateral, 0 degenerate), see :func:`triangle_quality`.
    edge_min, edge_mean, edge_max, edge_std : µm
    n_degenerate_faces : faces of (near) zero area
    edge_manifold, vertex_manifold : bool; n_nonmanifold_edges (> 2 faces),
    n_nonmanifold_vertices (faces around a vertex not one fan; counted on edge-manifold meshes)
    n_components, n_boundary_loops, n_boundary_edges, closed
    euler_characteristic : V - E + F (referenced vertices)
    genus : ``(2 C - B - chi) / 2`` summed over components (C components, B boundary loops);
        exact for an orientable manifold
    oriented : every interior (two-face) edge is used once in each direction
    signed_volume : µm³; outward : signed volume > 0 (meaningful for closed meshes)
    area : µm²
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    nv_all, nf = len(v), len(f)
    # every count below is over the vertices faces use: unreferenced vertices (an OBJ file's
    # stray "v" lines) are reported, never indexed into
    topo = topology(f, nv_all)
    nv = topo["n_vertices"]
    rep: dict = dict(n_vertices=nv_all, n_faces=nf, n_unreferenced_vertices=int(nv_all - nv))
    if nf == 0:
        rep.update(n_edges=0, closed=False, n_components=0)
        return rep
    e = unique_edges(f, nv_all)
    el = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
    q = triangle_quality(v, f)
    fa = face_areas(v, f)
    n_comp = topo["n_components"]
    n_bedges = len(boundary_edges(f))
    if topo["edge_manifold"] or not n_bedges:
        n_loops = topo["n_boundary_loops"]
    else:  # topology() leaves the loops of a non-manifold mesh out; count them all the same
        n_loops = len(boundary_loops(f, nv_all))
    chi = topo["euler"]
    n_nm_v = len(topo["non_manifold_vertices"])
    n_nm_e = len(topo["non_manifold_edges"])
    sv = signed_volume(v, f)
    rep.update(
        n_edges=int(topo["n_edges"]),
        quality_min=float(q.min()),
        quality_mean=float(q.mean()),
        quality_p01=float(np.quantile(q, 0.01)),
        frac_quality_below_0_5=float((q < 0.5).mean()),
        edge_min=float(el.min()),
        edge_mean=float(el.mean()),
        edge_max=float(el.max()),
        edge_std=float(el.std()),
        n_degenerate_faces=int((fa <= 1e-12 * max(float(el.mean()) ** 2, 1e-300)).sum()),
        n_nonmanifold_edges=n_nm_e,
        edge_manifold=n_nm_e == 0,
        n_nonmanifold_vertices=n_nm_v,
        vertex_manifold=n_nm_v == 0,
        n_components=int(n_comp),
        n_boundary_edges=int(n_bedges),
        n_boundary_loops=int(n_loops),
        closed=n_bedges == 0,
        euler_characteristic=int(chi),
        genus=float((2 * n_comp - n_loops - chi) / 2.0),
        oriented=_oriented(f, nv_all, topo),
        signed_volume=float(sv),
        outward=bool(sv > 0),
        area=float(fa.sum()),
    )
    if rep["genus"] == int(rep["genus"]):
        rep["genus"] = int(rep["genus"])
    return rep


def _oriented(f, n, topo) -> bool:
    """Every two-face edge used once in each direction, and no directed edge used twice (which
    only a non-manifold edge can do: topology() does not look at those)."""
    if not topo["consistent"]:
        return False
    if len(topo["non_manifold_edges"]) == 0:
        return True
    dkey = f.reshape(-1) * n + f[:, [1, 2, 0]].reshape(-1)
    return bool(len(np.unique(dkey)) == len(dkey))
