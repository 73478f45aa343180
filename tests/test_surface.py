"""Marching cubes, thin shells, mesh cleanup and the quality report on analytic surfaces.

Tolerances: vertex distances are compared with a quarter of the *smallest* voxel size
(0.25 * 0.7 µm = 0.175 µm for spacing (2.0, 0.7, 0.7)), which is stricter than a quarter of
the voxel along the coarse axis.
"""

import numpy as np
import pytest
from scipy import special

import napari_tissue_cartography as ntc
from napari_tissue_cartography import surface as S
from napari_tissue_cartography.mesh import signed_volume, surface_area
from napari_tissue_cartography.segmentation import downsample, segment

SPACING = np.array([2.0, 0.7, 0.7])


def grid_um(shape, spacing):
    return np.meshgrid(*[np.arange(n) * s for n, s in zip(shape, spacing)], indexing="ij", sparse=True)


def sphere_sdf(shape=(20, 44, 44), spacing=SPACING, center=(19.3, 15.1, 14.8), r=11.0):
    z, y, x = grid_um(shape, spacing)
    return (r - np.sqrt((z - center[0]) ** 2 + (y - center[1]) ** 2 + (x - center[2]) ** 2)).astype(np.float32)


def ellipsoid_g(points_or_grid, center, axes):
    """g = sqrt(sum((x/a)^2)) - 1 and its first-order distance g / |grad g| (µm)."""
    z, y, x = points_or_grid
    u = [(c - c0) / a for c, c0, a in zip((z, y, x), center, axes)]
    rho = np.sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2)
    grad = np.sqrt(sum((ui / a) ** 2 for ui, a in zip(u, axes))) / np.maximum(rho, 1e-12)
    return (rho - 1.0) / grad


def ellipsoid_area(a, b, c):
    a, b, c = sorted((a, b, c), reverse=True)
    phi = np.arccos(c / a)
    k2 = (a * a * (b * b - c * c)) / (b * b * (a * a - c * c))
    e = special.ellipeinc(phi, k2)
    f = special.ellipkinc(phi, k2)
    return 2 * np.pi * c * c + 2 * np.pi * a * b / np.sin(phi) * (e * np.sin(phi) ** 2 + f * np.cos(phi) ** 2)


