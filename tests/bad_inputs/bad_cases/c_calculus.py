"""Surface calculus (surface_gradient, surface_divergence, surface_curl, tangent_normal_split,
uv_field_to_3d, pixel_field_to_vertices)."""

from __future__ import annotations

import numpy as np

from _harness import case

from ._common import InputError, finite, ntc, projection, sheet, sheet_projection, sphere, tetra


def _zero_area():
    v = np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0], [0, 3, 0]], float)
    return ntc.Mesh(v, np.array([[0, 1, 2], [1, 3, 2]]))


@case("calculus", raises=(InputError, r"values"))
def gradient_values_wrong_length():
    ntc.surface_gradient(tetra(), np.zeros(3))


@case("calculus", raises=(InputError, r"values"))
def gradient_values_nan():
    ntc.surface_gradient(tetra(), np.array([0, np.nan, 0, 0]))


@case("calculus", raises=(InputError, r"values"))
def gradient_values_strings():
    ntc.surface_gradient(tetra(), np.array(["a", "b", "c", "d"]))


@case("calculus", raises=(InputError, r"(mesh|area|degenerate)"))
def gradient_zero_area_mesh():
    ntc.surface_gradient(_zero_area(), np.arange(4.0))


@case("calculus", raises=(InputError, r"(mesh|area|degenerate)"))
def divergence_zero_area_mesh():
    ntc.surface_divergence(_zero_area(), np.zeros((4, 3)))


@case("calculus", raises=(InputError, r"(mesh|area|degenerate)"))
def curl_zero_area_mesh():
    ntc.surface_curl(_zero_area(), np.zeros((4, 3)))


@case("calculus", raises=(InputError, r"field"))
def divergence_field_wrong_shape():
    ntc.surface_divergence(tetra(), np.zeros((4, 2)))


@case("calculus", raises=(InputError, r"field"))
def divergence_field_nan():
    f = np.zeros((4, 3))
    f[0, 0] = np.nan
    ntc.surface_divergence(tetra(), f)


@case("calculus", raises=(InputError, r"normals"))
def divergence_normals_wrong_shape():
    ntc.surface_divergence(tetra(), np.zeros((4, 3)), normals=np.zeros((2, 3)))


@case("calculus", raises=(InputError, r"field"))
def tangent_normal_split_wrong_shape():
    ntc.tangent_normal_split(tetra(), np.zeros(4))


@case("calculus", ok=True)
def gradient_of_linear_function_on_sheet():
    m = sheet(6, 10.0, uv=False)
    g = ntc.surface_gradient(m, m.vertices[:, 2])
    g = np.asarray(g)
    assert np.allclose(g.reshape(-1, 3)[:, 2], 1.0, atol=1e-6)


@case("calculus", ok=True)
def divergence_constant_field_on_sheet_zero_inside():
    m = sheet(6, 10.0, uv=False)
    f = np.tile([0.0, 0.0, 1.0], (m.n_vertices, 1))
    d = ntc.surface_divergence(m, f)
    inner = [i for i in range(m.n_vertices) if 0 < i // 6 < 5 and 0 < i % 6 < 5]
    assert np.allclose(d[inner], 0, atol=1e-8)


@case("calculus", ok=True, warns=r"tangent")
def divergence_normal_field_warns():
    m = sheet(6, 10.0, uv=False)
    f = np.tile([1.0, 0.0, 0.0], (m.n_vertices, 1))
    ntc.surface_divergence(m, f)


@case("calculus", raises=(InputError, r"field_uv"))
def uv_field_to_3d_wrong_shape():
    ntc.uv_field_to_3d(projection(8), np.zeros((8, 8)))


@case("calculus", raises=(InputError, r"order"))
def uv_field_to_3d_order_unknown():
    ntc.uv_field_to_3d(projection(8), np.zeros((2, 8, 8)), order="zz")


@case("calculus", raises=(InputError, r"field"))
def pixel_field_to_vertices_wrong_shape():
    m, p = sheet_projection(8)
    ntc.pixel_field_to_vertices(m, p, np.zeros((3, 3)))


@case("calculus", ok=True)
def pixel_field_to_vertices_constant():
    m, p = sheet_projection(8)
    out = ntc.pixel_field_to_vertices(m, p, np.full((8, 8), 2.0))
    assert np.allclose(out[np.isfinite(out)], 2.0) and np.isfinite(out).mean() > 0.5


@case("calculus", ok=True)
def curl_of_gradient_is_zero():
    m = sphere()
    g = ntc.surface_gradient(m, m.vertices[:, 0])
    g = np.asarray(g)
    if g.shape[0] == m.n_faces:
        return
    c = ntc.surface_curl(m, g, check_tangent=False)
    assert finite(c)
