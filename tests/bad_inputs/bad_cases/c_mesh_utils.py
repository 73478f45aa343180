"""Mesh utilities (face_areas, vertex_normals, boundary_loops, surface_area, components,
orient_outward, split_seams, mesh_hash): indices, degenerate and empty meshes."""

from __future__ import annotations

import numpy as np

from _harness import case

from ._common import InputError, finite, ntc, one_triangle, sheet, sphere, tetra

V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)


@case("mesh_utils", raises=(InputError, r"faces"))
def face_areas_negative_index():
    ntc.face_areas(V, np.array([[0, 1, -1]]))


@case("mesh_utils", raises=(InputError, r"faces"))
def face_areas_index_out_of_range():
    ntc.face_areas(V, np.array([[0, 1, 4]]))


@case("mesh_utils", raises=(InputError, r"faces"))
def face_areas_float_faces():
    ntc.face_areas(V, np.array([[0, 1, 2.5]]))


@case("mesh_utils", raises=(InputError, r"faces"))
def face_areas_wrong_shape():
    ntc.face_areas(V, np.array([0, 1, 2]))


@case("mesh_utils", raises=(InputError, r"vertices"))
def face_areas_vertices_2d():
    ntc.face_areas(V[:, :2], np.array([[0, 1, 2]]))


@case("mesh_utils", raises=(InputError, r"vertices"))
def face_areas_vertices_nan():
    v = V.copy()
    v[0, 0] = np.nan
    ntc.face_areas(v, np.array([[0, 1, 2]]))


@case("mesh_utils", ok=True)
def face_areas_empty_faces():
    a = ntc.face_areas(V, np.zeros((0, 3), int))
    assert a.shape == (0,)


@case("mesh_utils", raises=(InputError, r"faces"))
def boundary_loops_negative_index():
    ntc.boundary_loops(np.array([[0, 1, -2]]))


@case("mesh_utils", raises=(InputError, r"faces|n_vertices"))
def boundary_loops_index_beyond_n_vertices():
    ntc.boundary_loops(np.array([[0, 1, 7]]), n_vertices=3)


@case("mesh_utils", raises=(InputError, r"n_vertices"))
def boundary_loops_n_vertices_negative():
    ntc.boundary_loops(np.array([[0, 1, 2]]), n_vertices=-1)


@case("mesh_utils", ok=True)
def boundary_loops_closed_is_empty():
    m = tetra()
    assert ntc.boundary_loops(m.faces) == []


@case("mesh_utils", ok=True)
def boundary_loops_sheet_one_loop():
    m = sheet(5, uv=False)
    loops = ntc.boundary_loops(m.faces)
    assert len(loops) == 1 and len(loops[0]) == 16


@case("mesh_utils", raises=(InputError, r"faces"))
def vertex_normals_index_out_of_range():
    ntc.vertex_normals(V, np.array([[0, 1, 9]]))


@case("mesh_utils", ok=True, warns=r"degenerate|zero")
def vertex_normals_only_triangle_degenerate():
    v = np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0]], float)
    n = ntc.vertex_normals(v, np.array([[0, 1, 2]]))
    assert finite(n)


@case("mesh_utils", ok=True)
def vertex_normals_unit_length():
    m = sphere()
    n = ntc.vertex_normals(m.vertices, m.faces)
    assert np.allclose(np.linalg.norm(n, axis=1), 1)


@case("mesh_utils", ok=True)
def surface_area_sphere():
    m = sphere(r=10.0, n_lat=40, n_lon=80)
    a = ntc.surface_area(m)
    assert abs(a - 4 * np.pi * 100) / (4 * np.pi * 100) < 0.01


@case("mesh_utils", ok=True)
def surface_area_degenerate_zero():
    m = ntc.Mesh(np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0]], float), np.array([[0, 1, 2]]))
    assert ntc.surface_area(m) == 0


@case("mesh_utils", ok=True)
def connected_components_two():
    a, b = tetra(), tetra()
    m = ntc.Mesh(np.vstack([a.vertices, b.vertices + 20]), np.vstack([a.faces, b.faces + 4]))
    n, labels = ntc.connected_components(m)
    assert n == 2 and len(set(labels.tolist())) == 2


@case("mesh_utils", ok=True)
def largest_component_picks_bigger():
    a, b = sphere(), tetra()
    m = ntc.Mesh(np.vstack([a.vertices, b.vertices + 100]), np.vstack([a.faces, b.faces + a.n_vertices]))
    out = ntc.largest_component(m)
    assert out.n_faces == a.n_faces


@case("mesh_utils", ok=True)
def orient_outward_inverted_tetra():
    m = tetra()
    inv = ntc.Mesh(m.vertices, m.faces[:, ::-1])
    out = ntc.orient_outward(inv)
    c = out.vertices.mean(0)
    n = ntc.vertex_normals(out.vertices, out.faces)
    assert np.all(np.sum((out.vertices - c) * n, axis=1) > 0)


@case("mesh_utils", ok=True)
def remove_unreferenced_keeps_used():
    m = tetra()
    m2 = ntc.Mesh(np.vstack([m.vertices, [[9, 9, 9]]]), m.faces)
    out, idx = ntc.remove_unreferenced_vertices(m2)
    assert out.n_vertices == 4


@case("mesh_utils", ok=True)
def split_seams_sphere():
    m = sphere()
    out, *_ = ntc.split_seams(m)
    assert out.n_vertices >= m.n_vertices and out.n_faces == m.n_faces


@case("mesh_utils", raises=(InputError, r"uv"))
def split_seams_without_uv():
    ntc.split_seams(tetra())


@case("mesh_utils", ok=True)
def mesh_hash_stable():
    assert ntc.mesh_hash(tetra()) == ntc.mesh_hash(tetra())


@case("mesh_utils", ok=True)
def mesh_hash_single_triangle():
    assert isinstance(ntc.mesh_hash(one_triangle()), str)
