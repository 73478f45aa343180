"""Synthetic sample data: an ellipsoidal "embryo" cell sheet and a ready mesh with a UV map.

Everything is generated (no download), deterministic for a given seed, small enough for a
tutorial (a few seconds) and with known geometry, so tests can check answers analytically.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .types import Mesh, Volume

__all__ = [
    "EMBRYO_SHAPE",
    "EMBRYO_SPACING",
    "EMBRYO_CENTER",
    "EMBRYO_SEMI_AXES",
    "synthetic_embryo",
    "embryo_mesh",
    "ellipsoid_mesh",
]

#: (Z, Y, X) voxels of the synthetic embryo volume
EMBRYO_SHAPE = (56, 128, 72)
#: µm per voxel (Z, Y, X): anisotropic like a light-sheet stack
EMBRYO_SPACING = (2.0, 1.5, 1.5)
#: centre of the ellipsoid, µm (Z, Y, X)
EMBRYO_CENTER = (55.0, 95.0, 53.0)
#: semi-axes of the ellipsoid, µm (Z, Y, X); the long axis is Y
EMBRYO_SEMI_AXES = (40.0, 80.0, 40.0)


def _ellipsoid_points(n: int, rng: np.random.Generator, center, axes) -> np.ndarray:
    """Roughly evenly spread points on an ellipsoid (Fibonacci sphere, jittered, stretched)."""
    i = np.arange(n) + 0.5
    cos_t = 1 - 2 * i / n
    phi = np.pi * (1 + 5**0.5) * i + rng.uniform(-0.3, 0.3, n)
    sin_t = np.sqrt(1 - cos_t**2)
    # long axis (Y) is the polar axis
    unit = np.stack([sin_t * np.cos(phi), cos_t, sin_t * np.sin(phi)], axis=1)
    return np.asarray(center) + unit * np.asarray(axes)


def synthetic_embryo(
    shape=EMBRYO_SHAPE,
    spacing=EMBRYO_SPACING,
    n_cells: int = 300,
    seed: int = 0,
    noise: float = 0.03,
) -> Volume:
    """A two-channel synthetic embryo: a cell sheet on an ellipsoid.

    Channel 0 ("membrane") is bright on the cell outlines of a Voronoi tiling of the
    ellipsoid, within a ~3 µm thick sheet; channel 1 ("nuclei") has one Gaussian blob per
    cell, 2 µm inside the surface. The ellipsoid is :data:`EMBRYO_CENTER` /
    :data:`EMBRYO_SEMI_AXES` (µm, Z, Y, X) when ``shape`` and ``spacing`` are the defaults.

    Returns
    -------
    Volume
        uint16 data (2, Z, Y, X), ``spacing`` µm.
    """
    rng = np.random.default_rng(seed)
    shape = tuple(int(s) for s in shape)
    spacing = np.asarray(spacing, dtype=np.float64)
    ext = (np.asarray(shape) - 1) * spacing
    scale = ext / ((np.asarray(EMBRYO_SHAPE) - 1) * np.asarray(EMBRYO_SPACING))
    center = np.asarray(EMBRYO_CENTER) * scale
    axes = np.asarray(EMBRYO_SEMI_AXES) * scale
    seeds = _ellipsoid_points(n_cells, rng, center, axes)
    tree = cKDTree(seeds)

    zz, yy, xx = [np.arange(s) * d for s, d in zip(shape, spacing)]
    Z, Y, X = np.meshgrid(zz, yy, xx, indexing="ij")
    P = np.stack([Z, Y, X], axis=-1).reshape(-1, 3)
    r = np.sqrt((((P - center) / axes) ** 2).sum(axis=1))
    dist = (r - 1) * axes.mean()  # approximate signed distance to the surface, µm
    band = np.abs(dist) < 8.0
    membrane = np.zeros(len(P), np.float32)
    nuclei = np.zeros(len(P), np.float32)
    pb = P[band]
    d, idx = tree.query(pb, k=2)
    edge = np.exp(-((d[:, 1] - d[:, 0]) ** 2) / (2 * 1.2**2))
    sheet = np.exp(-(dist[band] ** 2) / (2 * 1.5**2))
    membrane[band] = (0.4 + edge) * sheet  # cytoplasmic baseline keeps the sheet closed
    # nuclei sit 2 µm inside the surface
    nuc_centers = center + (seeds - center) * (1 - 2.0 / axes.mean())
    dn, _ = cKDTree(nuc_centers).query(pb, k=1)
    nuclei[band] = np.exp(-(dn**2) / (2 * 2.5**2))
    out = np.stack([membrane, nuclei]).reshape((2,) + shape)
    out += rng.normal(0, noise, out.shape).astype(np.float32)
    out = np.clip(out, 0, None)
    data = np.round(out / max(out.max(), 1e-9) * 4000 + 100).astype(np.uint16)
    return Volume(data, spacing, channel_names=["membrane", "nuclei"])


def ellipsoid_mesh(
    center=(0.0, 0.0, 0.0),
    semi_axes=(1.0, 1.0, 1.0),
    n_lat: int = 48,
    n_lon: int = 96,
    polar_axis: int = 1,
) -> Mesh:
    """A UV-sphere triangulation of an ellipsoid with its latitude-longitude UV map.

    ``u = 1 - φ / 2π`` with the longitude φ measured from the first to the second of the
    other two axes in (Z, Y, X) order (for ``polar_axis=1``: Z = sin θ cos φ, X = sin θ sin φ),
    so that the map is not mirrored: seen from outside, UV triangles are counter-clockwise like
    the faces and ``v = 1 - colatitude / π`` (north
    pole at v = 1); the seam at longitude 0 has duplicated UVs, the poles are single vertices.
    Faces are outward (counter-clockwise seen from outside).

    Parameters
    ----------
    center, semi_axes : (3,) float
        µm, (Z, Y, X).
    n_lat, n_lon : int
        Rings of latitude (excluding poles: ``n_lat - 1``) and segments of longitude.
    polar_axis : int
        Axis (0=Z, 1=Y, 2=X) through the poles.
    """
    center = np.asarray(center, float)
    semi_axes = np.asarray(semi_axes, float)
    others = [a for a in range(3) if a != polar_axis]
    theta = np.pi * np.arange(1, n_lat) / n_lat  # colatitude of the rings
    phi = 2 * np.pi * np.arange(n_lon) / n_lon
    T, PH = np.meshgrid(theta, phi, indexing="ij")
    unit = np.zeros(T.shape + (3,))
    unit[..., polar_axis] = np.cos(T)
    unit[..., others[0]] = np.sin(T) * np.cos(PH)
    unit[..., others[1]] = np.sin(T) * np.sin(PH)
    north = np.zeros(3)
    north[polar_axis] = 1
    verts = np.concatenate([north[None], unit.reshape(-1, 3), -north[None]])
    verts = center + verts * semi_axes
    nr = n_lat - 1
    S = len(verts) - 1

    def vid(i, j):
        return 1 + i * n_lon + (j % n_lon)

    # UVs: ring vertices with n_lon + 1 columns (seam duplicated), and one pole UV per segment
    uu = np.arange(n_lon + 1) / n_lon
    uv_ring = np.stack(np.meshgrid(uu, 1 - theta / np.pi, indexing="xy"), axis=-1).reshape(-1, 2)
    uv_n = np.stack([(np.arange(n_lon) + 0.5) / n_lon, np.ones(n_lon)], axis=1)
    uv_s = np.stack([(np.arange(n_lon) + 0.5) / n_lon, np.zeros(n_lon)], axis=1)
    uv = np.concatenate([uv_ring, uv_n, uv_s])
    n0 = len(uv_ring)

    def tid(i, j):
        return i * (n_lon + 1) + j

    faces, uvf = [], []
    j = np.arange(n_lon)
    faces.append(np.stack([np.zeros(n_lon, int), vid(0, j), vid(0, j + 1)], 1))
    uvf.append(np.stack([n0 + j, tid(0, j), tid(0, j + 1)], 1))
    for i in range(nr - 1):
        a, b, c, d = vid(i, j), vid(i, j + 1), vid(i + 1, j), vid(i + 1, j + 1)
        ta, tb, tc, td = tid(i, j), tid(i, j + 1), tid(i + 1, j), tid(i + 1, j + 1)
        faces += [np.stack([a, c, d], 1), np.stack([a, d, b], 1)]
        uvf += [np.stack([ta, tc, td], 1), np.stack([ta, td, tb], 1)]
    faces.append(np.stack([np.full(n_lon, S), vid(nr - 1, j + 1), vid(nr - 1, j)], 1))
    uvf.append(np.stack([n0 + n_lon + j, tid(nr - 1, j + 1), tid(nr - 1, j)], 1))
    faces = np.concatenate(faces)
    uvf = np.concatenate(uvf)
    m = Mesh(verts, faces, uv=uv, uv_faces=uvf, name="ellipsoid")
    from .mesh import signed_volume

    if signed_volume(m.vertices - center, m.faces) < 0:  # handedness of the axis permutation
        faces, uvf = faces[:, [0, 2, 1]], uvf[:, [0, 2, 1]]
    # Seen from outside the map must not be mirrored: outward faces are counter-clockwise in UV.
    t = uv[uvf]
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    if area.sum() < 0:
        uv = uv * (-1, 1) + (1, 0)  # u -> 1 - u
    return Mesh(verts, faces, uv=uv, uv_faces=uvf, name="ellipsoid")


def embryo_mesh(n_lat: int = 48, n_lon: int = 96) -> Mesh:
    """The surface of :func:`synthetic_embryo` (default geometry) with a latitude-longitude UV map."""
    m = ellipsoid_mesh(EMBRYO_CENTER, EMBRYO_SEMI_AXES, n_lat, n_lon, polar_axis=1)
    m.name = "synthetic embryo"
    return m
