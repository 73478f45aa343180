"""Cleanup (smooth_taubin, remesh_isotropic, decimate, remove_small_components,
fill_small_holes, mesh_quality, triangle_quality): parameters and degenerate meshes."""

from __future__ import annotations

import numpy as np

from _harness import case

from ._common import InputError, finite, ntc, one_triangle, sheet, sphere_plain, tetra


def folded_sheet():
    """A manifold sheet with one triangle folded back over a border edge."""
    m = sheet(5, 10.0, uv=False)
    v = m.vertices.copy()
    f = m.faces.copy()
    # the border edge (0, 1) gets a new triangle folded back onto the one it borders
    apex = v[5].copy()
    apex[0] += 0.01
    v = np.vstack([v, apex])
    f = np.vstack([f, [1, 0, len(v) - 1]])
    return ntc.Mesh(v, f)


def _extent(m):
    return float(np.ptp(m.vertices, axis=0).max())


# libigl's collapse loop grows without bound on a face folded back flat: refused up front
# (fast, no growth) instead of running until memory runs out
@case("cleanup", raises=(InputError, r"mesh:.*folded back flat.*faces \d+ and \d+"), timeout=20)
def decimate_folded_sheet_refused():
    ntc.decimate(folded_sheet(), 10, method="igl")


@case("cleanup", raises=(InputError, r"mesh:.*folded back flat"), timeout=20)
def remesh_folded_sheet_refused():
    ntc.remesh_isotropic(folded_sheet(), 2.0, iterations=3)


@case("cleanup", ok=True, timeout=20)
def decimate_unfolded_sheet_bounded():
    m = sheet(8, 10.0, uv=False)
    out = ntc.decimate(m, 20, method="igl")
    assert out.n_faces <= 20 + 2 and finite(out.vertices)


@case("cleanup", ok=True, timeout=20)
def remesh_fine_edge_growth_bounded():
    # a target edge 5x finer than the mesh's: the face count grows by about 25x, not without bound
    m = sheet(6, 10.0, uv=False)
    out = ntc.remesh_isotropic(m, 0.4, iterations=2)
    assert m.n_faces < out.n_faces < 200 * m.n_faces and finite(out.vertices)


@case("cleanup", raises=(InputError, r"target_faces"))
def decimate_target_nan():
    ntc.decimate(sphere_plain(), float("nan"))


@case("cleanup", raises=(InputError, r"target_faces"))
def decimate_target_zero():
    ntc.decimate(sphere_plain(), 0)


@case("cleanup", raises=(InputError, r"target_faces"))
def decimate_target_negative():
    ntc.decimate(sphere_plain(), -5)


@case("cleanup", raises=(InputError, r"target_faces"))
def decimate_target_string():
    ntc.decimate(sphere_plain(), "half")


@case("cleanup", ok=True)
def decimate_target_above_faces_is_noop():
    m = sphere_plain()
    out = ntc.decimate(m, 10 * m.n_faces)
    assert out.n_faces == m.n_faces


@case("cleanup", raises=(InputError, r"method"))
def decimate_method_unknown():
    ntc.decimate(sphere_plain(), 50, method="magic")


@case("cleanup", raises=(InputError, r"target_edge_length"))
def remesh_edge_nan():
    ntc.remesh_isotropic(sphere_plain(), float("nan"))


@case("cleanup", raises=(InputError, r"target_edge_length"))
def remesh_edge_zero():
    ntc.remesh_isotropic(sphere_plain(), 0.0)


@case("cleanup", raises=(InputError, r"target_edge_length"))
def remesh_edge_tiny_blows_up():
    ntc.remesh_isotropic(sphere_plain(), 1e-9)


@case("cleanup", raises=(InputError, r"target_edge_length"))
def remesh_edge_longer_than_mesh():
    # a sphere of radius 10 µm remeshed with 1 mm edges would become 2 faces
    ntc.remesh_isotropic(sphere_plain(), 1000.0)


@case("cleanup", raises=(InputError, r"iterations"))
def remesh_iterations_negative():
    ntc.remesh_isotropic(sphere_plain(), 2.0, iterations=-1)


@case("cleanup", raises=(InputError, r"method"))
def remesh_method_unknown():
    ntc.remesh_isotropic(sphere_plain(), 2.0, method="magic")


@case("cleanup", ok=True)
def taubin_explodes_in_documented_range():
    # lamb and mu each in the documented ranges but far from a stable pair: either refused
    # naming them, or a bounded result
    m0 = sphere_plain()
    try:
        m = ntc.smooth_taubin(m0, iterations=50, lamb=0.99, mu=-0.999)
    except InputError as e:
        assert "lamb" in str(e) or "mu" in str(e), e
        return
    assert 0.5 * _extent(m0) < _extent(m) < 1.5 * _extent(m0), f"extent {_extent(m)}"


