"""Analytic test meshes of the UV-map tests (tests/test_uv_*.py), and an OBJ loader that
depends on libigl only, so that those tests depend on the uv package only."""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay

from napari_tissue_cartography import datasets
from napari_tissue_cartography.mesh import submesh
from napari_tissue_cartography.types import Mesh


def plane_grid(nx=10, ny=6, h=1.0):
    """A flat grid in the (Y, X) plane at Z = 0, counter-clockwise seen from +Z... in (Z,Y,X)."""
    y, x = np.meshgrid(np.arange(ny + 1) * h, np.arange(nx + 1) * h, indexing="ij")
    verts = np.stack([np.zeros(y.size), y.ravel(), x.ravel()], axis=1)
    vid = lambda i, j: i * (nx + 1) + j  # noqa: E731
    faces = []
    for i in range(ny):
        for j in range(nx):
            a, b, c, d = vid(i, j), vid(i, j + 1), vid(i + 1, j), vid(i + 1, j + 1)
            faces += [[a, b, d], [a, d, c]]
    return Mesh(verts, np.asarray(faces))


def flat_disk(radius=10.0, n_rings=8, n_boundary=48):
    """A flat Delaunay disk with equally spaced boundary vertices on a circle."""
    pts = [np.zeros((1, 2))]
    for k in range(1, n_rings + 1):
        r = radius * k / n_rings
        n = max(6, int(round(n_boundary * k / n_rings)))
        t = 2 * np.pi * (np.arange(n) + 0.5 * (k % 2)) / n
        pts.append(np.stack([r * np.cos(t), r * np.sin(t)], axis=1))
    p = np.concatenate(pts)
    tri = Delaunay(p).simplices
    verts = np.stack([np.zeros(len(p)), p[:, 0], p[:, 1]], axis=1)
    m = Mesh(verts, tri)
    return m


def open_cylinder(radius=5.0, length=40.0, n_around=32, n_along=20):
    """An open tube along Y (axis 1), outward faces; vertex column 0 at angle 0."""
    t = 2 * np.pi * np.arange(n_around) / n_around
    y = np.linspace(0, length, n_along + 1)
    T, Yg = np.meshgrid(t, y, indexing="ij")  # (around, along)
    verts = np.stack([radius * np.cos(T).ravel(), Yg.ravel(), radius * np.sin(T).ravel()], axis=1)
    vid = lambda i, j: (i % n_around) * (n_along + 1) + j  # noqa: E731
    faces = []
    for i in range(n_around):
        for j in range(n_along):
            a, b, c, d = vid(i, j), vid(i + 1, j), vid(i, j + 1), vid(i + 1, j + 1)
            faces += [[a, b, d], [a, d, c]]
    faces = np.asarray(faces)
    # outward: check the first face's normal against the radial direction
    m = Mesh(verts, faces)
    f0 = faces[0]
    n = np.cross(verts[f0[1]] - verts[f0[0]], verts[f0[2]] - verts[f0[0]])
    radial = verts[f0].mean(0) * np.array([1, 0, 1])
    if n @ radial < 0:
        m = Mesh(verts, faces[:, [0, 2, 1]])
    return m


def torus(R=3.0, r=1.0, n=24, m=12):
    u, v = np.meshgrid(2 * np.pi * np.arange(n) / n, 2 * np.pi * np.arange(m) / m, indexing="ij")
    verts = np.stack([r * np.sin(v).ravel(), ((R + r * np.cos(v)) * np.cos(u)).ravel(), ((R + r * np.cos(v)) * np.sin(u)).ravel()], 1)
    vid = lambda i, j: (i % n) * m + (j % m)  # noqa: E731
    faces = []
    for i in range(n):
        for j in range(m):
            a, b, c, d = vid(i, j), vid(i + 1, j), vid(i, j + 1), vid(i + 1, j + 1)
            faces += [[a, b, d], [a, d, c]]
    return Mesh(verts, np.asarray(faces))


def unit_sphere(n_lat=24, n_lon=48):
    return datasets.ellipsoid_mesh(semi_axes=(1.0, 1.0, 1.0), n_lat=n_lat, n_lon=n_lon)


def hemisphere():
    m = unit_sphere()
    keep = (m.vertices[m.faces][:, :, 1] > -1e-9).all(axis=1)
    return submesh(m, keep)


def load_obj(path):
    """Geometry and UV of an OBJ via igl.readOBJ, so that these tests depend on uv.py only."""
    import igl

    v, tc, _, f, ftc, _ = igl.readOBJ(str(path))
    if len(tc):
        return Mesh(v, f, uv=tc, uv_faces=ftc)
    return Mesh(v, f)


def three_fingers(subdivisions=4, radius=20.0, amp=0.9, width=0.35):
    """A genus-0 surface with three protrusions: an icosphere of ``radius`` µm whose radius grows
    by ``amp`` x a Gaussian (angular width ``width`` rad) around three directions in the
    equatorial (Z=0) plane, 120° apart. Returns the mesh and the three tips (µm)."""
    import trimesh  # its icosphere: near-uniform triangles

    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    v, f = np.asarray(s.vertices), np.asarray(s.faces)
    dirs = np.array([[0.0, 1.0, 0.0], [0.0, -0.5, np.sqrt(3) / 2], [0.0, -0.5, -np.sqrt(3) / 2]])
    ang = np.arccos(np.clip(v @ dirs.T, -1, 1))
    r = 1 + amp * np.exp(-0.5 * (ang / width) ** 2).sum(axis=1)
    return Mesh(v * (radius * r)[:, None], f), dirs * radius * (1 + amp)
