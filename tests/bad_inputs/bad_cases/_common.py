"""Small inputs the cases build in their child (all deterministic, all tiny)."""

from __future__ import annotations

import numpy as np

import napari_tissue_cartography as ntc
from napari_tissue_cartography import InputError, InputFileNotFoundError, InputWarning, OutputExistsError  # noqa: F401
from napari_tissue_cartography.errors import ComputationError, TissueCartographyError  # noqa: F401


def sphere(r: float = 10.0, n_lat: int = 10, n_lon: int = 20, center=(20.0, 20.0, 20.0)) -> ntc.Mesh:
    """A closed UV sphere (µm) with its latitude-longitude UV map."""
    return ntc.datasets.ellipsoid_mesh(center, (r, r, r), n_lat, n_lon)


def sphere_plain(**kw) -> ntc.Mesh:
    """The same sphere without UVs, seams welded (a closed genus-0 surface)."""
    m = sphere(**kw)
    return ntc.Mesh(m.vertices, m.faces)


def sheet(n: int = 6, size: float = 10.0, z: float = 5.0, uv: bool = True) -> ntc.Mesh:
    """An open, flat n x n vertex grid in the plane Z = z, CCW seen from +Z, UV = (x, y) / size."""
    y, x = np.meshgrid(np.linspace(0, size, n), np.linspace(0, size, n), indexing="ij")
    verts = np.column_stack([np.full(n * n, z), y.ravel(), x.ravel()])
    faces = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, i * n + j + 1, (i + 1) * n + j, (i + 1) * n + j + 1
            faces += [[a, b, d], [a, d, c]]
    faces = np.array(faces)
    if not uv:
        return ntc.Mesh(verts, faces)
    uvs = np.column_stack([verts[:, 2], verts[:, 1]]) / size
    return ntc.Mesh(verts, faces, uv=uvs, uv_faces=faces)


def tetra() -> ntc.Mesh:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float) * 5
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return ntc.Mesh(v, f)


def one_triangle() -> ntc.Mesh:
    return ntc.Mesh(np.array([[0, 0, 0], [0, 1, 0], [0, 0, 1]], float), np.array([[0, 1, 2]]))


def ball_volume(n: int = 24, r: float = 7.0, channels: int = 1) -> np.ndarray:
    """(C, Z, Y, X) float32 with a bright ball in the middle."""
    g = np.indices((n, n, n)).astype(np.float32) - (n - 1) / 2
    ball = (np.sqrt((g**2).sum(0)) < r).astype(np.float32)
    return np.repeat(ball[None], channels, axis=0)


def ball_mesh(n: int = 24, r: float = 7.0) -> ntc.Mesh:
    return ntc.marching_cubes(ball_volume(n, r), level=0.5)


def projection(size: int = 16, offsets=(0.0,), grid: str = "center") -> ntc.Projection:
    """A projection of the ball volume on a UV sphere fitting inside it."""
    vol = ball_volume(24, 9.0)
    m = sphere(r=5.0, center=(11.5, 11.5, 11.5))
    return ntc.project(vol, m, size, offsets=offsets, grid=grid)


def sheet_projection(size: int = 8, grid: str = "center") -> tuple[ntc.Mesh, ntc.Projection]:
    m = sheet(6, 10.0, z=5.0)
    vol = np.ones((1, 12, 12, 12), np.float32)
    return m, ntc.project(vol, m, size, grid=grid)


def finite(a) -> bool:
    return bool(np.all(np.isfinite(np.asarray(a, float))))


def unprivileged(tmp):
    """Context manager: run the block with an ordinary user's effective uid when the tests run
    as root (CI does), so that file permissions apply; ``tmp`` (the case's folder) and its
    parents are made traversable for that user. The saved uid lets the block end as root again."""
    import contextlib
    import os
    from pathlib import Path

    @contextlib.contextmanager
    def cm():
        if os.geteuid() != 0:
            yield
            return
        # the Python installation may not be readable by that user: import what the block's
        # calls import lazily while still root
        import importlib

        for mod in ("mmap", "tifffile", "json", "napari_tissue_cartography.io.obj",
                    "napari_tissue_cartography.io.volume", "napari_tissue_cartography.io.projection",
                    "napari_tissue_cartography.io._files", "napari_tissue_cartography.cli",
                    "napari_tissue_cartography._project", "napari_tissue_cartography._kernels",
                    "napari_tissue_cartography.surface", "napari_tissue_cartography.mesh"):
            importlib.import_module(mod)
        p = Path(tmp).resolve()
        for d in [p, *p.parents]:
            mode = d.stat().st_mode
            if not mode & 0o001:
                d.chmod(mode | 0o001)  # traverse only
        p.chmod(p.stat().st_mode | 0o005)
        os.setegid(65534)
        os.seteuid(65534)
        try:
            yield
        finally:
            os.seteuid(0)
            os.setegid(0)

    return cm()
