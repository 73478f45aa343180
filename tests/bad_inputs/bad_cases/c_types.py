"""Data types (Mesh, Volume, Projection): construction with bad arrays."""

from __future__ import annotations

import numpy as np

from _harness import case

from ._common import InputError, ntc

V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
F = np.array([[0, 1, 2]])


@case("types", raises=(InputError, r"faces"))
def mesh_negative_face_index():
    ntc.Mesh(V, np.array([[0, 1, -1]]))


@case("types", raises=(InputError, r"faces"))
def mesh_face_index_out_of_range():
    ntc.Mesh(V, np.array([[0, 1, 3]]))


@case("types", raises=(InputError, r"faces"))
def mesh_faces_float_fraction():
    ntc.Mesh(V, np.array([[0, 1, 1.5]]))


@case("types", raises=(InputError, r"faces"))
def mesh_faces_quads():
    ntc.Mesh(np.vstack([V, [[1, 1, 0]]]), np.array([[0, 1, 2, 3]]))


@case("types", raises=(InputError, r"vertices"))
def mesh_vertices_2d():
    ntc.Mesh(V[:, :2], F)


@case("types", raises=(InputError, r"vertices"))
def mesh_vertices_inf():
    v = V.copy()
    v[1, 1] = np.inf
    ntc.Mesh(v, F)


@case("types", raises=(InputError, r"vertices"))
def mesh_vertices_strings():
    ntc.Mesh([["a", "b", "c"]] * 3, F)


@case("types", raises=(InputError, r"uv"))
def mesh_uv_nan():
    ntc.Mesh(V, F, uv=np.array([[0, 0], [1, np.nan], [0, 1]]), uv_faces=F)


@case("types", raises=(InputError, r"uv_faces"))
def mesh_uv_faces_wrong_rows():
    ntc.Mesh(V, F, uv=np.zeros((3, 2)), uv_faces=np.vstack([F, F]))


@case("types", raises=(InputError, r"uv_faces"))
def mesh_uv_faces_out_of_range():
    ntc.Mesh(V, F, uv=np.zeros((3, 2)), uv_faces=np.array([[0, 1, 5]]))


@case("types", raises=(InputError, r"normals"))
def mesh_normals_wrong_rows():
    ntc.Mesh(V, F, normals=np.zeros((2, 3)))


@case("types", raises=(InputError, r"uv"))
def mesh_uv_3_columns():
    ntc.Mesh(V, F, uv=np.zeros((3, 3)), uv_faces=F)


@case("types", raises=(InputError, r"(volume|data)"))
def volume_2d():
    ntc.Volume(np.zeros((4, 4)))


@case("types", raises=(InputError, r"(volume|data)"))
def volume_5d():
    ntc.Volume(np.zeros((1, 1, 4, 4, 4)))


@case("types", raises=(InputError, r"spacing"))
def volume_spacing_string():
    ntc.Volume(np.zeros((4, 4, 4)), spacing="1")


@case("types", raises=(InputError, r"spacing"))
def volume_spacing_zero():
    ntc.Volume(np.zeros((4, 4, 4)), spacing=0)


@case("types", raises=(InputError, r"spacing"))
def volume_spacing_inf():
    ntc.Volume(np.zeros((4, 4, 4)), spacing=(1, np.inf, 1))


@case("types", raises=(InputError, r"channel_names"))
def volume_channel_names_count():
    ntc.Volume(np.zeros((2, 4, 4, 4)), channel_names=["a"])


@case("types", raises=(InputError, r"(volume|data).*(empty|size|zero)"))
def volume_empty_axis():
    ntc.Volume(np.zeros((1, 4, 0, 4)))


@case("types", raises=(InputError, r"(volume|data).*(complex)"))
def volume_complex():
    ntc.Volume(np.zeros((1, 4, 4, 4), np.complex64))


@case("types", raises=(InputError, r"(volume|data)"))
def volume_object_dtype():
    ntc.Volume(np.full((1, 2, 2, 2), None, dtype=object))


@case("types", raises=(InputError, r"projection data"))
def projection_data_3d():
    ntc.Projection(np.zeros((1, 4, 4)), np.zeros((3, 4, 4)), np.zeros((3, 4, 4)), np.zeros(1))


@case("types", raises=(InputError, r"positions"))
def projection_positions_shape():
    ntc.Projection(np.zeros((1, 1, 4, 4)), np.zeros((3, 4, 5)), np.zeros((3, 4, 4)), np.zeros(1))


@case("types", raises=(InputError, r"offsets"))
def projection_offsets_count():
    ntc.Projection(np.zeros((1, 1, 4, 4)), np.zeros((3, 4, 4)), np.zeros((3, 4, 4)), np.zeros(2))


@case("types", raises=(InputError, r"grid"))
def projection_grid_unknown():
    ntc.Projection(np.zeros((1, 1, 4, 4)), np.zeros((3, 4, 4)), np.zeros((3, 4, 4)), np.zeros(1), grid="hex")


@case("types", raises=(InputError, r"(projection data|channel)"))
def projection_zero_channels():
    ntc.Projection(np.zeros((0, 1, 4, 4)), np.zeros((3, 4, 4)), np.zeros((3, 4, 4)), np.zeros(1))


@case("types", raises=(InputError, r"spacing"))
def projection_spacing_negative():
    ntc.Projection(np.zeros((1, 1, 4, 4)), np.zeros((3, 4, 4)), np.zeros((3, 4, 4)), np.zeros(1), spacing=np.array([-1.0, 1, 1]))
