"""The public contract: names, signatures, shapes, dtypes and the coordinate convention (docs/conventions.md)."""

import inspect

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography.datasets import EMBRYO_CENTER, EMBRYO_SEMI_AXES

CONTRACT_NAMES = [
    "Mesh", "Volume", "Projection", "read_volume", "read_ilastik", "read_obj", "write_obj",
    "marching_cubes", "uv_to_3d", "project", "project_vertices", "transfer_uv", "write_projection",
    "area_factor", "measure_labels", "surface_divergence", "surface_curl", "surface_gradient",
    # second wave
    "segment", "transfer_with_report", "n_frames", "read_projection", "batch_project",
    "ComputationError", "Cancelled", "InputError", "TissueCartographyError",
    "read_mesh", "export_for_ilastik",
]


def test_second_wave_honest_signatures():
    import types

    assert isinstance(ntc.segment, types.FunctionType)
    assert "return_report" not in inspect.signature(ntc.transfer_uv).parameters
    for name in ntc.__all__:
        obj = getattr(ntc, name)
        if callable(obj) and not isinstance(obj, type):
            try:
                params = inspect.signature(obj).parameters
            except (TypeError, ValueError):
                continue
            assert not [p for p in params if p.startswith("_")], name
    ann = inspect.signature(ntc.write_projection).return_annotation
    assert "dict" in str(ann)


def test_every_contract_name_is_public():
    for name in CONTRACT_NAMES:
        assert name in ntc.__all__ and hasattr(ntc, name), name
    for name in ntc.__all__:
        assert hasattr(ntc, name), name


@pytest.mark.parametrize(
    "func, params",
    [
        ("read_volume", ["path", "spacing"]),
        ("write_obj", ["mesh", "path", "overwrite"]),
        ("marching_cubes", ["volume_or_array", "level", "spacing", "channel"]),
        ("uv_to_3d", ["mesh", "size", "grid"]),
        ("project", ["volume", "mesh", "size", "offsets", "grid"]),
        ("project_vertices", ["volume", "mesh", "offsets"]),
        ("transfer_uv", ["reference", "target", "method"]),
        ("write_projection", ["projection", "path", "overwrite"]),
        ("read_mesh", ["path"]),
        ("export_for_ilastik", ["volume", "path", "downsample", "normalize", "overwrite"]),
    ],
)
def test_signatures(func, params):
    sig = list(inspect.signature(getattr(ntc, func)).parameters)
    assert sig[: len(params)] == params


def test_defaults():
    sig = inspect.signature
    assert sig(ntc.project).parameters["offsets"].default == (0.0,)
    assert sig(ntc.project).parameters["grid"].default == "center"
    assert sig(ntc.uv_to_3d).parameters["grid"].default == "center"
    assert sig(ntc.transfer_uv).parameters["method"].default == "shrinkwrap"
    assert sig(ntc.write_obj).parameters["overwrite"].default is False
    assert sig(ntc.write_projection).parameters["overwrite"].default is False


@pytest.fixture(scope="module")
def sample():
    vol = ntc.datasets.synthetic_embryo()
    mesh = ntc.datasets.embryo_mesh(24, 48)
    return vol, mesh


def test_coordinate_convention_voxel_i_at_i_times_spacing():
    # a bright voxel block whose centre is known in µm: the marching-cubes surface is around it
    spacing = np.array([2.0, 0.5, 1.0])
    data = np.zeros((20, 40, 30), np.float32)
    zz, yy, xx = np.meshgrid(*[np.arange(n) * s for n, s in zip(data.shape, spacing)], indexing="ij")
    c = np.array([19.0, 9.5, 15.0])
    data[:] = ((zz - c[0]) ** 2 + (yy - c[1]) ** 2 + (xx - c[2]) ** 2) < 6.0**2
    m = ntc.marching_cubes(data, 0.5, spacing=spacing)
    assert np.allclose(m.vertices.mean(axis=0), c, atol=0.1)
    assert m.vertices.dtype == np.float64 and m.faces.dtype == np.int64
    # outward orientation: positive enclosed volume, normals point away from the centre
    assert ntc.mesh.signed_volume(m.vertices, m.faces) > 0
    assert (np.einsum("ij,ij->i", m.normals, m.vertices - c) > 0).mean() > 0.99


