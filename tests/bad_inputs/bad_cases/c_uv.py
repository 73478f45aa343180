"""UV maps (uv_disk, uv_spherical, uv_tube, uv_axis, uv_cylindrical, uv_atlas, uv_from_seam,
normalize_uv, face_to_vertex, closest_vertices, geodesic_path, cut_along_path, uv_quality)."""

from __future__ import annotations

import numpy as np

from _harness import case

from ._common import InputError, finite, ntc, one_triangle, sheet, sphere_plain, tetra


def _twisted_sheet():
    """A sheet with one face wound the other way (inconsistent winding, still a disk)."""
    m = sheet(5, uv=False)
    f = m.faces.copy()
    f[3] = f[3][::-1]
    return ntc.Mesh(m.vertices, f)


@case("uv", raises=(InputError, r"(disk|boundary|closed)"))
def uv_disk_closed_mesh():
    ntc.uv_disk(sphere_plain())


@case("uv", raises=(InputError, r"wind|orient"))
def uv_disk_inconsistent_winding_named():
    ntc.uv_disk(_twisted_sheet())


@case("uv", raises=(InputError, r"method"))
def uv_disk_method_unknown():
    ntc.uv_disk(sheet(uv=False), method="magic")


@case("uv", raises=(InputError, r"boundary"))
def uv_disk_boundary_unknown():
    ntc.uv_disk(sheet(uv=False), method="harmonic", boundary="triangle")


@case("uv", raises=(InputError, r"margin"))
def uv_disk_margin_too_big():
    ntc.uv_disk(sheet(uv=False), margin=0.6)


@case("uv", raises=(InputError, r"margin"))
def uv_disk_margin_negative():
    ntc.uv_disk(sheet(uv=False), margin=-0.1)


@case("uv", raises=(InputError, r"n_iter"))
def uv_disk_n_iter_negative():
    ntc.uv_disk(sheet(uv=False), method="arap", n_iter=-1)


@case("uv", ok=True)
def uv_disk_sheet_in_unit_square():
    m = ntc.uv_disk(sheet(uv=False))
    assert m.has_uv and m.uv.min() >= -1e-9 and m.uv.max() <= 1 + 1e-9


@case("uv", ok=True)
def uv_disk_single_triangle():
    m = ntc.uv_disk(one_triangle())
    assert m.has_uv and finite(m.uv)


@case("uv", raises=(InputError, r"(degenerate|zero area|area)"))
def uv_disk_zero_area_mesh():
    v = np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0], [0, 3, 0]], float)
    ntc.uv_disk(ntc.Mesh(v, np.array([[0, 1, 2], [1, 3, 2]])))


@case("uv", raises=(InputError, r"center"))
def uv_spherical_center_nan():
    ntc.uv_spherical(sphere_plain(), center=(np.nan, 0, 0))


@case("uv", raises=(InputError, r"axis"))
def uv_spherical_axis_zero_vector():
    ntc.uv_spherical(sphere_plain(), axis=(0, 0, 0))


@case("uv", raises=(InputError, r"axis"))
def uv_axis_axis_out_of_range():
    ntc.uv_axis(sheet(uv=False), axis=5)


@case("uv", raises=(InputError, r"axis"))
def uv_cylindrical_axis_wrong_length():
    ntc.uv_cylindrical(sphere_plain(), axis=(1, 0))


@case("uv", raises=(InputError, r"caps"))
def uv_tube_caps_unknown():
    ntc.uv_tube(sphere_plain(), caps="hats")


@case("uv", raises=(InputError, r"cap_size"))
def uv_tube_cap_size_negative():
    ntc.uv_tube(sphere_plain(), cap_size=-0.5)


@case("uv", raises=(InputError, r"ends"))
def uv_tube_ends_out_of_range():
    ntc.uv_tube(sphere_plain(), ends=(0, 10**6))


@case("uv", raises=(InputError, r"resolution"))
def uv_atlas_resolution_huge():
    ntc.uv_atlas(sheet(uv=False), resolution=10**7)