def sphere_checks(mesh, center, r, tol=0.25 * SPACING.min(), area_rel=0.01):
    d = np.linalg.norm(mesh.vertices - center, axis=1) - r
    assert np.abs(d).max() < tol
    q = S.mesh_quality(mesh)
    assert q["n_components"] == 1 and q["closed"] and q["genus"] == 0
    assert q["edge_manifold"] and q["vertex_manifold"] and q["oriented"] and q["outward"]
    radial = (mesh.vertices - center) / np.linalg.norm(mesh.vertices - center, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", mesh.normals, radial).min() > 0
    assert surface_area(mesh) == pytest.approx(4 * np.pi * r * r, rel=area_rel)
    return d


# -- marching cubes ------------------------------------------------------------------------------


def test_sphere_bright_inside_anisotropic():
    c, r = np.array([19.3, 15.1, 14.8]), 11.0
    m = ntc.marching_cubes(sphere_sdf(), 0.0, spacing=SPACING)
    sphere_checks(m, c, r)
    assert signed_volume(m.vertices, m.faces) == pytest.approx(4 / 3 * np.pi * r**3, rel=0.01)


def test_sphere_dark_inside_auto_and_explicit():
    c, r = np.array([19.3, 15.1, 14.8]), 11.0
    vol = ntc.Volume(-sphere_sdf(), spacing=SPACING)  # dark object in a bright surrounding
    for inside in ("auto", "dark"):
        sphere_checks(ntc.marching_cubes(vol, 0.0, inside=inside), c, r)
    # calling it bright meshes the bright surrounding: the sphere then faces inward (and the
    # padded box closes the outside)
    m = ntc.marching_cubes(vol, 0.0, inside="bright")
    near = np.abs(np.linalg.norm(m.vertices - c, axis=1) - r) < 0.5
    radial = m.vertices[near] - c
    assert np.einsum("ij,ij->i", m.normals[near], radial).max() < 0


def test_ellipsoid_anisotropic_distance_area_normals():
    center, axes = np.array([21.0, 20.3, 16.1]), np.array([15.0, 12.0, 9.0])
    shape = (22, 60, 48)
    g = ellipsoid_g(grid_um(shape, SPACING), center, axes)
    m = ntc.marching_cubes(-g.astype(np.float32), 0.0, spacing=SPACING)
    dist = ellipsoid_g(m.vertices.T, center, axes)
    assert np.abs(dist).max() < 0.25 * SPACING.min()
    q = S.mesh_quality(m)
    assert q["n_components"] == 1 and q["closed"] and q["genus"] == 0 and q["outward"]
    assert q["area"] == pytest.approx(ellipsoid_area(*axes), rel=0.01)
    # outward: the normal points along the gradient of g (away from the centre)
    u = (m.vertices - center) / axes**2
    assert np.einsum("ij,ij->i", m.normals, u).min() > 0


def test_probability_map_and_bool_mask_defaults():
    c, r = np.array([19.3, 15.1, 14.8]), 11.0
    sdf = sphere_sdf()
    prob = (1.0 / (1.0 + np.exp(-sdf / 0.8))).astype(np.float32)  # p = 0.5 on the sphere
    m = ntc.marching_cubes(prob, spacing=SPACING)  # default level 0.5 for [0, 1] data
    sphere_checks(m, c, r, tol=0.25 * SPACING.min())
    mask = sdf > 0
    mb = ntc.marching_cubes(mask, spacing=SPACING)  # bool: level 0.5
    d = np.linalg.norm(mb.vertices - c, axis=1) - r
    # a binary mask puts vertices half way between voxel centres: within half a voxel
    assert np.abs(d).max() < 0.5 * SPACING.max()
    q = S.mesh_quality(mb)
    assert q["closed"] and q["genus"] == 0 and q["outward"] and q["n_components"] == 1


def test_probability_map_filling_most_of_the_border_is_bright_inside():
    # a tissue slab: p > 0.5 below z = 29.3 µm of a 38 µm deep volume, most border voxels inside
    z, y, x = grid_um((20, 44, 44), SPACING)
    p = (1.0 / (1.0 + np.exp((z - 29.3 + 0.0 * y + 0.0 * x) / 1.5))).astype(np.float32)
    m = ntc.marching_cubes(p, spacing=SPACING)
    top = np.abs(m.vertices[:, 0] - 29.3) < 0.2
    assert top.sum() > 100 and np.median(m.normals[top, 0]) > 0.99  # out of the slab: +z
    assert S.mesh_quality(m)["outward"] and S.mesh_quality(m)["closed"]
    # the same values as an intensity (not within [0, 1]) go by the border: the slab is outside
    m2 = ntc.marching_cubes(1000 * p, 500.0, spacing=SPACING)
    top2 = np.abs(m2.vertices[:, 0] - 29.3) < 0.2
    assert np.median(m2.normals[top2, 0]) < -0.99
    # a dark object whose boundary slice holds exactly the level stays closed
    p30 = (1.0 / (1.0 + np.exp((z - 30.0 + 0.0 * y + 0.0 * x) / 1.5))).astype(np.float32)
    assert (1000 * p30)[15, 0, 0] == 500.0
    q = S.mesh_quality(ntc.marching_cubes(1000 * p30, 500.0, spacing=SPACING))
    assert q["closed"] and q["outward"] and q["n_degenerate_faces"] == 0


def test_default_level_is_midpoint_for_intensities():
    sdf = sphere_sdf()
    img = (1000 + 800 * (sdf > 0)).astype(np.uint16)
    m = ntc.marching_cubes(img, spacing=SPACING)
    c, r = np.array([19.3, 15.1, 14.8]), 11.0
    assert np.abs(np.linalg.norm(m.vertices - c, axis=1) - r).max() < 0.5 * SPACING.max()


def test_border_touching_object_is_closed_with_pad_and_open_without():
    c, r = np.array([0.0, 15.1, 14.8]), 11.0  # centre on the first z slice: half outside
    sdf = sphere_sdf(center=c)
    m = ntc.marching_cubes(sdf, 0.0, spacing=SPACING)
    q = S.mesh_quality(m)
    assert q["closed"] and q["genus"] == 0 and q["outward"] and q["n_components"] == 1
    # the cap closes the surface within one voxel beyond the border (z = 0 µm): the padding
    # extends the data by its lowest value, and the coordinates are shifted back
    assert -SPACING[0] < m.vertices[:, 0].min() < 0.0
    assert m.vertices[:, 0].max() == pytest.approx(r, abs=0.25 * SPACING.min())
    mo = ntc.marching_cubes(sdf, 0.0, spacing=SPACING, pad=False)
    qo = S.mesh_quality(mo)
    assert not qo["closed"] and qo["n_boundary_loops"] == 1 and qo["genus"] == 0


def test_origin_shifts_vertices_exactly():
    sdf = sphere_sdf()
    m0 = ntc.marching_cubes(sdf, 0.0, spacing=SPACING)
    m1 = ntc.marching_cubes(sdf, 0.0, spacing=SPACING, origin=(1.5, -2.0, 0.25))
    assert np.allclose(m1.vertices - m0.vertices, [1.5, -2.0, 0.25], atol=1e-9)
    assert np.array_equal(m0.faces, m1.faces)


def test_downsampled_mesh_overlays_full_resolution_without_shift():
    spacing = np.array([1.0, 0.5, 0.5])
    c, r = np.array([20.2, 19.7, 20.4]), 13.0
    sdf = sphere_sdf((40, 80, 80), spacing, c, r)
    coarse, sp2, origin = downsample(sdf, 2, spacing)
    assert np.allclose(sp2, 2 * spacing) and np.allclose(origin, 0.5 * spacing)
    m = ntc.marching_cubes(coarse, 0.0, spacing=sp2, origin=origin)
    d = np.linalg.norm(m.vertices - c, axis=1) - r
    assert abs(d.mean()) < 0.1 * spacing.min()
    # without the origin (btc's placement) the mesh is off by half a fine voxel per axis
    mb = ntc.marching_cubes(coarse, 0.0, spacing=sp2)
    shift = mb.vertices.mean(axis=0) - m.vertices.mean(axis=0)
    assert np.allclose(shift, -0.5 * spacing, atol=1e-9)
    db = np.linalg.norm(mb.vertices - c, axis=1) - r
    assert np.abs(db).mean() > 2 * np.abs(d).mean()


def test_step_size_and_mask():
    c, r = np.array([19.3, 15.1, 14.8]), 11.0
    sdf = sphere_sdf()
    m2 = ntc.marching_cubes(sdf, 0.0, spacing=SPACING, step_size=2)
    full = ntc.marching_cubes(sdf, 0.0, spacing=SPACING)
    assert m2.n_vertices < 0.4 * full.n_vertices
    assert np.abs(np.linalg.norm(m2.vertices - c, axis=1) - r).max() < 0.5 * SPACING.max()
    assert S.mesh_quality(m2)["closed"] and S.mesh_quality(m2)["outward"]
    keep = np.zeros(sdf.shape, bool)
    keep[:, :, :21] = True  # only x < 14 µm
    half = ntc.marching_cubes(sdf, 0.0, spacing=SPACING, mask=keep)
    assert half.vertices[:, 2].max() < 14.0 + 0.7 and half.n_vertices < 0.7 * full.n_vertices


def test_channel_and_largest_component_and_smoothing():
    c1 = sphere_sdf(center=(19.3, 15.1, 14.8), r=8.0)
    c2 = sphere_sdf(center=(19.3, 15.1, 14.8), r=3.0)
    two = np.maximum(sphere_sdf(center=(10.0, 8.0, 8.0), r=5.0), sphere_sdf(center=(28.0, 22.0, 22.0), r=3.0))
    vol = ntc.Volume(np.stack([c1, c2, two]), spacing=SPACING)
    m = ntc.marching_cubes(vol, 0.0, channel=1)
    assert np.linalg.norm(m.vertices - (19.3, 15.1, 14.8), axis=1).max() < 3.2
    both = ntc.marching_cubes(vol, 0.0, channel=2)
    one = ntc.marching_cubes(vol, 0.0, channel=2, largest_component=True)
    assert S.mesh_quality(both)["n_components"] == 2 and S.mesh_quality(one)["n_components"] == 1
    assert np.linalg.norm(one.vertices - (10.0, 8.0, 8.0), axis=1).max() < 5.2
    # smoothing the field in µm leaves the surface closed and outward
    ms = ntc.marching_cubes(c1, 0.0, spacing=SPACING, smooth_sigma=1.0)
    assert S.mesh_quality(ms)["outward"] and S.mesh_quality(ms)["closed"]


def test_voxels_exactly_at_the_level_give_no_degenerate_faces():
    from skimage.measure import marching_cubes as sk_mc

    a = np.zeros((12, 12, 12), np.uint8)
    a[3:8, 3:9, 2:7] = 2
    a[3, 3, 2] = a[7, 8, 6] = 1  # corners of the block exactly at the level
    m = ntc.marching_cubes(a, 1.0)
    _, f_sk, _, _ = sk_mc(a.astype(np.float32), 1.0, allow_degenerate=False)
    q = S.mesh_quality(m)
    assert m.n_faces == len(f_sk) and q["n_degenerate_faces"] == 0
    assert q["closed"] and q["edge_manifold"] and q["genus"] == 0 and q["outward"]
    assert S.mesh_quality(ntc.marching_cubes(a, 1.0, allow_degenerate=True))["n_degenerate_faces"] > 0


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ntc.InputError, match="2D"):
        ntc.marching_cubes(np.zeros((10, 10)), 0.5)
    p = np.full((8, 8, 8), 0.2, np.float32)
    p[2:5, 2:5, 2:5] = 0.9
    p[0, 0, 0] = np.nan
    with pytest.raises(ntc.InputError, match="NaN"):
        ntc.marching_cubes(p, 0.5)
    with pytest.raises(ntc.InputError, match="empty"):
        ntc.marching_cubes(np.zeros((8, 8, 8), bool))
    with pytest.raises(ntc.InputError, match="full"):
        ntc.marching_cubes(np.ones((8, 8, 8), bool))
    q = np.zeros((8, 8, 8), np.float32)
    q[3:5, 3:5, 3:5] = 1.0
    with pytest.raises(ntc.InputError, match=r"outside the data range \(0.0, 1.0\)"):
        ntc.marching_cubes(q, 1.5)
    with pytest.raises(ntc.InputError, match="constant"):
        ntc.marching_cubes(np.full((8, 8, 8), 3.0), None)
    with pytest.raises(ntc.InputError, match="inside"):
        ntc.marching_cubes(q, 0.5, inside="up")
    # a level that is not a number names the argument (was numpy's bare TypeError / ValueError)
    for bad in ("half", [0.5], 0.5 + 0j, True):
        with pytest.raises(ntc.InputError, match="level: expected a number"):
            ntc.marching_cubes(q, bad)


