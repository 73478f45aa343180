"""Tests of uv._disk: disk maps on surfaces with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from napari_tissue_cartography import uv as U
from napari_tissue_cartography.types import InputError, Mesh
from napari_tissue_cartography.mesh import boundary_loops
from _uv_meshes import flat_disk, hemisphere, open_cylinder, unit_sphere


@pytest.mark.parametrize("method", ["harmonic", "lscm", "arap", "slim"])
def test_flat_disk_is_mapped_isometrically(method):
    m = flat_disk()
    out = U.uv_disk(m, method=method)
    assert np.array_equal(out.faces, m.faces) and np.array_equal(out.vertices, m.vertices)
    q = U.uv_quality(out)
    assert q["n_flipped"] == 0 and not q["mirrored"]
    # a flat disk: every method reproduces it up to a similarity
    assert q["conformal_max"] < 1 + 1e-3
    assert max(abs(q["area_log_min"]), abs(q["area_log_max"])) < 5e-3
    assert out.uv.min() >= 0 and out.uv.max() <= 1
    # fits the unit square: one extent is 1, centred
    ext = out.uv.max(0) - out.uv.min(0)
    assert ext.max() == pytest.approx(1.0)
    np.testing.assert_allclose((out.uv.max(0) + out.uv.min(0)) / 2, 0.5, atol=1e-12)


def test_hemisphere_disk_maps():
    m = hemisphere()
    res = {meth: U.uv_quality(U.uv_disk(m, method=meth)) for meth in ("harmonic", "lscm", "arap", "slim")}
    for meth, q in res.items():
        assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0, meth
        assert q["n_uv_boundary_loops"] == 1 and q["n_charts"] == 1, meth
    # conformal maps are nearly angle preserving; area-preserving energies trade angles for area
    assert res["harmonic"]["conformal_mean"] < 1.08
    assert res["lscm"]["conformal_p95"] < 1.12
    assert res["slim"]["area_log_abs_mean"] < 0.7 * res["lscm"]["area_log_abs_mean"]
    assert res["arap"]["area_log_abs_mean"] < 0.8 * res["lscm"]["area_log_abs_mean"]
    # harmonic with a circle boundary: the boundary loop is on a circle in UV
    out = U.uv_disk(m, method="harmonic")
    bnd = boundary_loops(out.uv_faces)[0]
    r = np.linalg.norm(out.uv[bnd] - 0.5, axis=1)
    np.testing.assert_allclose(r, 0.5, atol=1e-9)


def test_disk_map_rejects_non_disks():
    with pytest.raises(InputError, match="closed .*uv_from_seam"):
        U.uv_disk(unit_sphere(12, 24))
    with pytest.raises(InputError, match="uv_tube"):
        U.uv_disk(open_cylinder())
    d = flat_disk()
    two = Mesh(np.concatenate([d.vertices, d.vertices + [0, 50, 0]]), np.concatenate([d.faces, d.faces + d.n_vertices]))
    with pytest.raises(InputError, match="2 connected components"):
        U.uv_disk(two)
    # two fans touching at one vertex (a bowtie)
    v = np.array([[0, 0, 0], [0, 1, 0], [0, 1, 1], [0, -1, 0], [0, -1, -1]], float)
    with pytest.raises(InputError, match="vertex 0 is non-manifold"):
        U.uv_disk(Mesh(v, [[0, 1, 2], [0, 3, 4]]))
    # a fin: three faces on one edge
    v = np.array([[0, 0, 0], [0, 1, 0], [0, 0, 1], [0, 1, 1], [1, 0.5, 0.5], [0, -1, 0.5]], float)
    with pytest.raises(InputError, match="non-manifold edge"):
        U.uv_disk(Mesh(v, [[0, 1, 2], [1, 0, 3], [0, 1, 4]]))
    with pytest.raises(InputError, match="method"):
        U.uv_disk(d, method="magic")
    with pytest.raises(InputError, match="harmonic"):
        U.uv_disk(d, method="harmonic", boundary="free")