@case("cleanup", raises=(InputError, r"lamb, mu:.*blow up"))
def taubin_unstable_pair_refused():
    # lamb=0.9, mu=-0.95 amplify the high frequencies by x2.3 per iteration: the mesh explodes
    ntc.smooth_taubin(sphere_plain(), iterations=30, lamb=0.9, mu=-0.95)


@case("cleanup", ok=True)
def taubin_result_stays_bounded():
    m0 = sphere_plain()
    m = ntc.smooth_taubin(m0, iterations=200)
    assert 0.5 * _extent(m0) < _extent(m) < 1.5 * _extent(m0), _extent(m)


@case("cleanup", raises=(InputError, r"lamb"))
def taubin_lamb_nan():
    ntc.smooth_taubin(sphere_plain(), lamb=float("nan"))


@case("cleanup", raises=(InputError, r"mu"))
def taubin_mu_positive():
    ntc.smooth_taubin(sphere_plain(), mu=0.5)


@case("cleanup", raises=(InputError, r"iterations"))
def taubin_iterations_negative():
    ntc.smooth_taubin(sphere_plain(), iterations=-3)


@case("cleanup", raises=(InputError, r"iterations"))
def taubin_iterations_float():
    ntc.smooth_taubin(sphere_plain(), iterations=2.5)


@case("cleanup", raises=(InputError, r"weights"))
def taubin_weights_unknown():
    ntc.smooth_taubin(sphere_plain(), weights="heavy")


@case("cleanup", ok=True)
def taubin_zero_iterations_identity():
    m = sphere_plain()
    out = ntc.smooth_taubin(m, iterations=0)
    assert np.allclose(out.vertices, m.vertices)


@case("cleanup", raises=(InputError, r"min_faces"))
def remove_small_components_negative():
    ntc.remove_small_components(sphere_plain(), min_faces=-1)


@case("cleanup", raises=(InputError, r"min_area"))
def remove_small_components_area_nan():
    ntc.remove_small_components(sphere_plain(), min_area=float("nan"))


@case("cleanup", raises=(InputError, r"min_faces|min_area|(no|every) component"))
def remove_small_components_removes_all():
    ntc.remove_small_components(sphere_plain(), min_faces=10**6)


@case("cleanup", raises=(InputError, r"max_hole_edges"))
def fill_small_holes_negative():
    ntc.fill_small_holes(sheet(uv=False), max_hole_edges=-1)


@case("cleanup", ok=True)
def fill_small_holes_closed_mesh_unchanged():
    m = tetra()
    out = ntc.fill_small_holes(m)
    assert out.n_faces == m.n_faces


@case("cleanup", ok=True)
def mesh_quality_single_degenerate_triangle():
    m = ntc.Mesh(np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0]], float), np.array([[0, 1, 2]]))
    q = ntc.mesh_quality(m)
    assert isinstance(q, dict)


@case("cleanup", ok=True)
def mesh_quality_unreferenced_vertices():
    m = tetra()
    m = ntc.Mesh(np.vstack([m.vertices, [[50, 50, 50], [60, 60, 60]]]), m.faces)
    q = ntc.mesh_quality(m)
    assert isinstance(q, dict)


@case("cleanup", ok=True)
def mesh_quality_non_manifold_edge():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    q = ntc.mesh_quality(ntc.Mesh(v, f))
    assert isinstance(q, dict)


@case("cleanup", raises=(InputError, r"measure"))
def triangle_quality_measure_unknown():
    m = tetra()
    ntc.triangle_quality(m.vertices, m.faces, measure="beauty")


@case("cleanup", raises=(InputError, r"faces"))
def triangle_quality_negative_index():
    m = tetra()
    ntc.triangle_quality(m.vertices, np.array([[0, 1, -1]]))


@case("cleanup", raises=(InputError, r"faces"))
def triangle_quality_index_out_of_range():
    m = tetra()
    ntc.triangle_quality(m.vertices, np.array([[0, 1, 9]]))


@case("cleanup", ok=True)
def triangle_quality_degenerate_is_zero():
    q = ntc.triangle_quality(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float), np.array([[0, 1, 2]]))
    assert q.shape == (1,) and q[0] == 0


@case("cleanup", raises=(InputError, r"target_faces: expected an integer number of faces >= 4"))
def decimate_single_triangle():
    ntc.decimate(one_triangle(), 1)
