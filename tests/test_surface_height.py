"""Height maps (open sheets along an axis) and marching cubes left open at the volume border."""

from __future__ import annotations

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography._geometry import topology
from napari_tissue_cartography.errors import InputError

SP = np.array([1.0, 0.8, 0.8])


def wavy_sheet(shape=(40, 64, 80), sp=SP, noise=10.0, texture=False, seed=0):
    rng = np.random.default_rng(seed)
    z, y, x = [np.arange(n) * s for n, s in zip(shape, sp)]
    Z, Y, X = np.meshgrid(z, y, x, indexing="ij")

    def z0(y, x):
        return 15 + 4 * np.sin(2 * np.pi * x / 40) * np.cos(2 * np.pi * y / 50)

    amp = 100.0 * (0.3 + rng.random(shape[1:])) if texture else 100.0
    vol = amp * np.exp(-((Z - z0(Y, X)) ** 2) / (2 * 1.5**2)) + rng.normal(0, noise, shape)
    return vol.astype(np.float32), z0


def rms_height_error(m, z0, sp=SP):
    return float(np.sqrt(np.mean((m.vertices[:, 0] - z0(m.vertices[:, 1], m.vertices[:, 2])) ** 2)) / sp[0])


def test_height_map_recovers_a_wavy_sheet_within_one_voxel():
    vol, z0 = wavy_sheet()
    m = ntc.height_map(vol, spacing=SP)
    assert rms_height_error(m, z0) < 1.0  # measured 0.07 voxel
    t = topology(m.faces, m.n_vertices)
    assert t["n_components"] == 1 and t["genus"] == 0 and len(t["boundary_loops"]) == 1  # a disk
    assert m.n_vertices == 64 * 80
    # normals towards +Z (facing="+"), UV: u along X, v = 1 at the first row
    assert np.all(m.normals[:, 0] > 0)
    assert m.uv.min() == 0.0 and m.uv.max() == 1.0
    first = m.vertices[:, 1] == 0
    np.testing.assert_allclose(m.uv[first, 1], 1.0)
    np.testing.assert_allclose(m.uv[:, 0], m.vertices[:, 2] / m.vertices[:, 2].max())
    down = ntc.height_map(vol, spacing=SP, facing="-")
    assert np.all(down.normals[:, 0] < 0)


def test_height_map_methods_binning_and_prior():
    vol, z0 = wavy_sheet(texture=True, noise=5.0)
    std = ntc.height_map(vol, spacing=SP, method="max_std", sigma_um=0.5)
    assert rms_height_error(std, z0) < 1.0
    binned, info = ntc.height_map(vol, spacing=SP, bin=4, smoothness=0.5, return_info=True)
    assert binned.n_vertices == 16 * 20
    assert rms_height_error(binned, z0) < 1.0  # measured 0.35 voxel without the prior, 0.61 with λ = 0.5
    assert info["height"].shape == (16, 20) and info["kept"].all()
    np.testing.assert_allclose(info["rows_um"][:2], [1.5 * 0.8, 5.5 * 0.8])
    # a solid below the sheet: the threshold crossing from the top is the surface
    z = np.arange(vol.shape[0])[:, None, None] * SP[0]
    yy, xx = np.meshgrid(np.arange(64) * SP[1], np.arange(80) * SP[2], indexing="ij")
    solid = (z < z0(yy, xx)[None]).astype(np.float32) * 100
    thr = ntc.height_map(solid, spacing=SP, method="threshold", threshold=50.0, from_end="high")
    assert rms_height_error(thr, z0) < 1.0


def test_height_map_noise_columns_and_min_contrast():
    vol, z0 = wavy_sheet()
    vol[:, :, :20] = np.random.default_rng(3).normal(0, 10, vol[:, :, :20].shape)  # no sheet at x < 16 µm
    m, info = ntc.height_map(vol, spacing=SP, min_contrast=0.5, return_info=True)
    assert m.vertices[:, 2].min() >= 15 * SP[2]
    assert 0.7 < info["kept"].mean() < 0.8
    assert rms_height_error(m, z0) < 1.0
    assert len(topology(m.faces, m.n_vertices)["boundary_loops"]) == 1


