"""Shared surfaces of the transfer tests: analytic shapes with known correspondences, and the
pre-renovation implementations that the library replacements are checked against."""

from __future__ import annotations

import math

import numpy as np
import pytest

from napari_tissue_cartography.datasets import ellipsoid_mesh
from napari_tissue_cartography.transfer._rigid import _rotvec
from napari_tissue_cartography.transfer._target import _Surface
from napari_tissue_cartography.types import Mesh

trimesh = pytest.importorskip("trimesh")

AXES = np.array([30.0, 20.0, 15.0])
BUMP = np.array([0.55, 0.5, 0.67]) / np.linalg.norm([0.55, 0.5, 0.67])  # off every symmetry plane


def _rot(rv):
    return _rotvec(np.asarray(rv, float))


def bumped(unit, axes=AXES, amp=0.25, width=0.08):
    """Ellipsoid with one bump (an 'anatomical landmark'): a chiral shape with no symmetry."""
    r = 1 + amp * np.exp(-(1 - unit @ BUMP) / width)
    return unit * r[:, None] * axes


def uv_sphere_ref(n_lat=32, n_lon=64):
    m = ellipsoid_mesh((0, 0, 0), (1, 1, 1), n_lat, n_lon)
    u = m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True)
    return m.copy(vertices=bumped(u))


def ico_target(subdiv=4, R=np.eye(3), t=np.zeros(3), s=1.0):
    ico = trimesh.creation.icosphere(subdiv)
    v = bumped(np.asarray(ico.vertices))
    return Mesh(s * v @ R.T + t, np.asarray(ico.faces)), (lambda x: s * x @ R.T + t)



def surf_dist(mesh_or_v, target):
    v = mesh_or_v.vertices if isinstance(mesh_or_v, Mesh) else mesh_or_v
    return np.sqrt(_Surface(target.vertices, target.faces).closest(v)[0])


R0 = _rot([0.4, -0.7, 1.1])
t0 = np.array([12.0, -5.0, 7.0])


@pytest.fixture(scope="module")
def sphere_case():
    ref = uv_sphere_ref()
    tgt, f = ico_target(4, R0, t0, 1.1)
    return ref, tgt, f


def tube(n_theta, n_z, radius=10.0, length=60.0, bend=0.0, jitter=0.0, seed=0):
    """Open tapering tube with a ridge (annulus topology) and a UV map (u = angle, v = height).

    ``bend`` (radians) bends the axis into a circular arc of that total angle in the X-Y
    plane; material point (θ, s) goes to the same (θ, s) of the bent tube (arc length kept).
    Returns the mesh and the map (θ, s) → 3D.
    """
    rng = np.random.default_rng(seed)
    th = 2 * np.pi * np.arange(n_theta) / n_theta
    s = np.linspace(0, length, n_z)
    TH, S = np.meshgrid(th, s, indexing="ij")
    if jitter:
        S = S + jitter * (rng.random(S.shape) - 0.5) * length / n_z
        S[:, 0], S[:, -1] = 0, length
        TH = TH + jitter * (rng.random(TH.shape) - 0.5) * 2 * np.pi / n_theta

    def embed(TH, S):
        TH, S = np.asarray(TH), np.asarray(S)
        # tapering, with a ridge at θ = 0.5: no rotation maps the tube onto itself
        rad = radius * (1 - 0.3 * S / length) * (1 + 0.15 * np.exp(-((np.angle(np.exp(1j * (TH - 0.5)))) ** 2) / 0.3))
        ca, sa = np.cos(TH) * rad, np.sin(TH) * rad
        if bend == 0:
            return np.stack([sa, ca, S - length / 2], -1)
        Rb = length / bend  # bend radius of the axis
        phi = (S - length / 2) / Rb
        # axis point on a circle in the (Y=0..) X-Z plane; ca offsets radially, sa along Y
        ax_x = Rb * (1 - np.cos(phi))
        ax_z = Rb * np.sin(phi)
        return np.stack([sa, ax_x * 0 + ca * np.cos(phi) + ax_x, ax_z - ca * np.sin(phi)], -1)

    v = embed(TH, S).reshape(-1, 3)
    idx = np.arange(n_theta * n_z).reshape(n_theta, n_z)
    faces = []
    for i in range(n_theta):
        i2 = (i + 1) % n_theta
        a, b = idx[i, :-1], idx[i, 1:]
        c, d = idx[i2, :-1], idx[i2, 1:]
        faces += [np.stack([a, c, d], 1), np.stack([a, d, b], 1)]
    faces = np.concatenate(faces)
    # UV with a seam at θ = 0: duplicate the first column
    uv_idx = np.arange((n_theta + 1) * n_z).reshape(n_theta + 1, n_z)
    uu = np.concatenate([TH, TH[:1] + 2 * np.pi]) / (2 * np.pi)
    vv = np.concatenate([S, S[:1]]) / length
    uv = np.stack([uu.ravel(), vv.ravel()], 1)
    uvf = []
    for i in range(n_theta):
        a, b = uv_idx[i, :-1], uv_idx[i, 1:]
        c, d = uv_idx[i + 1, :-1], uv_idx[i + 1, 1:]
        uvf += [np.stack([a, c, d], 1), np.stack([a, d, b], 1)]
    m = Mesh(v, faces, uv=uv, uv_faces=np.concatenate(uvf), name="tube")
    return m, (TH.ravel(), S.ravel()), embed


