"""Projection (project, project_vertices, uv_to_3d): sizes, offsets, grids, channels."""

from __future__ import annotations

import numpy as np

from _harness import case

from ._common import InputError, ball_volume, finite, ntc, sheet, sphere, tetra


def _vm():
    return ball_volume(24, 9.0), sphere(r=5.0, center=(11.5, 11.5, 11.5))


@case("projection", raises=(InputError, r"size"))
def project_size_huge():
    v, m = _vm()
    ntc.project(v, m, 10**6)


@case("projection", raises=(InputError, r"size"))
def project_size_zero():
    v, m = _vm()
    ntc.project(v, m, 0)


@case("projection", raises=(InputError, r"size"))
def project_size_negative():
    v, m = _vm()
    ntc.project(v, m, (-4, 8))


@case("projection", raises=(InputError, r"size"))
def project_size_string():
    v, m = _vm()
    ntc.project(v, m, "big")


@case("projection", raises=(InputError, r"size"))
def project_size_float_fraction():
    v, m = _vm()
    ntc.project(v, m, 8.5)


@case("projection", raises=(InputError, r"offsets"))
def project_offsets_huge_count():
    v, m = _vm()
    ntc.project(v, m, 64, offsets=np.linspace(-1, 1, 10**6))


@case("projection", raises=(InputError, r"offsets"))
def project_offsets_nan():
    v, m = _vm()
    ntc.project(v, m, 8, offsets=(0.0, np.nan))


@case("projection", raises=(InputError, r"offsets"))
def project_offsets_empty():
    v, m = _vm()
    ntc.project(v, m, 8, offsets=())


@case("projection", raises=(InputError, r"grid"))
def project_grid_unknown():
    v, m = _vm()
    ntc.project(v, m, 8, grid="hex")


@case("projection", raises=(InputError, r"order"))
def project_order_unknown():
    v, m = _vm()
    ntc.project(v, m, 8, order=7)


@case("projection", raises=(InputError, r"dilate"))
def project_dilate_negative():
    v, m = _vm()
    ntc.project(v, m, 8, dilate=-1)


@case("projection", raises=(InputError, r"dilate"))
def project_dilate_huge():
    v, m = _vm()
    ntc.project(v, m, 8, dilate=10**7)


@case("projection", raises=(InputError, r"channels"))
def project_channels_out_of_range():
    v, m = _vm()
    ntc.project(v, m, 8, channels=[3])


@case("projection", raises=(InputError, r"channels"))
def project_channels_empty():
    v, m = _vm()
    ntc.project(v, m, 8, channels=[])


@case("projection", raises=(InputError, r"(volume|data|channel)"))
def project_zero_channel_volume():
    _, m = _vm()
    ntc.project(np.zeros((0, 24, 24, 24), np.float32), m, 8)


@case("projection", raises=(InputError, r"(volume|data).*(empty|size|zero)"))
def project_empty_volume():
    _, m = _vm()
    ntc.project(np.zeros((1, 0, 24, 24), np.float32), m, 8)


@case("projection", raises=(InputError, r"uv"))
def project_mesh_without_uv():
    v, _ = _vm()
    ntc.project(v, tetra(), 8)


@case("projection", raises=(InputError, r"(volume|data).*complex"))
def project_complex_volume():
    v, m = _vm()
    ntc.project(v.astype(np.complex64), m, 8)


@case("projection", raises=(InputError, r"spacing"))
def project_spacing_string():
    v, m = _vm()
    ntc.project(v, m, 8, spacing="1")


@case("projection", ok=True)
def project_mesh_outside_volume_is_nan_or_zero():
    v, m = _vm()
    far = m.copy(vertices=m.vertices + 1000)
    p = ntc.project(v, far, 8)
    d = p.data[:, :, p.mask] if p.mask.any() else p.data
    assert np.all((d == 0) | np.isnan(d))


@case("projection", ok=True)
def project_one_row():
    v, m = _vm()
    p = ntc.project(v, m, (1, 8))
    assert p.data.shape[-2:] == (1, 8)


@case("projection", ok=True)
def project_integer_volume():
    v, m = _vm()
    p = ntc.project((v * 100).astype(np.uint16), m, 8)
    assert p.data.shape[-2:] == (8, 8)


@case("projection", raises=(InputError, r"offsets"))
def project_vertices_offsets_nan():
    v, m = _vm()
    ntc.project_vertices(v, m, offsets=(np.nan,))


@case("projection", raises=(InputError, r"(volume|data|channel)"))
def project_vertices_zero_channels():
    _, m = _vm()
    ntc.project_vertices(np.zeros((0, 8, 8, 8), np.float32), m)


@case("projection", ok=True)
def project_vertices_shape():
    v, m = _vm()
    out = ntc.project_vertices(v, m, offsets=(0.0, 1.0))
    assert out.shape[-1] == m.n_vertices or out.shape[0] == m.n_vertices


@case("projection", raises=(InputError, r"size"))
def uv_to_3d_size_huge():
    ntc.uv_to_3d(sheet(), 10**6)


@case("projection", raises=(InputError, r"uv"))
def uv_to_3d_without_uv():
    ntc.uv_to_3d(tetra(), 8)


@case("projection", raises=(InputError, r"grid"))
def uv_to_3d_grid_unknown():
    ntc.uv_to_3d(sheet(), 8, grid="hex")


@case("projection", ok=True)
def uv_to_3d_single_triangle_degenerate_normals_finite():
    v = np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0]], float)
    m = ntc.Mesh(v, np.array([[0, 1, 2]]), uv=np.array([[0, 0], [1, 0], [0, 1.0]]), uv_faces=np.array([[0, 1, 2]]))
    try:
        pos, nrm = ntc.uv_to_3d(m, 8)
    except InputError as e:
        assert "degenerate" in str(e) or "area" in str(e), e
        return
    ok = ~np.isnan(pos).any(axis=0)
    n = nrm[:, ok]
    assert n.size == 0 or np.allclose(np.linalg.norm(n, axis=0), 1), "zero-length normals"


@case("projection", ok=True)
def project_sheet_values():
    m = sheet(6, 10.0, z=5.0)
    vol = np.zeros((1, 12, 12, 12), np.float32)
    vol[0, 5] = 3.0
    p = ntc.project(vol, m, 8)
    assert np.allclose(p.data[0, 0][p.mask], 3.0)
