"""Open sheets (a thin shell the volume border cuts) meshed by mesh_thin_shell, no pymeshlab."""

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography import surface as S
from napari_tissue_cartography.pipeline import MeshRecipe, mesh_from_volume
from _surface_shared import grid_um

SP = np.array([1.0, 0.5, 0.5])
SHAPE = (24, 50, 60)


def sheet_height(y, x):
    """µm: the mid-surface of the analytic open sheet."""
    return 11.0 + 2.5 * np.sin(2 * np.pi * x / 20.0) * np.cos(2 * np.pi * y / 30.0)


def wavy_sheet(half=1.6):
    z, y, x = grid_um(SHAPE, SP)
    return np.abs(z - sheet_height(y, x)) <= half


def _on_border(v):
    idx = v / SP
    return np.any((idx <= 1e-6) | (idx >= np.array(SHAPE) - 1 - 1e-6), axis=1)


def test_open_sheet_middle_on_the_analytic_surface():
    m = wavy_sheet()
    mesh = S.mesh_thin_shell(m, SP, surface="middle")
    v = mesh.vertices
    err = v[:, 0] - sheet_height(v[:, 1], v[:, 2])
    assert np.sqrt(np.mean(err ** 2)) < 0.35  # µm, a third of a Z voxel
    q = S.mesh_quality(mesh)
    assert not q["closed"] and q["n_components"] == 1 and q["n_boundary_loops"] == 1 and q["genus"] == 0
    assert not _on_border(v).any()  # no lid, nothing on the border planes
    # it spans the field of view (to within a voxel of every lateral side)
    ext = np.array(SHAPE[1:]) * SP[1:]
    assert v[:, 1].min() < 1.1 and v[:, 2].min() < 1.1
    assert v[:, 1].max() > ext[0] - 1.6 and v[:, 2].max() > ext[1] - 1.6


def test_open_sheet_outer_face_towards_the_larger_side():
    m = wavy_sheet()
    mesh = S.mesh_thin_shell(m, SP, surface="outer")
    v = mesh.vertices
    # the side above the sheet (z > 11 + wave) is the larger: the outer face is the top one
    err = v[:, 0] - (sheet_height(v[:, 1], v[:, 2]) + 1.6)
    assert abs(np.median(err)) < 0.6 and np.sqrt(np.mean(err ** 2)) < 0.7
    from napari_tissue_cartography.mesh import vertex_normals

    n = vertex_normals(mesh.vertices, mesh.faces)
    assert np.mean(n[:, 0] > 0) > 0.95  # normals point to the larger side (+Z)
    assert not _on_border(v).any()


def test_open_sheet_through_the_recipe_and_refusals():
    m = wavy_sheet()
    vol = ntc.Volume(m.astype(np.float32)[None], spacing=SP)
    mesh = mesh_from_volume(vol, MeshRecipe(method="mask", surface="shell middle", smooth_iterations=0))
    assert not S.mesh_quality(mesh)["closed"]
    with pytest.raises(ntc.InputError, match="poisson"):
        S.mesh_thin_shell(m, SP, method="poisson")
    # a sheet with a hole through it splits nothing: refused, naming closing
    holed = m.copy()
    holed[:, 20:26, 25:32] = False
    with pytest.raises(ntc.InputError, match="closing"):
        S.mesh_thin_shell(holed, SP)


def test_closed_shell_open_at_border_is_the_closed_result():
    z, y, x = grid_um((30, 60, 60), SP)
    c = np.array([15.0, 14.8, 15.1])
    rr = np.sqrt((z - c[0]) ** 2 + (y - c[1]) ** 2 + (x - c[2]) ** 2)
    m = (rr >= 8.0) & (rr <= 10.0)
    a = S.mesh_thin_shell(m, SP, surface="middle")
    b = S.mesh_thin_shell(m, SP, surface="middle", open_at_border=True)
    assert a.n_vertices == b.n_vertices and S.mesh_quality(b)["closed"]
    # a dome: the same shell cut by the top of the volume (z >= 20 µm is cut away) is open
    dome = m[:21]
    d = S.mesh_thin_shell(dome, SP, surface="middle")
    qd = S.mesh_quality(d)
    assert not qd["closed"] and qd["n_boundary_loops"] == 1 and qd["n_components"] == 1
    assert abs(np.linalg.norm(d.vertices - c, axis=1).mean() - 9.0) < 0.4
