"""Tests of uv._tube: tube maps of a cylinder, a closed elongated surface and btc's midgut."""

from __future__ import annotations

import numpy as np
import pytest

from napari_tissue_cartography import datasets
from napari_tissue_cartography import uv as U
from napari_tissue_cartography.types import InputError, Mesh
from napari_tissue_cartography.mesh import signed_volume
from _uv_meshes import flat_disk, load_obj, open_cylinder


def test_tube_of_a_cylinder_is_an_isometric_rectangle():
    r, L, n = 5.0, 40.0, 32
    c = open_cylinder(r, L, n_around=n)
    out = U.uv_tube(c)
    assert np.array_equal(out.faces, c.faces)
    q = U.uv_quality(out)
    assert q["n_flipped"] == 0 and q["n_charts"] == 1 and q["n_uv_boundary_loops"] == 1
    # the prism is developable: the map is an isometry up to scale
    assert q["conformal_max"] < 1 + 1e-6
    assert max(abs(q["area_log_min"]), abs(q["area_log_max"])) < 1e-6
    ext = out.uv.max(0) - out.uv.min(0)
    perimeter = n * 2 * r * np.sin(np.pi / n)
    assert ext[0] / ext[1] == pytest.approx(perimeter / L, rel=1e-6)
    # v runs along the axis (Y), u around it
    v_of_vertex = np.zeros(c.n_vertices)
    v_of_vertex[out.faces.ravel()] = out.uv[out.uv_faces.ravel(), 1]
    y = c.vertices[:, 1]
    np.testing.assert_allclose((v_of_vertex - v_of_vertex.min()) / ext[1], y / L, atol=1e-9)
    # ends[0] near the far loop (y = L) puts v = 0 there
    far = int(np.argmax(y))
    rev = U.uv_tube(c, ends=[far, 0])
    v_rev = np.zeros(c.n_vertices)
    v_rev[rev.faces.ravel()] = rev.uv[rev.uv_faces.ravel(), 1]
    np.testing.assert_allclose((v_rev - v_rev.min()) / ext[1], 1 - y / L, atol=1e-9)


def test_tube_of_a_closed_elongated_surface_has_caps():
    e = datasets.ellipsoid_mesh(semi_axes=(10.0, 30.0, 10.0), n_lat=32, n_lon=32)
    out = U.uv_tube(e)
    assert np.array_equal(out.faces, e.faces)
    q = U.uv_quality(out)
    assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0
    assert q["n_charts"] == 3  # the rectangle and two caps
    assert out.uv.min() >= 0 and out.uv.max() <= 1
    part = U.uv_tube(e, caps="none")
    qp = U.uv_quality(part)
    assert qp["n_charts"] == 1 and 0 < qp["n_faces_without_uv"] < e.n_faces // 3
    with pytest.raises(InputError, match="not a tube"):
        U.uv_tube(flat_disk())
    with pytest.raises(InputError, match="cap_size"):
        U.uv_tube(e, cap_size=0.7)


def test_midgut_tube(shared_data):
    m = load_obj(shared_data / "midgut" / "meshes" / "mesh_01.obj")
    assert signed_volume(m.vertices, m.faces) < 0  # btc's midgut winds inward; legal here
    out = U.uv_tube(m)
    q = U.uv_quality(out)
    assert np.array_equal(out.faces, m.faces)
    assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0 and q["n_charts"] == 3
    assert np.median(q["conformal_distortion_per_face"]) < 1.1
    assert out.uv.min() >= 0 and out.uv.max() <= 1