# -- thin shells ---------------------------------------------------------------------------------


def shell_mask(r_in=8.0, r_out=10.0, gap=False):
    sp = np.array([1.0, 0.5, 0.5])
    c = np.array([15.0, 14.8, 15.1])
    z, y, x = grid_um((30, 60, 60), sp)
    rr = np.sqrt((z - c[0]) ** 2 + (y - c[1]) ** 2 + (x - c[2]) ** 2)
    m = (rr >= r_in) & (rr <= r_out)
    if gap:
        m &= ~((np.abs(y - c[1]) < 0.8) & (x > c[2]))  # a slit through the shell
    return m, sp, c


def test_thin_shell_outer_and_middle():
    m, sp, c = shell_mask()
    outer = S.mesh_thin_shell(m, sp)
    r = np.linalg.norm(outer.vertices - c, axis=1)
    assert abs(r.mean() - 10.0) < 0.3
    q = S.mesh_quality(outer)
    assert q["closed"] and q["genus"] == 0 and q["outward"] and q["n_components"] == 1
    mid = S.mesh_thin_shell(m, sp, surface="middle")
    rm = np.linalg.norm(mid.vertices - c, axis=1)
    assert abs(rm.mean() - 9.0) < 0.4
    assert S.mesh_quality(mid)["outward"]
    # marching the shell itself gives two nested sheets, which is what the route avoids
    assert S.mesh_quality(ntc.marching_cubes(m, spacing=sp))["n_components"] == 2