@pytest.fixture(scope="module")
def tube_case():
    ref, (th, s), _ = tube(48, 40)
    tgt, _, embed_bent = tube(61, 53, bend=np.radians(30), jitter=0.6, seed=3)
    R = _rot([0.2, 0.3, -0.1])
    tgt = Mesh(tgt.vertices @ R.T + [3.0, 1.0, -2.0], tgt.faces)
    expected = embed_bent(th, s) @ R.T + [3.0, 1.0, -2.0]
    return ref, tgt, expected



def cap(n_r, n_t, radius=20.0, angle=1.2, rot=np.eye(3), shift=np.zeros(3), squash=1.0):
    """An asymmetric cap (disk topology) around +Z with a polar UV map; returns mesh and map."""
    r = np.linspace(0, 1, n_r)[1:]
    t = 2 * np.pi * np.arange(n_t) / n_t
    Rr, Tt = np.meshgrid(r, t, indexing="ij")
    pts_r = np.concatenate([[0.0], Rr.ravel()])
    pts_t = np.concatenate([[0.0], Tt.ravel()])

    def embed(pr, pt):
        a = pr * angle
        p = np.stack([np.sin(a) * np.cos(pt), np.sin(a) * np.sin(pt), np.cos(a) * squash], -1) * radius
        # elliptic, with a bulge towards θ = 0.7: no rotation maps the cap onto itself
        bulge = 1 + 0.2 * pr * np.exp(-(np.angle(np.exp(1j * (pt - 0.7))) ** 2) / 0.3)
        p = p * bulge[:, None] * [1.25, 1.0, 1.0]
        return p @ rot.T + shift

    v = embed(pts_r, pts_t)
    faces = []
    ring = lambda i: 1 + i * n_t + (np.arange(n_t))  # noqa: E731
    j = np.arange(n_t)
    faces.append(np.stack([np.zeros(n_t, int), ring(0), ring(0)[(j + 1) % n_t]], 1))
    for i in range(n_r - 2):
        a, b = ring(i), ring(i)[(j + 1) % n_t]
        c, d = ring(i + 1), ring(i + 1)[(j + 1) % n_t]
        faces += [np.stack([a, c, d], 1), np.stack([a, d, b], 1)]
    f = np.concatenate(faces)
    uv = 0.5 + 0.5 * np.stack([pts_r * np.cos(pts_t), pts_r * np.sin(pts_t)], 1)
    return Mesh(v, f, uv=uv), (pts_r, pts_t), embed



def _movie(n=5, seed=1):
    """A growing, turning, drifting bumped ellipsoid, each frame its own triangulation."""
    frames, maps = [], []
    for i in range(n):
        R = _rot([0.04 * i, -0.03 * i, 0.05 * i])
        tr = np.array([1.5, -0.5, 0.8]) * i
        s = 1 + 0.03 * i
        m, f = ico_target(3 + (i % 2), R, tr, s)
        frames.append(m)
        maps.append(f)
    return frames, maps



def _read(path):
    from napari_tissue_cartography.io import read_obj

    return read_obj(path)