@case("uv", raises=(InputError, r"resolution"))
def uv_atlas_resolution_zero():
    ntc.uv_atlas(sheet(uv=False), resolution=0)


@case("uv", raises=(InputError, r"padding"))
def uv_atlas_padding_negative():
    ntc.uv_atlas(sheet(uv=False), padding=-1)


@case("uv", raises=(InputError, r"uv"))
def uv_atlas_pack_only_without_uv():
    ntc.uv_atlas(tetra(), pack_only=True)


@case("uv", raises=(InputError, r"path_vertices"))
def uv_from_seam_index_out_of_range():
    ntc.uv_from_seam(sphere_plain(), [0, 10**6])


@case("uv", raises=(InputError, r"path_vertices"))
def uv_from_seam_empty_path():
    ntc.uv_from_seam(sphere_plain(), [])


@case("uv", raises=(InputError, r"uv"))
def normalize_uv_nan():
    ntc.normalize_uv(np.array([[0, 0], [np.nan, 1], [1, 1]]))


@case("uv", raises=(InputError, r"uv"))
def normalize_uv_wrong_shape():
    ntc.normalize_uv(np.zeros((3, 3)))


@case("uv", raises=(InputError, r"margin"))
def normalize_uv_margin_half():
    ntc.normalize_uv(np.array([[0, 0], [1, 0], [0, 1.0]]), margin=0.5)


@case("uv", raises=(InputError, r"normalize_uv: all UV coordinates coincide"))
def normalize_uv_single_point():
    ntc.normalize_uv(np.array([[0.3, 0.3]]))


@case("uv", raises=(InputError, r"per_face"))
def face_to_vertex_wrong_length():
    ntc.face_to_vertex(tetra(), np.zeros(3))


@case("uv", raises=(InputError, r"points"))
def closest_vertices_wrong_shape():
    ntc.closest_vertices(tetra(), np.zeros((2, 2)))


@case("uv", raises=(InputError, r"points"))
def closest_vertices_nan():
    ntc.closest_vertices(tetra(), np.array([[np.nan, 0, 0]]))


@case("uv", raises=(InputError, r"max_distance"))
def closest_vertices_max_distance_negative():
    ntc.closest_vertices(tetra(), np.zeros((1, 3)), max_distance=-1)


@case("uv", raises=(InputError, r"vertex_indices"))
def geodesic_path_index_out_of_range():
    ntc.geodesic_path(sphere_plain(), [0, 10**6])


@case("uv", raises=(InputError, r"vertex_indices"))
def geodesic_path_negative_index():
    ntc.geodesic_path(sphere_plain(), [0, -3])


@case("uv", raises=(InputError, r"vertex_indices"))
def geodesic_path_single_vertex():
    ntc.geodesic_path(sphere_plain(), [0])


@case("uv", raises=(InputError, r"(vertex_indices|connected|component|path)"))
def geodesic_path_disconnected():
    a, b = tetra(), tetra()
    m = ntc.Mesh(np.vstack([a.vertices, b.vertices + 20]), np.vstack([a.faces, b.faces + 4]))
    ntc.geodesic_path(m, [0, 5])


@case("uv", raises=(InputError, r"path_vertices"))
def cut_along_path_out_of_range():
    ntc.cut_along_path(sphere_plain(), [0, 1, 10**6])


@case("uv", raises=(InputError, r"uv"))
def uv_quality_without_uv():
    ntc.uv_quality(tetra())


@case("uv", ok=True)
def uv_quality_sheet_identity():
    q = ntc.uv_quality(sheet())
    assert isinstance(q, dict)


@case("uv", ok=True)
def principal_poles_sphere():
    p = ntc.principal_poles(sphere_plain())
    assert len(p) == 2 and p[0] != p[1]


@case("uv", raises=(InputError, r"(mesh|vertices|faces)"))
def principal_poles_single_triangle_degenerate():
    ntc.principal_poles(ntc.Mesh(np.zeros((3, 3)), np.array([[0, 1, 2]])))