def test_thin_shell_poisson_optional():
    pytest.importorskip("pymeshlab")
    m, sp, c = shell_mask()
    out = S.mesh_thin_shell(m, sp, method="poisson", poisson_depth=6)
    q = S.mesh_quality(out)
    assert q["closed"] and q["genus"] == 0 and q["outward"] and q["n_components"] == 1
    r = np.linalg.norm(out.vertices - c, axis=1)
    assert abs(r.mean() - 9.0) < 0.4 and r.std() < 0.3  # through the middle of the shell


def test_thin_shell_with_gap_needs_closing():
    m, sp, c = shell_mask(gap=True)
    with pytest.raises(ntc.InputError, match="closing"):
        S.mesh_thin_shell(m, sp)
    out = S.mesh_thin_shell(m, sp, closing=1.5)
    q = S.mesh_quality(out)
    assert q["closed"] and q["genus"] == 0 and q["n_components"] == 1
    assert abs(np.linalg.norm(out.vertices - c, axis=1).mean() - 10.0) < 0.4


# -- cleanup -------------------------------------------------------------------------------------


def mc_sphere(r=11.0, c=(19.3, 15.1, 14.8)):
    return ntc.marching_cubes(sphere_sdf(center=c, r=r), 0.0, spacing=SPACING), np.asarray(c), r


