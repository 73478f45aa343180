"""Tests of uv._seam: picking, geodesic paths, cuts, seam maps; btc's Drosophila mesh."""

from __future__ import annotations

import numpy as np
import pytest

from napari_tissue_cartography import datasets
from napari_tissue_cartography import uv as U
from napari_tissue_cartography.types import InputError, Mesh
from napari_tissue_cartography.mesh import boundary_loops
from _uv_meshes import load_obj, open_cylinder, plane_grid, torus, unit_sphere


def test_closest_vertices_and_far_points():
    m = unit_sphere(12, 24)
    idx = np.array([0, 5, 77, m.n_vertices - 1])
    p = m.vertices[idx] * 1.01
    assert np.array_equal(U.closest_vertices(m, p), idx)
    assert np.array_equal(U.closest_vertices(m, m.vertices[5]), [5])
    with pytest.raises(InputError, match="point 1 .* from the surface"):
        U.closest_vertices(m, [m.vertices[0], [5.0, 5.0, 5.0]])


def test_geodesic_path_on_grid_and_sphere():
    m = plane_grid(nx=10, ny=6)
    # along the bottom row: a straight edge path of length 10
    path = U.geodesic_path(m, [0, 10])
    assert np.array_equal(path, np.arange(11))
    # through a middle stop
    p2 = U.geodesic_path(m, [0, 5 * 11 + 5, 10])
    assert p2[0] == 0 and p2[-1] == 10 and 5 * 11 + 5 in p2
    # sphere: pole to pole along a meridian (n_lat - 1 rings + 2 poles), length ~ pi
    s = unit_sphere(24, 48)
    long_y = datasets.ellipsoid_mesh(semi_axes=(1, 2, 1), n_lat=24, n_lon=48)
    assert sorted(U.principal_poles(long_y).tolist()) == [0, s.n_vertices - 1]
    path = U.geodesic_path(s, [0, s.n_vertices - 1])
    assert len(path) == 25
    length = np.linalg.norm(np.diff(s.vertices[path], axis=0), axis=1).sum()
    assert length == pytest.approx(24 * 2 * np.sin(np.pi / 48))  # chords of the meridian
    with pytest.raises(InputError):
        U.geodesic_path(s, [3])


def test_cut_sphere_pole_to_pole_gives_a_flip_free_disk():
    s = unit_sphere(24, 48)
    path = U.geodesic_path(s, [0, s.n_vertices - 1])
    cut, new_to_old = U.cut_along_path(s, path)
    # interior seam vertices are doubled, the two end points are not
    assert cut.n_vertices == s.n_vertices + len(path) - 2
    assert np.array_equal(cut.vertices, s.vertices[new_to_old])
    assert np.array_equal(new_to_old[cut.faces], s.faces)
    assert len(boundary_loops(cut.faces)) == 1
    for method in ("harmonic", "lscm", "slim"):
        out = U.uv_from_seam(s, path, method=method)
        assert np.array_equal(out.faces, s.faces) and np.array_equal(out.vertices, s.vertices)
        q = U.uv_quality(out)
        assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0, method
        assert q["n_uv_boundary_loops"] == 1 and q["n_charts"] == 1, method
        assert out.uv.min() >= 0 and out.uv.max() <= 1
    # seam vertices have two UV copies, the others one
    copies = np.bincount(out.faces.ravel()[np.unique(out.uv_faces.ravel(), return_index=True)[1]], minlength=s.n_vertices)
    assert np.all(copies[path[1:-1]] == 2)
    assert np.all(np.delete(copies, path[1:-1]) == 1)


def test_cut_rejects_bad_paths():
    s = unit_sphere(12, 24)
    with pytest.raises(InputError, match="not an edge"):
        U.cut_along_path(s, [0, s.n_vertices - 1])
    with pytest.raises(InputError, match="closed"):
        U.cut_along_path(s, [1, 2, 3, 1])
    with pytest.raises(InputError, match="simple"):
        U.cut_along_path(s, [1, 2, 1, 25])
    with pytest.raises(InputError, match="at least 2"):
        U.cut_along_path(s, [1])
    # a tube cut along a path that does not join its two loops is still a tube
    c = open_cylinder(n_along=10)
    inner = [5, 6, 7]  # along the tube in the middle, away from both ends
    with pytest.raises(InputError, match="does not give a disk"):
        U.cut_along_path(c, inner)
    # a torus cut along an open path is a slit torus, not a disk
    t = torus()
    with pytest.raises(InputError, match="does not give a disk"):
        U.uv_from_seam(t, [0, 12, 24, 36])  # vertices (i, 0), i = 0..3: edges along u
    # ...while a path from one loop to the other cuts the tube into a disk
    cut, _ = U.cut_along_path(c, np.arange(11))
    assert len(boundary_loops(cut.faces)) == 1


def test_drosophila_seam_from_pole_to_pole(shared_data):
    m = load_obj(shared_data / "drosophila" / "Drosophila_CAAX-mCherry_mesh_uv.obj")
    # closed genus 0 (Euler 2, no boundary)
    assert len(boundary_loops(m.faces)) == 0
    # Blender's own UV map of this file: three charts, no flipped triangles
    qf = U.uv_quality(m)
    assert qf["n_charts"] == 3 and qf["n_flipped"] == 0
    plain = Mesh(m.vertices, m.faces)
    poles = U.principal_poles(plain)
    # the embryo's long axis is its mesh-x (the stack's z for this file): ~500 µm apart
    d = plain.vertices[poles[1]] - plain.vertices[poles[0]]
    assert np.argmax(np.abs(d)) == int(np.argmax(np.ptp(plain.vertices, axis=0)))
    # picked points (µm) 1 µm off the surface snap back to the poles
    n = plain.normals[poles]
    assert np.array_equal(U.closest_vertices(plain, plain.vertices[poles] + n), poles)
    path = U.geodesic_path(plain, poles)
    out = U.uv_from_seam(plain, path)
    q = U.uv_quality(out)
    assert np.array_equal(out.faces, m.faces)
    assert q["n_flipped"] == 0 and q["n_uv_boundary_loops"] == 1 and q["n_charts"] == 1
    assert q["conformal_p95"] < 1.5
    qs = U.uv_quality(U.uv_spherical(plain))
    assert qs["n_flipped"] <= 2  # the pole fans of an irregular mesh


def test_edge_graph_matches_the_former_hand_built_graph():
    """uv._common.edge_graph (on _geometry.unique_edges) against uv.py's former _edge_graph."""
    import scipy.sparse as sp

    from napari_tissue_cartography.uv._common import edge_graph

    def former(vertices, faces):
        f = np.asarray(faces, dtype=np.int64)
        n = len(vertices)
        a, b = f.ravel(), f[:, [1, 2, 0]].ravel()
        k = np.unique(np.minimum(a, b) * n + np.maximum(a, b))
        e = np.stack([k // n, k % n], axis=1)
        w = np.maximum(np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1), 1e-12)
        i, j = np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]])
        return sp.coo_matrix((np.concatenate([w, w]), (i, j)), shape=(n, n)).tocsr()

    for m in (unit_sphere(12, 24), open_cylinder(), plane_grid()):
        v = m.vertices.copy()
        v[3] = v[4]  # a zero-length edge keeps a tiny weight
        g, ref = edge_graph(v, m.faces), former(v, m.faces)
        assert g.shape == ref.shape and (g != ref).nnz == 0
        assert g.nnz == ref.nnz
