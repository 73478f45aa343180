"""Marching cubes on analytic surfaces (tolerances: see tests/_surface_shared.py)."""

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography import surface as S
from napari_tissue_cartography.mesh import signed_volume, surface_area
from _surface_shared import SPACING, ellipsoid_area, ellipsoid_g, grid_um, mc_sphere, sphere_checks, sphere_sdf
from napari_tissue_cartography.segmentation import downsample, segment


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


def test_step_larger_than_the_volume_raises_input_error():
    z, y, x = np.mgrid[:30, :30, :30]
    ball = (z - 15) ** 2 + (y - 15) ** 2 + (x - 15) ** 2 < 100
    # was scikit-image's bare RuntimeError "No surface found at the given iso value."
    with pytest.raises(ntc.InputError, match=r"step_size: 100 voxels is not smaller than the volume \(30, 30, 30\)"):
        ntc.marching_cubes(ball, step_size=100)
    for bad in (0, float("nan"), 1.5):
        with pytest.raises(ntc.InputError, match="step_size"):
            ntc.marching_cubes(ball, step_size=bad)