def test_taubin_smoothing_denoises_and_keeps_volume(rng):
    m, c, r = mc_sphere()
    noisy = m.copy(vertices=m.vertices + rng.normal(0, 0.15, m.vertices.shape))
    err0 = np.abs(np.linalg.norm(noisy.vertices - c, axis=1) - r).mean()
    for w in ("uniform", "cotan"):
        sm = S.smooth_taubin(noisy, 10, weights=w)
        err = np.abs(np.linalg.norm(sm.vertices - c, axis=1) - r).mean()
        assert err < 0.5 * err0
        assert signed_volume(sm.vertices, sm.faces) == pytest.approx(4 / 3 * np.pi * r**3, rel=0.02)
        assert np.array_equal(sm.faces, m.faces)
    # plain Laplacian steps (mu = -lamb would be neutral; a tiny mu) shrink noticeably more
    lap = S.smooth_taubin(noisy, 10, lamb=0.5, mu=-1e-9)
    assert signed_volume(lap.vertices, lap.faces) < 0.97 * signed_volume(m.vertices, m.faces)


def test_remesh_isotropic_good_triangles_on_sphere():
    m, c, r = mc_sphere()
    q0 = S.mesh_quality(m)
    L = 1.2
    out = S.remesh_isotropic(m, L)
    q = S.mesh_quality(out)
    assert q0["quality_min"] < 0.1  # marching cubes slivers to fix
    assert q["quality_min"] > 0.4 and q["quality_mean"] > 0.9 and q["frac_quality_below_0_5"] < 0.005
    assert q["edge_mean"] == pytest.approx(L, rel=0.15)
    assert q["closed"] and q["genus"] == 0 and q["outward"] and q["edge_manifold"] and q["vertex_manifold"]
    assert np.abs(np.linalg.norm(out.vertices - c, axis=1) - r).max() < 0.25 * SPACING.min()
    with pytest.raises(ntc.InputError, match="longer edge"):
        S.remesh_isotropic(m, 1e-4)
    # refining (target below the input's edge length) also works
    fine = S.remesh_isotropic(out, 0.6, iterations=4)
    qf = S.mesh_quality(fine)
    assert qf["edge_mean"] == pytest.approx(0.6, rel=0.15) and qf["quality_min"] > 0.3 and qf["closed"]


@pytest.mark.parametrize("method", ["pymeshlab", "gpytoolbox"])
def test_remesh_optional_backends(method):
    pytest.importorskip(method)
    m, c, r = mc_sphere()
    out = S.remesh_isotropic(m, 1.2, method=method)
    q = S.mesh_quality(out)
    assert q["closed"] and q["genus"] == 0 and q["outward"] and q["quality_mean"] > 0.9
    assert q["edge_mean"] == pytest.approx(1.2, rel=0.2)


def test_remesh_open_surface_keeps_boundary():
    m, c, r = mc_sphere()
    cut = m.vertices[m.faces].mean(axis=1)[:, 0] < c[0] + 4.0
    from napari_tissue_cartography.mesh import submesh

    cap = submesh(m, cut)
    out = S.remesh_isotropic(cap, 1.2)
    q = S.mesh_quality(out)
    assert q["n_boundary_loops"] == 1 and q["genus"] == 0 and q["n_components"] == 1
    assert q["quality_mean"] > 0.85
    assert np.abs(np.linalg.norm(out.vertices - c, axis=1) - r).max() < 0.25 * SPACING.min()
    # the open cap keeps its outward orientation (no closed-volume test applies)
    assert np.einsum("ij,ij->i", out.normals, out.vertices - c).min() > 0
    dec = S.decimate(cap, 300)
    assert np.einsum("ij,ij->i", dec.normals, dec.vertices - c).min() > 0