def test_height_map_along_another_axis():
    vol, z0 = wavy_sheet(shape=(40, 48, 48), sp=np.ones(3))
    m = ntc.height_map(np.moveaxis(vol, 0, 2), axis=2, spacing=1.0)
    # array axes (Y, X, Z) of the sheet: it now lies at index 2 = z0(index 0, index 1)
    err = m.vertices[:, 2] - z0(m.vertices[:, 0], m.vertices[:, 1])
    assert np.sqrt(np.mean(err**2)) < 1.0
    assert np.all(m.normals[:, 2] > 0)


def test_height_map_projects_the_sheet():
    vol, z0 = wavy_sheet(noise=0.0)
    m = ntc.height_map(vol, spacing=SP)
    p = ntc.project(vol, m, (64, 80), offsets=(0.0, 3.0), spacing=SP)
    # the sheet's peak is on the surface, 3 µm off it the Gaussian has dropped to exp(-2)
    on, off = np.nanmean(p.data[0, 0]), np.nanmean(p.data[0, 1])
    assert on > 90 and off < 25


def test_height_map_bad_input():
    vol, _ = wavy_sheet(shape=(10, 8, 8))
    for kw, name in [({"axis": 3}, "axis"), ({"method": "mean"}, "method"), ({"bin": 0}, "bin"),
                     ({"bin": 8}, "bin"), ({"smoothness": -1}, "smoothness"), ({"min_contrast": 1.0}, "min_contrast"),
                     ({"facing": "up"}, "facing"), ({"from_end": "top"}, "from_end")]:
        with pytest.raises(InputError, match=name):
            ntc.height_map(vol, **kw)
    with pytest.raises(InputError, match="no column"):
        ntc.height_map(np.zeros((5, 6, 6)), method="threshold", threshold=1.0)
    with pytest.raises(InputError, match="at least 3"):
        ntc.height_map(vol[:2])


def cut_sphere(sp=np.array([2.0, 1.0, 1.0])):
    z, y, x = np.mgrid[:40, :50, :50].astype(float)
    r = np.sqrt(((z - 30) * sp[0]) ** 2 + (y - 25) ** 2 + (x - 25) ** 2)
    return (r < 20).astype(np.float32), sp  # the top plane z = 39 cuts the sphere


def test_marching_cubes_open_at_border_leaves_no_lid():
    vol, sp = cut_sphere()
    top = (np.array(vol.shape) - 1) * sp
    closed = ntc.marching_cubes(vol, spacing=sp)
    on_plane = np.any((closed.vertices <= 1e-9) | (closed.vertices >= top - 1e-9), axis=1)
    lid = closed.vertices[:, 0] >= top[0] - sp[0]  # the cap between the last voxels and beyond
    assert lid.mean() > 0.05  # measured 6 % of the vertices on or by the cut plane
    m = ntc.marching_cubes(vol, spacing=sp, open_at_border=True)
    on_plane = np.any((m.vertices <= 1e-9) | (m.vertices >= top - 1e-9), axis=1)
    assert on_plane.sum() == 0
    t = topology(m.faces, m.n_vertices)
    assert t["genus"] == 0 and len(t["boundary_loops"]) == 1 and t["n_components"] == 1
    assert ntc.surface_area(m) < ntc.surface_area(closed)
    # what is left is the sphere, outward (normals point away from the centre)
    c = np.array([30 * sp[0], 25.0, 25.0])
    radial = m.vertices - c
    assert np.einsum("ij,ij->i", m.normals, radial).min() > 0
    assert np.abs(np.linalg.norm(radial, axis=1) - 20).max() <= 0.5 * sp.max() + 1e-6  # a binary mask: half a voxel
    # an object away from the border is unchanged
    inner = np.pad(vol[:30], ((0, 10), (0, 0), (0, 0)))
    inner[:] = 0
    inner[5:25, 10:40, 10:40] = 1
    a = ntc.marching_cubes(inner, spacing=sp)
    b = ntc.marching_cubes(inner, spacing=sp, open_at_border=True)
    np.testing.assert_allclose(np.sort(a.vertices, axis=0), np.sort(b.vertices, axis=0))
