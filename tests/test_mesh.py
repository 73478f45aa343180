"""Mesh type and mesh utilities on analytic surfaces."""

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography import mesh as M
from napari_tissue_cartography.datasets import ellipsoid_mesh


def sphere(r=2.0, n_lat=40, n_lon=80, center=(1.0, -2.0, 3.0)):
    return ellipsoid_mesh(center, (r, r, r), n_lat, n_lon)


def test_mesh_validation_messages():
    v = np.zeros((3, 3))
    with pytest.raises(ntc.InputError, match="faces: index 3"):
        ntc.Mesh(v, [[0, 1, 3]])
    with pytest.raises(ntc.InputError, match="non-finite"):
        ntc.Mesh([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    with pytest.raises(ntc.InputError, match="expected shape"):
        ntc.Mesh(np.zeros((3, 2)), [[0, 1, 2]])
    with pytest.raises(ntc.InputError, match="only some corners"):
        ntc.Mesh(v, [[0, 1, 2]], uv=np.zeros((3, 2)), uv_faces=[[0, -1, 2]])
    m = ntc.Mesh(v + np.eye(3), [[0, 1, 2]], uv=np.zeros((3, 2)))
    assert m.has_uv and (m.uv_faces == m.faces).all()
    assert isinstance(ntc.InputError("x"), ValueError)


def test_sphere_area_volume_normals_outward():
    r = 2.0
    m = sphere(r)
    area = ntc.surface_area(m)
    assert area == pytest.approx(4 * np.pi * r**2, rel=3e-3)
    assert M.signed_volume(m.vertices, m.faces) == pytest.approx(4 / 3 * np.pi * r**3, rel=5e-3)
    radial = (m.vertices - (1.0, -2.0, 3.0)) / r
    cos = np.einsum("ij,ij->i", m.normals, radial)
    assert cos.min() > 0.999
    assert np.allclose(np.linalg.norm(m.normals, axis=1), 1)


def test_face_areas_and_normals_of_a_right_triangle():
    v = np.array([[0.0, 0, 0], [0, 3, 0], [0, 0, 4]])
    f = np.array([[0, 1, 2]])
    assert M.face_areas(v, f)[0] == pytest.approx(6.0)
    # cross((0,3,0), (0,0,4)) = (12, 0, 0): +Z in (Z, Y, X) order
    assert np.allclose(M.face_normals(v, f)[0], [1, 0, 0])


def test_orient_outward_repairs_random_flips(rng):
    m = sphere()
    flip = rng.random(m.n_faces) < 0.3
    bad = m.copy()
    bad.faces = m.faces.copy()
    bad.faces[flip] = bad.faces[flip][:, [0, 2, 1]]
    bad.uv_faces = m.uv_faces.copy()
    bad.uv_faces[flip] = bad.uv_faces[flip][:, [0, 2, 1]]
    bad._cache = {}
    fixed = ntc.orient_outward(bad)
    assert np.array_equal(fixed.faces, m.faces)
    assert np.array_equal(fixed.uv_faces, m.uv_faces)
    inward = m.copy()
    inward.faces = m.faces[:, [0, 2, 1]]
    inward._cache = {}
    assert M.signed_volume(inward.vertices, inward.faces) < 0
    assert M.signed_volume(ntc.orient_outward(inward).vertices, ntc.orient_outward(inward).faces) > 0


def test_connected_components_and_largest():
    a = sphere(1.0, 10, 20, (0, 0, 0))
    b = sphere(2.0, 20, 40, (10, 0, 0))
    both = ntc.Mesh(
        np.vstack([a.vertices, b.vertices]), np.vstack([a.faces, b.faces + a.n_vertices])
    )
    n, lab = ntc.connected_components(both)
    assert n == 2
    assert (lab == 0).sum() == b.n_faces  # largest first
    big = ntc.largest_component(both)
    assert big.n_faces == b.n_faces and big.n_vertices == b.n_vertices
    assert np.allclose(big.vertices.mean(axis=0), b.vertices.mean(axis=0))


def test_remove_unreferenced_vertices():
    v = np.array([[0.0, 0, 0], [9, 9, 9], [1, 0, 0], [0, 1, 0]])
    m = ntc.Mesh(v, [[0, 2, 3]])
    out, old_to_new = ntc.remove_unreferenced_vertices(m)
    assert out.n_vertices == 3
    assert old_to_new.tolist() == [0, -1, 1, 2]
    assert np.array_equal(out.vertices[out.faces], m.vertices[m.faces])


def test_split_seams_index_maps():
    m = sphere(1.0, 8, 16, (0, 0, 0))
    split, new_to_old, old_to_new = ntc.split_seams(m)
    # seam: ring vertices at longitude 0 have two UVs; each pole has one UV per segment
    n_rings = 7
    assert split.n_vertices == m.n_vertices + n_rings + 2 * (16 - 1)
    assert np.array_equal(split.uv_faces, split.faces)
    assert np.allclose(split.vertices, m.vertices[new_to_old])
    # every corner keeps its 3D position and its UV
    assert np.allclose(split.vertices[split.faces], m.vertices[m.faces])
    assert np.allclose(split.uv[split.faces], m.uv[m.uv_faces])
    for old, copies in enumerate(old_to_new):
        assert np.all(new_to_old[copies] == old)
    assert sum(len(c) for c in old_to_new) == split.n_vertices


def test_boundary_loops_of_an_open_cylinder():
    n = 24
    t = 2 * np.pi * np.arange(n) / n
    ring = np.stack([np.zeros(n), np.cos(t), np.sin(t)], 1)
    v = np.vstack([ring, ring + (1, 0, 0)])
    i = np.arange(n)
    j = (i + 1) % n
    f = np.vstack([np.stack([i, j, i + n], 1), np.stack([j, j + n, i + n], 1)])
    loops = ntc.boundary_loops(f)
    assert len(loops) == 2 and all(len(lp) == n for lp in loops)
    # each loop is one of the two rings (z = 0 and z = 1), in order around it
    assert sorted(float(v[lp, 0].mean()) for lp in loops) == [0.0, 1.0]
    for lp in loops:
        assert np.ptp(v[lp, 0]) == 0
        steps = np.diff(np.unwrap(np.arctan2(v[lp, 2], v[lp, 1])))
        assert np.allclose(np.abs(steps), 2 * np.pi / n) and (np.sign(steps) == np.sign(steps[0])).all()
    assert ntc.boundary_loops(sphere().faces) == []


def test_volume_and_projection_types():
    vol = ntc.Volume(np.zeros((4, 5, 6)), spacing=0.5)
    assert vol.shape == (1, 4, 5, 6) and np.allclose(vol.spacing, 0.5)
    assert np.allclose(vol.extent, [1.5, 2.0, 2.5])
    with pytest.raises(ntc.InputError, match="spacing"):
        ntc.Volume(np.zeros((4, 5, 6)), spacing=(1, 0, 1))
    with pytest.raises(ntc.InputError, match=r"\(C, Z, Y, X\)"):
        ntc.Volume(np.zeros((4, 5)))
    with pytest.raises(ntc.InputError, match="channel_names"):
        ntc.Volume(np.zeros((2, 4, 5, 6)), channel_names=["a"])
    p = ntc.Projection(np.zeros((2, 3, 4, 5)), np.zeros((3, 4, 5)), np.zeros((3, 4, 5)), [-1, 0, 1])
    assert p.shape == (4, 5) and p.mask.all() and p.data.dtype == np.float32
    with pytest.raises(ntc.InputError, match="offsets"):
        ntc.Projection(np.zeros((2, 3, 4, 5)), np.zeros((3, 4, 5)), np.zeros((3, 4, 5)), [0])


def test_mesh_hash_changes_with_geometry():
    m = sphere()
    m2 = m.copy(vertices=m.vertices + 1e-3)
    assert ntc.mesh_hash(m) == ntc.mesh_hash(m.copy())
    assert ntc.mesh_hash(m) != ntc.mesh_hash(m2)
    assert m2.uv is not None  # changing vertices keeps the UV map


def test_import_does_not_pull_in_qt_or_napari():
    import subprocess
    import sys

    code = (
        "import sys, napari_tissue_cartography as ntc; "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('napari', 'qtpy', 'PyQt5', 'PyQt6', 'PySide2', 'PySide6', 'vispy', 'magicgui')]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_orient_consistently_on_bfs_orient_matches_the_former_walk(rng):
    """orient_consistently (igl.bfs_orient, first face kept) gives the faces of the former
    hand-written breadth-first walk on manifold meshes, random flips, several components."""
    from collections import deque

    import scipy.sparse as sp

    def former(f):
        nf = len(f)
        e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        face_of = np.tile(np.arange(nf), 3)
        key = np.sort(e, axis=1)
        kid = key[:, 0] * (f.max() + 2) + key[:, 1]
        order = np.argsort(kid, kind="stable")
        ks = kid[order]
        same = ks[1:] == ks[:-1]
        a, b = order[:-1][same], order[1:][same]
        agree = e[a, 0] == e[b, 1]
        g = sp.csr_matrix((np.where(agree, 1, 2).astype(np.int8), (face_of[a], face_of[b])), shape=(nf, nf))
        g = (g + g.T).tocsr()
        flip = np.zeros(nf, bool)
        seen = np.zeros(nf, bool)
        for start in range(nf):
            if seen[start]:
                continue
            seen[start] = True
            q = deque([start])
            while q:
                x = q.popleft()
                for k in range(g.indptr[x], g.indptr[x + 1]):
                    y = g.indices[k]
                    if not seen[y]:
                        seen[y] = True
                        flip[y] = flip[x] ^ (g.data[k] >= 2)
                        q.append(y)
        out = f.copy()
        out[flip] = out[flip][:, [0, 2, 1]]
        return out

    e = ntc.datasets.ellipsoid_mesh(n_lat=16, n_lon=32)
    for p in (0.0, 0.02, 0.5, 0.95):
        f = e.faces.copy()
        k = rng.random(len(f)) < p
        f[k] = f[k][:, [0, 2, 1]]
        two = np.concatenate([f, f[::-1] + e.n_vertices])
        m = ntc.Mesh(np.concatenate([e.vertices, e.vertices + 10]), two)
        np.testing.assert_array_equal(M.orient_consistently(m).faces, former(two))
