"""Real volumes (btc's reference data) and warnings."""

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography import surface as S
from napari_tissue_cartography.mesh import signed_volume, surface_area
from _surface_shared import SPACING, ellipsoid_area, ellipsoid_g, grid_um, mc_sphere, sphere_checks, sphere_sdf
from napari_tissue_cartography.segmentation import downsample, segment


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