def test_projection_shapes_and_dtypes(sample):
    vol, mesh = sample
    p = ntc.project(vol, mesh, (40, 60), offsets=(-1.0, 0.0, 1.0))
    assert isinstance(p, ntc.Projection)
    assert p.data.shape == (2, 3, 40, 60) and p.data.dtype == np.float32
    assert p.positions.shape == (3, 40, 60) and p.positions.dtype == np.float32
    assert p.normals.shape == (3, 40, 60)
    assert np.allclose(p.offsets, [-1, 0, 1]) and p.grid == "center"
    inside = p.mask
    assert inside.mean() > 0.9
    assert np.isnan(p.data[:, :, ~inside]).all()
    n = np.linalg.norm(p.normals[:, inside], axis=0)
    assert np.allclose(n, 1, atol=1e-5)  # unit normals with the default grid
    # positions lie on the analytic ellipsoid (up to the chord error of the 24x48 mesh)
    c, a = np.asarray(EMBRYO_CENTER)[:, None], np.asarray(EMBRYO_SEMI_AXES)[:, None]
    r = np.sqrt((((p.positions[:, inside] - c) / a) ** 2).sum(0))
    assert np.abs(r - 1).max() < 0.01
    # row 0 is v = 1: with the lat-long map the north pole (+Y) is at the top
    assert np.nanmean(p.positions[1, :5]) > np.nanmean(p.positions[1, -5:])
    pos, nrm = ntc.uv_to_3d(mesh, 16)
    assert pos.shape == (3, 16, 16) and pos.dtype == np.float64 and nrm.dtype == np.float64
    pv = ntc.project_vertices(vol, mesh, offsets=(0.0, 1.0))
    assert pv.shape == (2, 2, mesh.n_vertices)
    pa = ntc.project(vol.data, mesh, 32, spacing=vol.spacing)
    pb = ntc.project(vol, mesh, 32)
    np.testing.assert_array_equal(pa.data, pb.data)


def test_measurement_and_calculus_contract(sample):
    vol, mesh = sample
    p = ntc.project(vol, mesh, 128)
    af = ntc.area_factor(p)
    assert af.shape == (128, 128)
    assert np.nansum(af) == pytest.approx(ntc.surface_area(mesh), rel=0.01)
    labels = np.zeros((128, 128), np.int32)
    labels[30:60, 30:60] = 1
    labels[70:90, 10:100] = 2
    t = ntc.measure_labels(p, labels)
    cols = {k: np.asarray(t[k]) for k in ("label", "area_px", "area_um2", "perimeter_um",
                                          "centroid_z", "centroid_y", "centroid_x")}
    assert list(cols["label"]) == [1, 2]
    assert list(cols["area_px"]) == [900, 1800]
    assert cols["area_um2"][0] == pytest.approx(np.nansum(af[30:60, 30:60]), rel=1e-6)
    g = ntc.surface_gradient(mesh, mesh.vertices[:, 1])
    assert g.shape == (mesh.n_vertices, 3)
    w = np.array([0.0, 0.3, 0.0])
    field = np.cross(w, mesh.vertices - EMBRYO_CENTER)
    d = ntc.surface_divergence(mesh, field)
    curl = ntc.surface_curl(mesh, field)
    assert d.shape == curl.shape == (mesh.n_vertices,)


def test_transfer_contract_keeps_faces_and_uv(sample):
    _, mesh = sample
    target = ntc.datasets.ellipsoid_mesh(
        np.asarray(EMBRYO_CENTER) + (1.0, -2.0, 0.5), np.asarray(EMBRYO_SEMI_AXES) * 1.02, 30, 60
    )
    out = ntc.transfer_uv(mesh, target, method="rigid")
    assert isinstance(out, ntc.Mesh)
    np.testing.assert_array_equal(out.faces, mesh.faces)
    np.testing.assert_array_equal(out.uv, mesh.uv)
    np.testing.assert_array_equal(out.uv_faces, mesh.uv_faces)


def test_import_is_lazy_and_light():
    # the package import loads no heavy dependency; the first use of a name loads its stage
    import subprocess
    import sys

    code = (
        "import sys, napari_tissue_cartography as ntc\n"
        "heavy = ('scipy', 'skimage', 'igl', 'numba', 'trimesh', 'dask', 'pandas', 'h5py', 'tifffile', 'qtpy', 'napari')\n"
        "print(sorted(k for k in heavy if k in sys.modules))\n"
        "ntc.uv_to_3d\n"
        "print('napari_tissue_cartography._kernels' in sys.modules, 'numba' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    assert out[0] == "[]"
    # the projection stage is loaded, and with it no numba (its kernels are compiled C)
    assert out[1] == "True False"


def test_every_public_name_resolves_and_stays_a_function():
    import importlib

    import napari_tissue_cartography as ntc

    for name in ntc.__all__:
        assert getattr(ntc, name) is not None, name
    # importing a stage's module must not shadow the public function of the same stage
    importlib.import_module("napari_tissue_cartography._project")
    importlib.import_module("napari_tissue_cartography.segmentation")
    assert callable(ntc.project) and ntc.project.__name__ == "project"
    assert ntc.segment.__module__ == "napari_tissue_cartography.segmentation"
    assert issubclass(ntc.ComputationError, ntc.TissueCartographyError) and issubclass(ntc.ComputationError, RuntimeError)
    assert issubclass(ntc.Cancelled, ntc.TissueCartographyError)
