"""Thin-shell segmentations."""

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography import surface as S
from napari_tissue_cartography.mesh import signed_volume, surface_area
from _surface_shared import SPACING, ellipsoid_area, ellipsoid_g, grid_um, mc_sphere, sphere_checks, sphere_sdf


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