def test_decimate_methods():
    import importlib.util

    m, c, r = mc_sphere()
    methods = ["igl", "qslim", "auto"]
    if importlib.util.find_spec("fast_simplification"):  # optional extra
        methods.append("fast_simplification")
    for method in methods:
        d = S.decimate(m, 1000, method=method)
        assert abs(d.n_faces - 1000) <= 20
        q = S.mesh_quality(d)
        assert q["closed"] and q["outward"] and q["genus"] == 0
        assert np.abs(np.linalg.norm(d.vertices - c, axis=1) - r).max() < 0.1 * r


def test_remove_small_components_and_fill_holes():
    a = sphere_sdf(center=(19.3, 15.1, 14.8), r=9.0)
    b = sphere_sdf(center=(19.3, 15.1, 14.8), r=2.0)
    vol = np.maximum(np.minimum(a, -b), sphere_sdf(center=(30.0, 27.0, 27.0), r=2.0))
    m = ntc.marching_cubes(vol, 0.0, spacing=SPACING)  # big hollow sphere + cavity + a speck
    assert S.mesh_quality(m)["n_components"] == 3
    big = S.remove_small_components(m, min_area=100.0)
    assert S.mesh_quality(big)["n_components"] == 1
    assert S.mesh_quality(S.remove_small_components(m, min_faces=10))["n_components"] == 3
    with pytest.raises(ntc.InputError, match="no component"):
        S.remove_small_components(m, min_faces=10**7)
    # punch two holes and fill them
    m1, c, r = mc_sphere()
    centres = m1.vertices[m1.faces].mean(axis=1)
    holes = (np.linalg.norm(centres - (c + (r, 0, 0)), axis=1) < 1.5) | (
        np.linalg.norm(centres - (c - (0, r, 0)), axis=1) < 1.0
    )
    from napari_tissue_cartography.mesh import submesh

    holed = submesh(m1, ~holes)
    qh = S.mesh_quality(holed)
    assert qh["n_boundary_loops"] == 2 and not qh["closed"]
    filled = S.fill_small_holes(holed, max_hole_edges=200)
    qf = S.mesh_quality(filled)
    assert qf["closed"] and qf["genus"] == 0 and qf["oriented"] and qf["outward"] and qf["edge_manifold"]
    assert qf["area"] == pytest.approx(4 * np.pi * r * r, rel=0.01)
    assert S.mesh_quality(S.fill_small_holes(holed, max_hole_edges=3))["n_boundary_loops"] == 2