# ----------------------------------------------------------------------------------------
# the hand-written originals (before the renovation), kept as references for the library
# replacements and the shared _geometry primitives
# ----------------------------------------------------------------------------------------
def old_rotvec(r):
    th = np.linalg.norm(r)
    if th < 1e-15:
        return np.eye(3)
    k = r / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


def old_similarity(P, Q, w=None, scale=True):
    if w is None:
        w = np.ones(len(P))
    w = w / w.sum()
    mp = w @ P
    mq = w @ Q
    X = P - mp
    Y = Q - mq
    H = (X * w[:, None]).T @ Y
    U, S, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
    D = np.diag([1.0, 1.0, d])
    R = Vt.T @ D @ U.T
    var = float(w @ (X**2).sum(1))
    s = float(np.trace(np.diag(S) @ D) / var) if (scale and var > 0) else 1.0
    t = mq - s * R @ mp
    return R, s, t


def old_mean_edge(v, f):
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    return float(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1).mean())


def old_uniform_laplacian(n, f):
    import scipy.sparse as sp

    i = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    j = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    A = sp.csr_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    A.data[:] = 1.0
    deg = np.asarray(A.sum(1)).ravel()
    deg[deg == 0] = 1
    return (sp.diags(1.0 / deg) @ A - sp.eye(n)).tocsr()


def _old_local_frames(v, f):
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    e1 = p1 - p0
    e2 = p2 - p0
    a = np.linalg.norm(e1, axis=1)
    ex = e1 / np.maximum(a, 1e-300)[:, None]
    n = np.cross(e1, e2)
    nn = np.linalg.norm(n, axis=1)
    ey = np.cross(n / np.maximum(nn, 1e-300)[:, None], ex)
    T = np.zeros((len(f), 2, 2))
    T[:, 0, 0] = a
    T[:, 0, 1] = np.einsum("fi,fi->f", e2, ex)
    T[:, 1, 1] = np.einsum("fi,fi->f", e2, ey)
    return T


def old_distortion(ref_v, v, f):
    """Per-face conformal distortion σ1/σ2 and normalised area ratio reference → ``v``."""
    from napari_tissue_cartography._geometry import face_areas

    Tr = _old_local_frames(ref_v, f)
    Tt = _old_local_frames(v, f)
    det_r = Tr[:, 0, 0] * Tr[:, 1, 1]
    ok = np.abs(det_r) > 1e-300
    inv = np.zeros_like(Tr)
    inv[ok, 0, 0] = 1 / Tr[ok, 0, 0]
    inv[ok, 1, 1] = 1 / Tr[ok, 1, 1]
    inv[ok, 0, 1] = -Tr[ok, 0, 1] / det_r[ok]
    J = Tt @ inv
    fro2 = (J**2).sum((1, 2))
    det = np.abs(np.linalg.det(J))
    disc = np.sqrt(np.maximum(fro2**2 - 4 * det**2, 0))
    s1 = np.sqrt((fro2 + disc) / 2)
    s2 = np.sqrt(np.maximum((fro2 - disc) / 2, 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        K = np.where(s2 > 0, s1 / s2, np.inf)
    ar = face_areas(ref_v, f)
    at = face_areas(v, f)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = (at / at.sum()) / (ar / ar.sum())
    return K, ratio


def old_inverted_faces(x, faces, tgt, vertex_faces, orientation=None):
    from napari_tissue_cartography._geometry import face_normals

    n = face_normals(x, faces, normalize=False)
    area2 = np.linalg.norm(n, axis=1)
    tn = tgt.face_normals[vertex_faces][faces].sum(1)
    dots = np.einsum("fi,fi->f", n, tn)
    if orientation is None:
        orientation = 1.0 if dots.sum() >= 0 else -1.0
    scale = np.median(area2) if len(area2) else 1.0
    bad = (orientation * dots <= 0) | (area2 <= 1e-12 * max(scale, 1e-300))
    return bad, orientation


def folded(mesh, vertex=0, push=2.5):
    """``mesh`` with one vertex pushed across its neighbours along the surface: a fold."""
    surf = _Surface(mesh.vertices, mesh.faces)
    x = mesh.vertices.copy()
    f = mesh.faces
    nb = np.unique(f[(f == vertex).any(1)])
    nb = nb[nb != vertex]
    x[vertex] = x[vertex] + push * (x[nb[0]] - x[vertex])
    _, I, x = surf.closest(x)
    return x, I, surf
