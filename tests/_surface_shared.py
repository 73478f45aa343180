"""Shared analytic surfaces of the surface tests (sphere / ellipsoid fields, checks).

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


def mc_sphere(r=11.0, c=(19.3, 15.1, 14.8)):
    return ntc.marching_cubes(sphere_sdf(center=c, r=r), 0.0, spacing=SPACING), np.asarray(c), r