def test_mesh_quality_topology_cases():
    # torus: genus 1
    sp = np.array([0.5, 0.5, 0.5])
    z, y, x = grid_um((24, 56, 56), sp)
    R, rr = 9.0, 3.0
    q = np.sqrt((np.sqrt((y - 14) ** 2 + (x - 14) ** 2) - R) ** 2 + (z - 6) ** 2)
    torus = ntc.marching_cubes((rr - q).astype(np.float32), 0.0, spacing=sp)
    rep = S.mesh_quality(torus)
    assert rep["genus"] == 1 and rep["euler_characteristic"] == 0 and rep["closed"] and rep["outward"]
    # a single triangle and a flipped copy of a sphere
    tri = ntc.Mesh([[0, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1, 2]])
    rt = S.mesh_quality(tri)
    assert rt["n_boundary_loops"] == 1 and rt["genus"] == 0 and not rt["closed"]
    assert rt["quality_min"] == pytest.approx(2 * (np.sqrt(2) - 1), rel=1e-9)  # right isoceles 2r/R
    m, _, _ = mc_sphere()
    flipped = ntc.Mesh(m.vertices, m.faces[:, ::-1])
    assert not S.mesh_quality(flipped)["outward"] and S.mesh_quality(flipped)["oriented"]
    mixed = m.faces.copy()
    mixed[:10] = mixed[:10, ::-1]
    assert not S.mesh_quality(ntc.Mesh(m.vertices, mixed))["oriented"]
    # non-manifold edge: three triangles on one edge
    nm = ntc.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], [[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    rn = S.mesh_quality(nm)
    assert not rn["edge_manifold"] and rn["n_nonmanifold_edges"] == 1
    # equilateral triangle: quality 1 in both measures
    eq = np.array([[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0]])
    for meas in ("radius_ratio", "area_edge"):
        assert S.triangle_quality(eq, [[0, 1, 2]], meas)[0] == pytest.approx(1.0)


# -- real volumes --------------------------------------------------------------------------------

# The tiny Drosophila stack is btc's (190, 509, 188) recording at 1.05 µm resized to
# (48, 128, 47): its voxel is (190/48, 509/128, 188/47) * 1.05 µm and voxel 0 sits at
# (f - 1) / 2 * 1.05 µm (pixel-edge aligned resize). Fitting the mesh of the tiny stack to
# btc's `_mesh_remeshed.obj` supports this over a plain factor 4 (4.2 µm voxels, origin
# 1.575 µm): mean distance 1.15 µm versus 1.68 µm (docs/benchmarks/surface.md).
DROS_FACTOR = np.array([190 / 48, 509 / 128, 188 / 47])
DROS_SPACING = DROS_FACTOR * 1.05
DROS_ORIGIN = (DROS_FACTOR - 1) / 2 * 1.05


def _read_tif(path):
    import tifffile

    return tifffile.imread(path)


def test_drosophila_tiny_stack_one_closed_surface_near_btc(shared_data):
    import igl

    a = _read_tif(shared_data / "drosophila" / "Drosophila_CAAX-mCherry-tiny.tif")
    assert a.shape == (48, 128, 47)
    mask = segment(a, spacing=DROS_SPACING)  # Otsu, fill holes, largest component
    m = ntc.marching_cubes(mask, 0.6, spacing=DROS_SPACING, origin=DROS_ORIGIN, smooth_sigma=4.2)
    q = S.mesh_quality(m)
    assert q["n_components"] == 1 and q["closed"] and q["genus"] == 0 and q["outward"]
    vb, _, _, fb, _, _ = igl.readOBJ(str(shared_data / "drosophila" / "Drosophila_CAAX-mCherry_mesh_remeshed.obj"))
    d2, _, _ = igl.point_mesh_squared_distance(m.vertices, vb, fb.astype(np.int64))
    d = np.sqrt(d2)
    # measured 1.15 µm (about one full-resolution voxel, a quarter of a tiny-stack voxel)
    assert d.mean() < 1.5
    assert np.quantile(d, 0.95) < 3.5


def test_organoid_surface_from_one_channel(shared_data):
    a = _read_tif(shared_data / "organoid" / "Neural_tube_organoid_DAPI_betaCat-small.tif")
    assert a.shape == (31, 2, 114, 114)
    vol = ntc.Volume(np.moveaxis(a, 1, 0), spacing=(3.34, 3.41, 3.41))  # ImageJ metadata, µm
    # beta-catenin (channel 1) stains every cell: the organoid is a solid after filling its
    # lumen; DAPI (channel 0) is a shell of nuclei with gaps (genus > 0 at these settings)
    mask = segment(vol, channel=1, sigma=6.8)  # Otsu, fill holes, largest component
    m = ntc.marching_cubes(mask, spacing=vol.spacing, smooth_sigma=3.4)
    q = S.mesh_quality(m)
    assert q["closed"] and q["outward"] and q["n_components"] == 1 and q["genus"] == 0
    ext = m.vertices.max(axis=0) - m.vertices.min(axis=0)
    assert np.all(ext > 50) and np.all(ext < np.array(a.shape)[[0, 2, 3]] * vol.spacing + 10)


def test_warnings_point_at_the_caller():
    import warnings

    z, y, x = np.mgrid[:16, :16, :16]
    ball = (z - 8) ** 2 + (y - 8) ** 2 + (x - 8) ** 2 < 20
    m = ntc.marching_cubes(ball)
    m_uv = m.copy(uv=np.zeros((m.n_vertices, 2)), uv_faces=m.faces.copy())
    calls = [
        lambda: ntc.marching_cubes(~ball, inside="dark"),
        lambda: ntc.decimate(m_uv, m.n_faces // 2),
        lambda: ntc.remesh_isotropic(m_uv, 2.0),
    ]
    for call in calls:
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            call()
        assert rec and all(r.filename == __file__ for r in rec), [(r.filename, r.lineno) for r in rec]