# -- several seams, solver x boundary (uv._seams, uv._disk) -----------------------------------
def _pole_points(m):
    """Two points on the sphere's surface far apart (its first and last vertices)."""
    return m.vertices[[0, m.n_vertices - 1]]


@case("uv", raises=(InputError, r"seam_paths: seams must be a list"))
def seam_paths_not_a_list():
    ntc.seam_paths(sphere_plain(), 3.0)


@case("uv", raises=(InputError, r"seams\[1\] needs at least 2 points"))
def seam_paths_one_point_seam():
    m = sphere_plain()
    ntc.seam_paths(m, [_pole_points(m), _pole_points(m)[:1]])


@case("uv", raises=(InputError, r"seams\[0\]: .*from the surface"))
def seam_paths_point_off_surface():
    m = sphere_plain()
    ntc.seam_paths(m, [[m.vertices[0], [1e3, 1e3, 1e3]]])


@case("uv", raises=(InputError, r"seams\[0\] must be"))
def seam_paths_text_points():
    ntc.seam_paths(sphere_plain(), [["a", "b"]])


@case("uv", raises=(InputError, r"cut_along_paths: paths is empty"))
def cut_along_paths_empty():
    ntc.cut_along_paths(sphere_plain(), [])


@case("uv", raises=(InputError, r"paths\[0\] index out of range"))
def cut_along_paths_out_of_range():
    ntc.cut_along_paths(sphere_plain(), [[0, 10**6]])


@case("uv", raises=(InputError, r"does not give a disk.*closed loop"))
def cut_along_paths_closed_loop():
    m = sphere_plain()
    f = m.faces[0]
    ntc.cut_along_paths(m, [[f[0], f[1], f[2], f[0]]])


@case("uv", raises=(InputError, r"does not give a disk.*separate group"))
def uv_from_seams_seams_apart():
    m = sphere_plain()
    a, b = m.faces[0], m.faces[len(m.faces) // 2]
    ntc.uv_from_seams(m, [a[:2], b[:2]])


@case("uv", raises=(InputError, r"fixed boundary"))
def uv_from_seams_harmonic_free():
    m = sphere_plain()
    ntc.uv_from_seams(m, [m.faces[0][:2]], method="harmonic", boundary="free")


@case("uv", raises=(InputError, r"boundary must be one of"))
def uv_disk_boundary_hexagon():
    ntc.uv_disk(sheet(uv=False), method="lscm", boundary="hexagon")


@case("uv", ok=True)
def uv_disk_square_sheet():
    m = ntc.uv_disk(sheet(uv=False), method="arap", boundary="square")
    assert m.has_uv and ntc.uv_quality(m)["n_flipped"] == 0


@case("uv", ok=True)
def uv_from_seams_two_seams_joined():
    m = sphere_plain()
    paths = ntc.seam_paths(m, [_pole_points(m), [m.vertices[m.n_vertices // 2], m.vertices[m.n_vertices // 2 + 3]]])
    out = ntc.uv_from_seams(m, paths, method="lscm")
    assert ntc.uv_quality(out)["n_uv_boundary_loops"] == 1


@case("uv", raises=(InputError, r"seam_uv_edges: mesh has no UV map"))
def seam_uv_edges_without_uv():
    from napari_tissue_cartography import uv as U

    m = sphere_plain()
    U.seam_uv_edges(m, [m.faces[0][:2]])


# -- found in review (wip-rev-api) -------------------------------------------------------------

@case("uv", raises=(InputError, r"points: expected \(K, 3\) µm points"))
def uv_map_seam_points_not_numbers():
    # was ValueError: could not convert string to float
    from napari_tissue_cartography.pipeline import uv_map

    uv_map(sphere_plain(), "seam from points", points=[["a", "b", "c"], ["d", "e", "f"]])


@case("uv", raises=(InputError, r"points: expected \(K, 3\) µm points"))
def uv_map_seam_points_ragged():
    from napari_tissue_cartography.pipeline import uv_map

    uv_map(sphere_plain(), "seam from points", points=[[1.0, 2.0, 3.0], [1.0, 2.0]])
