"""Every bad input to the UV maps gets a clear answer: InputError naming the argument, or
ComputationError when a solver fails; meshes with unreferenced vertices work."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from napari_tissue_cartography import datasets
from napari_tissue_cartography import uv as U
from napari_tissue_cartography.errors import ComputationError, InputError
from napari_tissue_cartography.mesh import orient_consistently
from napari_tissue_cartography.types import Mesh
from _uv_meshes import flat_disk, open_cylinder, unit_sphere


def flip_one(m: Mesh, face: int = 5) -> Mesh:
    f = m.faces.copy()
    f[face] = f[face][[0, 2, 1]]
    return Mesh(m.vertices, f)


def with_stray_vertex(m: Mesh) -> Mesh:
    """``m`` with an unreferenced vertex far away, first in the list (every index shifts)."""
    return Mesh(np.concatenate([[[1e3, -1e3, 1e3]], m.vertices]), m.faces + 1)


# ------------------------------------------------------------------------------------------
# inconsistent winding
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "call",
    [
        lambda m: U.uv_disk(m["disk"]),
        lambda m: U.uv_disk(m["disk"], method="slim"),
        lambda m: U.cut_along_path(m["sphere"], U.geodesic_path(m["sphere"], [0, m["sphere"].n_vertices - 1])),
        lambda m: U.uv_from_seam(m["sphere"], U.geodesic_path(m["sphere"], [0, m["sphere"].n_vertices - 1])),
        lambda m: U.uv_tube(m["tube"]),
        lambda m: U.uv_tube(m["sphere"]),
        lambda m: U.uv_atlas(m["sphere"]),
    ],
    ids=["disk", "disk-slim", "cut", "seam", "tube", "closed-tube", "atlas"],
)
def test_inconsistent_winding_is_named_not_a_topology_error(call):
    bad = dict(disk=flip_one(flat_disk()), sphere=flip_one(unit_sphere(12, 24)), tube=flip_one(open_cylinder()))
    with pytest.raises(InputError, match=r"winding is inconsistent.*ntc\.mesh\.orient_consistently"):
        call(bad)
    fixed = {k: orient_consistently(v) for k, v in bad.items()}
    out = call(fixed)
    if isinstance(out, tuple):  # cut_along_path: a disk
        assert U.uv_disk(out[0]).n_faces == out[0].n_faces
    else:
        assert U.uv_quality(out)["n_flipped"] == 0


# ------------------------------------------------------------------------------------------
# unreferenced vertices
# ------------------------------------------------------------------------------------------
def corner_uv(m: Mesh) -> np.ndarray:
    return m.uv[m.uv_faces]


@pytest.mark.parametrize(
    "fn, mesh",
    [
        (lambda m: U.uv_disk(m), "disk"),
        (lambda m: U.uv_disk(m, method="arap"), "disk"),
        (lambda m: U.uv_from_seam(m, U.geodesic_path(m, U.principal_poles(m))), "sphere"),
        (lambda m: U.uv_tube(m), "tube"),
        (lambda m: U.uv_tube(m), "ellipsoid"),
        (lambda m: U.uv_axis(m, 0), "disk"),
        (lambda m: U.uv_cylindrical(m), "tube"),
        (lambda m: U.uv_spherical(m), "sphere"),
    ],
    ids=["disk", "disk-arap", "seam", "tube", "closed-tube", "axis", "cylindrical", "spherical"],
)
def test_unreferenced_vertices_do_not_change_the_map(fn, mesh):
    m = dict(
        disk=flat_disk(), sphere=unit_sphere(12, 24), tube=open_cylinder(),
        ellipsoid=datasets.ellipsoid_mesh(semi_axes=(10.0, 30.0, 10.0), n_lat=24, n_lon=24),
    )[mesh]
    ref = fn(m)
    out = fn(with_stray_vertex(m))
    np.testing.assert_allclose(corner_uv(out), corner_uv(ref), atol=1e-9)
    assert out.uv.min() >= 0 and out.uv.max() <= 1
    q = U.uv_quality(out)
    assert q["n_flipped"] == U.uv_quality(ref)["n_flipped"]


def test_unreferenced_vertices_in_seams_and_atlas():
    s = unit_sphere(12, 24)
    ss = with_stray_vertex(s)
    assert np.array_equal(U.principal_poles(ss), U.principal_poles(s) + 1)
    assert np.array_equal(U.closest_vertices(ss, s.vertices[[3, 40]]), [4, 41])
    path = U.geodesic_path(s, [0, s.n_vertices - 1])
    assert np.array_equal(U.geodesic_path(ss, [1, s.n_vertices]), path + 1)
    cut, new_to_old = U.cut_along_path(ss, path + 1)
    assert 0 not in new_to_old and cut.n_vertices == s.n_vertices + len(path) - 2
    with pytest.raises(InputError, match="not connected"):
        U.geodesic_path(ss, [0, 5])
    out = U.uv_atlas(ss)
    q = U.uv_quality(out)
    assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0 and out.uv.max() <= 1


# ------------------------------------------------------------------------------------------
# broken meshes: faces out of range, empty, NaN vertices
# ------------------------------------------------------------------------------------------
ALL_MESH_FUNCTIONS = {
    "uv_quality": lambda m: U.uv_quality(m),
    "face_to_vertex": lambda m: U.face_to_vertex(m, np.ones(len(m[1]) if isinstance(m, tuple) else m.n_faces)),
    "uv_disk": lambda m: U.uv_disk(m),
    "closest_vertices": lambda m: U.closest_vertices(m, [0.0, 0.0, 0.0]),
    "principal_poles": lambda m: U.principal_poles(m),
    "geodesic_path": lambda m: U.geodesic_path(m, [0, 1]),
    "cut_along_path": lambda m: U.cut_along_path(m, [0, 1]),
    "uv_from_seam": lambda m: U.uv_from_seam(m, [0, 1]),
    "uv_tube": lambda m: U.uv_tube(m),
    "uv_axis": lambda m: U.uv_axis(m),
    "uv_cylindrical": lambda m: U.uv_cylindrical(m),
    "uv_spherical": lambda m: U.uv_spherical(m),
    "uv_atlas": lambda m: U.uv_atlas(m),
}


@pytest.mark.parametrize("name", sorted(ALL_MESH_FUNCTIONS))
def test_broken_meshes_raise_input_errors_naming_the_argument(name):
    fn = ALL_MESH_FUNCTIONS[name]
    d = flat_disk(n_rings=3, n_boundary=12)
    d = d.copy(uv=d.vertices[:, 1:], uv_faces=d.faces)
    out_of_range = d.copy()
    out_of_range.faces = d.faces.copy()
    out_of_range.faces[2, 1] = d.n_vertices + 7  # edited in place after construction
    with pytest.raises(InputError, match=rf"{name}: mesh\.faces: face 2 .* outside the {d.n_vertices} vertices"):
        fn(out_of_range)
    nan = d.copy()
    nan.vertices = d.vertices.copy()
    nan.vertices[4, 1] = np.nan
    with pytest.raises(InputError, match=rf"{name}: mesh\.vertices: vertex 4 has a non-finite"):
        fn(nan)
    with pytest.raises(InputError, match=rf"{name}: mesh: the mesh has no faces"):
        fn(Mesh(np.zeros((3, 3)), np.zeros((0, 3), int)))
    with pytest.raises(InputError, match=rf"{name}: mesh: expected a napari_tissue_cartography.Mesh"):
        fn((d.vertices, d.faces))


# ------------------------------------------------------------------------------------------
# bad arguments
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("margin", [np.nan, "0.1", None, -0.1, 0.5, True])
def test_bad_margin(margin):
    d, c, s = flat_disk(), open_cylinder(), unit_sphere(12, 24)
    calls = [
        lambda: U.uv_disk(d, margin=margin),
        lambda: U.uv_from_seam(s, [0, 1], margin=margin),
        lambda: U.uv_tube(c, margin=margin),
        lambda: U.uv_axis(d, margin=margin),
        lambda: U.uv_cylindrical(c, margin=margin),
        lambda: U.uv_spherical(s, margin=margin),
        lambda: U.uv_atlas(s, margin=margin),
        lambda: U.normalize_uv(d.vertices[:, 1:], margin=margin),
    ]
    for call in calls:
        with pytest.raises(InputError, match="margin"):
            call()


@pytest.mark.parametrize("n_iter", [np.nan, "20", 0, 2.5, None])
def test_bad_n_iter(n_iter):
    with pytest.raises(InputError, match="n_iter"):
        U.uv_disk(flat_disk(), method="arap", n_iter=n_iter)
    with pytest.raises(InputError, match="n_iter"):
        U.uv_from_seam(unit_sphere(12, 24), [0, 1], method="slim", n_iter=n_iter)


def test_integral_float_n_iter_is_accepted():
    a = U.uv_disk(flat_disk(), method="arap", n_iter=5)
    b = U.uv_disk(flat_disk(), method="arap", n_iter=5.0)
    np.testing.assert_array_equal(a.uv, b.uv)


@pytest.mark.parametrize("name, value", [("padding", np.nan), ("padding", -1), ("padding", "2"),
                                         ("resolution", 0), ("resolution", np.nan), ("resolution", "1024"),
                                         ("pack_only", "yes")])
def test_bad_atlas_arguments(name, value):
    with pytest.raises(InputError, match=name):
        U.uv_atlas(unit_sphere(12, 24), **{name: value})


@pytest.mark.parametrize("axis", [np.nan, "z", 3, -1, True, (0, 0, 0), (1.0, np.nan, 0), (1, 2)])
def test_bad_axis(axis):
    c = open_cylinder()
    for fn in (U.uv_axis, U.uv_cylindrical, U.uv_spherical):
        with pytest.raises(InputError, match="axis"):
            fn(c, axis=axis)


def test_other_bad_arguments():
    c, s = open_cylinder(), unit_sphere(12, 24)
    e = datasets.ellipsoid_mesh(semi_axes=(10.0, 30.0, 10.0), n_lat=16, n_lon=16)
    with pytest.raises(InputError, match="center"):
        U.uv_cylindrical(c, center="middle")
    with pytest.raises(InputError, match="center"):
        U.uv_spherical(s, center=(0, np.nan, 0))
    with pytest.raises(InputError, match="directions"):
        U.uv_axis(c, directions="xy")
    with pytest.raises(InputError, match="cap_size"):
        U.uv_tube(e, cap_size=np.nan)
    with pytest.raises(InputError, match="cap_size"):
        U.uv_tube(e, cap_size="0.1")
    with pytest.raises(InputError, match="caps"):
        U.uv_tube(e, caps=None)
    with pytest.raises(InputError, match="ends"):
        U.uv_tube(e, ends=[0, 1.5])
    with pytest.raises(InputError, match="ends"):
        U.uv_tube(e, ends=[0, 10**6])
    with pytest.raises(InputError, match="ends"):
        U.uv_tube(e, ends=[3, 3])
    with pytest.raises(InputError, match="vertex_indices"):
        U.geodesic_path(s, [0, np.nan])
    with pytest.raises(InputError, match="vertex_indices"):
        U.geodesic_path(s, ["a", "b"])
    with pytest.raises(InputError, match="path_vertices"):
        U.cut_along_path(s, [0, -1])
    with pytest.raises(InputError, match="points"):
        U.closest_vertices(s, "here")
    with pytest.raises(InputError, match="max_distance"):
        U.closest_vertices(s, s.vertices[0], max_distance=np.nan)
    with pytest.raises(InputError, match="per_face"):
        U.face_to_vertex(s, ["a"] * s.n_faces)
    with pytest.raises(InputError, match="boundary"):
        U.uv_from_seam(s, [0, 1], method="lscm", boundary="square")
    with pytest.raises(InputError, match="method"):
        U.uv_from_seam(s, [0, 1], method=None)


# ------------------------------------------------------------------------------------------
# solver failures
# ------------------------------------------------------------------------------------------
def test_non_finite_solver_output_is_a_computation_error(monkeypatch):
    import igl

    real = igl.harmonic

    def nan_harmonic(*a, **k):
        return np.full_like(np.asarray(real(*a, **k)), np.nan)

    monkeypatch.setattr(igl, "harmonic", nan_harmonic)
    with pytest.raises(ComputationError, match="uv_disk: the harmonic solve produced non-finite UVs"):
        U.uv_disk(flat_disk(), method="harmonic")
    with pytest.raises(ComputationError, match="uv_disk: the harmonic start of arap"):
        U.uv_disk(flat_disk(), method="arap")
    with pytest.raises(ComputationError, match="uv_tube: the harmonic v"):
        U.uv_tube(open_cylinder())
    s = unit_sphere(12, 24)
    with pytest.raises(ComputationError, match="uv_from_seam"):
        U.uv_from_seam(s, U.geodesic_path(s, [0, s.n_vertices - 1]))


def test_solver_exception_is_a_computation_error(monkeypatch):
    import igl

    def singular(*a, **k):
        raise RuntimeError("factorization failed")

    monkeypatch.setattr(igl, "lscm", singular)
    with pytest.raises(ComputationError, match="uv_disk: libigl's lscm solve failed: factorization failed"):
        U.uv_disk(flat_disk(), method="lscm")
    monkeypatch.setattr(igl, "harmonic", singular)
    with pytest.raises(ComputationError, match="uv_tube: libigl's harmonic v solve failed"):
        U.uv_tube(open_cylinder())


def test_xatlas_child_failure_is_a_computation_error():
    from napari_tissue_cartography.uv._atlas import _xatlas_in_subprocess

    bad = dict(vertices=np.zeros((3, 3), np.float32), faces=np.array([[0, 1, 9]], np.uint32))
    with pytest.raises(ComputationError, match="xatlas failed"):
        _xatlas_in_subprocess(bad, 2, 64, "uv_atlas")


def test_xatlas_child_is_a_script_that_imports_only_numpy_and_xatlas(tmp_path):
    import subprocess
    from pathlib import Path
    import sys

    from napari_tissue_cartography.uv import _atlas

    m = unit_sphere(8, 16)
    src, dst = tmp_path / "in.npz", tmp_path / "out.npz"
    np.savez(src, padding=2, resolution=256, vertices=m.vertices.astype(np.float32), faces=m.faces.astype(np.uint32))
    child = str(Path(_atlas.__file__).with_name("_xatlas_child.py"))
    probe = (
        "import runpy, sys; sys.argv = [sys.argv[1]] + sys.argv[2:];"
        "import os; real = os._exit\n"
        "def leave(code):\n"
        "    print('package imported:', any(k.startswith('napari_tissue_cartography') for k in sys.modules)); sys.stdout.flush(); real(code)\n"
        "os._exit = leave; runpy.run_path(sys.argv[0], run_name='__main__')"
    )
    r = subprocess.run([sys.executable, "-P", "-c", probe, child, str(src), str(dst)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "package imported: False" in r.stdout
    with np.load(dst) as out:
        assert out["idx"].shape == m.faces.shape and np.all(out["size"] > 0)
