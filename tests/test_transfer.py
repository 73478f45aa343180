"""Tests of napari_tissue_cartography.transfer: rigid / shrink-wrap / conformal transfer,
QC, propagation through a movie. Analytic surfaces with known correspondences, and the
btc midgut time-lapse (initial_uv.obj carried through meshes/mesh_01..10.obj)."""

from __future__ import annotations

import threading
import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from napari_tissue_cartography import transfer as T
from napari_tissue_cartography.datasets import ellipsoid_mesh
from napari_tissue_cartography.types import InputError, Mesh

trimesh = pytest.importorskip("trimesh")

AXES = np.array([30.0, 20.0, 15.0])
BUMP = np.array([0.55, 0.5, 0.67]) / np.linalg.norm([0.55, 0.5, 0.67])  # off every symmetry plane


def _rot(rv):
    return T._rotvec(np.asarray(rv, float))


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
    return np.sqrt(T._Surface(target.vertices, target.faces).closest(v)[0])


R0 = _rot([0.4, -0.7, 1.1])
t0 = np.array([12.0, -5.0, 7.0])


@pytest.fixture(scope="module")
def sphere_case():
    ref = uv_sphere_ref()
    tgt, f = ico_target(4, R0, t0, 1.1)
    return ref, tgt, f


# ----------------------------------------------------------------------------------------
# rigid
# ----------------------------------------------------------------------------------------
def test_rigid_recovers_similarity(sphere_case):
    ref, tgt, f = sphere_case
    res = T.rigid_align(ref, tgt)
    assert np.linalg.det(res.rotation) == pytest.approx(1.0, abs=1e-9)
    assert res.scale == pytest.approx(1.1, rel=2e-3)
    np.testing.assert_allclose(res.rotation, R0, atol=5e-3)
    err = np.linalg.norm(res.vertices - f(ref.vertices), axis=1)
    assert err.max() < 0.1  # µm, on a ~35 µm shape
    assert not res.mirror_suspected


def test_rigid_without_scale_keeps_size(sphere_case):
    ref, tgt, _ = sphere_case
    res = T.rigid_align(ref, tgt, scale=False)
    assert res.scale == 1.0
    np.testing.assert_allclose(res.rotation, R0, atol=0.1)  # right orientation; a compromise fit


def test_rigid_refuses_mirror_image(sphere_case):
    ref, _, _ = sphere_case
    ico, _ = ico_target(4)
    mirrored = Mesh(ico.vertices * [1, 1, -1] @ R0.T + t0, ico.faces[:, ::-1])
    res = T.rigid_align(ref, mirrored)
    assert np.linalg.det(res.rotation) > 0  # never a reflection
    assert res.mirror_suspected
    with pytest.raises(InputError, match="mirror"):
        T.transfer_uv(ref, mirrored, "rigid")


def test_rigid_symmetric_shape_proper_rotation():
    # a plain ellipsoid is mirror symmetric: any fit is fine but never a reflection
    ref = ellipsoid_mesh((0, 0, 0), AXES, 24, 48)
    ico = trimesh.creation.icosphere(3)
    tgt = Mesh(np.asarray(ico.vertices) * AXES * [1, 1, -1], np.asarray(ico.faces))
    out, rep = T.transfer_uv(ref, tgt, "rigid", return_report=True)
    assert rep["rigid_det"] == pytest.approx(1.0)
    assert not rep["mirror_suspected"]
    assert surf_dist(out, tgt).mean() < 0.1


# ----------------------------------------------------------------------------------------
# shrink-wrap and conformal on the sphere
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("method, tol_mean, tol_max", [("shrinkwrap", 0.1, 0.3), ("conformal", 0.8, 2.5)])
def test_sphere_onto_rotated_ellipsoid(sphere_case, method, tol_mean, tol_max):
    ref, tgt, f = sphere_case
    out, rep = T.transfer_uv(ref, tgt, method, return_report=True)
    # contract: same faces and UV map, vertices on the target surface
    assert np.array_equal(out.faces, ref.faces)
    assert np.array_equal(out.uv, ref.uv) and np.array_equal(out.uv_faces, ref.uv_faces)
    assert surf_dist(out, tgt).max() < 1e-6
    # correspondence: each vertex lands on the transformed material point
    err = np.linalg.norm(out.vertices - f(ref.vertices), axis=1)
    assert err.mean() < tol_mean and err.max() < tol_max, (err.mean(), err.max())
    # the landmark (bump apex) lands on the transformed apex
    apex = int(np.argmax(ref.vertices @ BUMP / np.linalg.norm(ref.vertices, axis=1)))
    assert np.linalg.norm(out.vertices[apex] - f(ref.vertices[apex])) < tol_max
    assert rep["inverted_remaining"] == 0
    qc = T.transfer_qc(out, tgt, ref)
    assert qc["inverted"] == 0 and not qc["mirror"]
    assert qc["ok"], qc["reason"]


def test_rigid_output_is_a_copy(sphere_case):
    ref, tgt, _ = sphere_case
    v0 = ref.vertices.copy()
    out = T.transfer_uv(ref, tgt, "rigid")
    assert out is not ref and np.array_equal(ref.vertices, v0)


# ----------------------------------------------------------------------------------------
# tubes (annulus) and disks
# ----------------------------------------------------------------------------------------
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


@pytest.mark.parametrize("method, tol_mean", [("shrinkwrap", 1.5), ("conformal", 1.5)])
def test_straight_tube_onto_bent_tube(tube_case, method, tol_mean):
    ref, tgt, expected = tube_case
    out, rep = T.transfer_uv(ref, tgt, method, return_report=True)
    d = surf_dist(out, tgt)
    assert d.max() < 1e-6
    err = np.linalg.norm(out.vertices - expected, axis=1)
    assert err.mean() < tol_mean, err.mean()  # µm, on a 60 µm long, 10 µm radius tube
    # the tube stays a tube: the middle ring goes to the middle of the target
    assert rep["inverted_remaining"] == 0
    qc = T.transfer_qc(out, tgt, ref)
    assert qc["inverted"] == 0 and not qc["mirror"]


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


def test_disk_conformal_and_shrinkwrap():
    ref, (pr, pt), _ = cap(16, 48)
    R = _rot([0.5, 0.1, 0.3])
    tgt, _, embed = cap(21, 61, rot=R, shift=np.array([4.0, 0, 1]))
    expected = embed(pr, pt)
    for method, tol in (("shrinkwrap", 0.5), ("conformal", 1.0)):
        out = T.transfer_uv(ref, tgt, method)
        assert surf_dist(out, tgt).max() < 1e-6
        err = np.linalg.norm(out.vertices - expected, axis=1)
        assert err.mean() < tol, (method, err.mean())


def test_conformal_refuses_other_topology(sphere_case, tube_case):
    ref, tgt, _ = sphere_case
    tref, _, _ = tube_case
    with pytest.raises(InputError, match="topology"):
        T.transfer_uv(ref, Mesh(tref.vertices * 0.7, tref.faces), "conformal", max_rigid_distance=1e9)
    torus = trimesh.creation.torus(20.0, 8.0)
    tor = Mesh(np.asarray(torus.vertices), np.asarray(torus.faces))
    with pytest.raises(InputError, match="genus"):
        T.transfer_uv(tor, tor, "conformal")


# ----------------------------------------------------------------------------------------
# inversion repair
# ----------------------------------------------------------------------------------------
def test_inversion_repair_untangles_fold():
    ico = trimesh.creation.icosphere(3)
    tgt = Mesh(np.asarray(ico.vertices) * 10, np.asarray(ico.faces))
    surf = T._Surface(tgt.vertices, tgt.faces)
    x = tgt.vertices.copy()
    f = tgt.faces
    # fold: push a vertex across its neighbours, along the surface
    nb = np.unique(f[(f == 0).any(1)])
    nb = nb[nb != 0]
    x[0] = x[0] + 2.5 * (x[nb[0]] - x[0])
    _, I, x = surf.closest(x)
    bad, orient = T._inverted_faces(x, f, surf, I, 1.0)
    assert bad.sum() > 0
    L = T._uniform_laplacian(len(x), f)
    x2, I2, n0, n1 = T._repair_inversions(x, f, surf, I, L, orient)
    assert n0 == bad.sum() and n1 == 0
    assert np.sqrt(surf.closest(x2)[0]).max() < 1e-9  # still on the target


# ----------------------------------------------------------------------------------------
# QC
# ----------------------------------------------------------------------------------------
def test_qc_identity_and_flags(sphere_case, tmp_path):
    ref, _, _ = sphere_case
    qc = T.transfer_qc(ref, ref, ref)
    assert qc["mean_distance"] < 1e-9 and qc["hausdorff"] < 1e-9
    assert qc["inverted"] == 0 and not qc["mirror"]
    assert qc["conformal_max"] == pytest.approx(1.0, abs=1e-6)
    assert qc["area_log_std"] < 1e-9 and qc["angle_error_deg"] < 1e-6
    assert qc["ok"] and qc["reason"] == ""
    # a mirrored copy (same faces): flagged as a mirror flip
    mir = ref.copy(vertices=ref.vertices * [1, 1, -1])
    q2 = T.transfer_qc(mir, Mesh(mir.vertices, mir.faces), ref)
    assert q2["mirror"] and not q2["ok"] and "mirror" in q2["reason"]
    # far from the target: distance flagged (0.1 × edge length default)
    off = ref.copy(vertices=ref.vertices * 1.05)
    q3 = T.transfer_qc(off, ref, ref)
    assert not q3["ok"] and "distance" in q3["reason"]
    assert q3["mean_distance"] == pytest.approx(np.mean(np.linalg.norm(ref.vertices, axis=1)) * 0.05, rel=0.2)
    # stretched: area ratio and conformal distortion seen
    st = ref.copy(vertices=ref.vertices * [1.5, 1, 1])
    q4 = T.transfer_qc(st, Mesh(st.vertices, st.faces), ref)
    assert q4["conformal_max"] > 1.3 and q4["area_log_std"] > 0.05
    with pytest.raises(InputError, match="faces"):
        T.transfer_qc(Mesh(ref.vertices[:3], [[0, 1, 2]]), ref, ref)
    tab = T.qc_table([dict(qc, frame=1), dict(q3, frame=0)])
    assert list(tab["frame"]) == [0, 1] and list(tab.columns[:3]) == ["frame", "ok", "reason"]
    p = T.plot_qc(tab, tmp_path / "qc.svg")
    root = ET.parse(p).getroot()
    assert root.tag.endswith("svg")
    assert len([e for e in root.iter() if e.tag.endswith("polyline")]) == 6
    # the failing frame is shaded: one shading rect per panel
    assert len([e for e in root.iter() if e.tag.endswith("rect") and e.get("fill") == "#f4b6b6"]) == 3
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        with pytest.raises(InputError, match="matplotlib"):
            T.plot_qc(tab, tmp_path / "qc.png")
    else:
        assert T.plot_qc(tab, tmp_path / "qc.png").stat().st_size > 0


# ----------------------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------------------
def test_bad_input(sphere_case):
    ref, tgt, _ = sphere_case
    empty = Mesh(np.zeros((0, 3)), np.zeros((0, 3), int))
    with pytest.raises(InputError, match="reference: the mesh is empty"):
        T.transfer_uv(empty, tgt)
    with pytest.raises(InputError, match="target: the mesh is empty"):
        T.transfer_uv(ref, empty)
    with pytest.raises(InputError, match="method"):
        T.transfer_uv(ref, tgt, "elastic")
    with pytest.raises(InputError, match="Mesh"):
        T.transfer_uv(ref.vertices, tgt)
    # a long thin tube cannot be brought onto the ellipsoid: the frames do not overlap
    thin, _, _ = tube(24, 40, radius=2.0, length=200.0)
    with pytest.raises(InputError, match="do not overlap"):
        T.transfer_uv(ref, thin)
    with pytest.raises(InputError, match="do not overlap"):
        T.transfer_uv(ref, tgt, max_rigid_distance=1e-6)


# ----------------------------------------------------------------------------------------
# propagation
# ----------------------------------------------------------------------------------------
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


def test_propagate_both_directions():
    frames, maps = _movie(5)
    key = 2
    ref0 = uv_sphere_ref(24, 48)
    ref = ref0.copy(vertices=maps[key](ref0.vertices))
    calls = []
    meshes, tab = T.propagate_uv(ref, key, frames, progress=lambda d, t, r: calls.append((d, t, r["frame"])))
    assert meshes[key] is ref
    assert [c[2] for c in calls] == [2, 3, 4, 1, 0] and calls[-1][:2] == (5, 5)
    assert list(tab["frame"]) == [0, 1, 2, 3, 4]
    assert tab["ok"].all(), tab["reason"].tolist()
    assert list(tab["source_frame"]) == [1, 2, 2, 2, 3]
    for i, m in enumerate(meshes):
        assert np.array_equal(m.faces, ref.faces) and np.array_equal(m.uv, ref.uv)
        err = np.linalg.norm(m.vertices - maps[i](ref0.vertices), axis=1)
        assert err.mean() < 0.15, (i, err.mean())
        if i != key:  # (the reference is the analytic surface, not the frame's polygons)
            assert surf_dist(m, frames[i]).max() < 1e-6


def test_propagate_reports_failed_frames_and_cancel():
    frames, maps = _movie(5)
    ref0 = uv_sphere_ref(24, 48)
    ref = ref0.copy(vertices=maps[0](ref0.vertices))
    bad = list(frames)
    bad[2] = Mesh(np.zeros((0, 3)), np.zeros((0, 3), int))  # an empty frame
    thin, _, _ = tube(24, 40, radius=2.0, length=200.0)
    bad[3] = thin  # a frame that does not overlap
    with pytest.warns(RuntimeWarning, match="frame 2 failed"):
        meshes, tab = T.propagate_uv(ref, 0, bad, direction="forward")
    assert meshes[2] is None and meshes[3] is None
    assert not tab.loc[2, "ok"] and "empty" in tab.loc[2, "reason"]
    assert not tab.loc[3, "ok"] and "do not overlap" in tab.loc[3, "reason"]
    # frame 4 is reached from the last good frame (1), and is fine
    assert tab.loc[4, "ok"] and tab.loc[4, "source_frame"] == 1
    err = np.linalg.norm(meshes[4].vertices - maps[4](ref0.vertices), axis=1)
    assert err.mean() < 0.3
    # direction: frames not visited are reported
    _, tab2 = T.propagate_uv(ref, 0, frames[:2], direction="backward")
    assert not tab2.loc[1, "ok"] and "not computed" in tab2.loc[1, "reason"]
    # cancel after the first frame
    ev = threading.Event()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        m3, tab3 = T.propagate_uv(ref, 0, frames, progress=lambda d, t, r: ev.set() if d == 2 else None, cancel=ev)
    assert list(tab3["ok"]) == [True, True, False, False, False]
    assert (tab3["reason"][2:] == "cancelled").all() and m3[2] is None
    with pytest.raises(InputError, match="key_frame_index"):
        T.propagate_uv(ref, 7, frames)
    with pytest.raises(InputError, match="empty"):
        T.propagate_uv(ref, 0, [])
    with pytest.raises(InputError, match="frames\\[1\\]"):
        T.propagate_uv(ref, 0, [frames[0], "mesh.obj"])


# ----------------------------------------------------------------------------------------
# real data: the btc midgut time-lapse
# ----------------------------------------------------------------------------------------
def _read(path):
    from napari_tissue_cartography.io import read_obj

    return read_obj(path)


def test_midgut_movie(shared_data):
    d = shared_data / "midgut"
    ref = _read(d / "initial_uv.obj")
    assert ref.has_uv
    frames = [_read(d / "meshes" / f"mesh_{i:02d}.obj") for i in range(1, 11)]
    meshes, tab = T.propagate_uv(ref, 0, frames, "shrinkwrap")
    assert len(meshes) == 10 and tab["ok"].all(), tab["reason"].tolist()
    for i, m in enumerate(meshes):
        assert np.array_equal(m.faces, ref.faces)
        assert np.array_equal(m.uv, ref.uv) and np.array_equal(m.uv_faces, ref.uv_faces)
    # every frame within 0.2 µm mean and 1.5 µm max of its target, in both directions
    assert (tab["mean_distance"] <= 0.2).all() and (tab["mean_distance_back"] <= 0.2).all()
    assert (tab["max_distance"] <= 1.5).all() and (tab["hausdorff"] <= 1.5).all(), tab["hausdorff"].tolist()
    assert (tab["inverted"] == 0).all() and not tab["mirror"].any()
    # the map is carried smoothly: little angle distortion accumulates over the movie
    assert tab["conformal_p99"].max() < 3.0
    # independent check of the distances against libigl directly, last frame
    import igl

    d2, _, _ = igl.point_mesh_squared_distance(meshes[-1].vertices, frames[-1].vertices, frames[-1].faces)
    assert np.sqrt(d2).max() <= 1.5 and np.sqrt(d2).mean() <= 0.2


def test_midgut_mirror_refused(shared_data):
    d = shared_data / "midgut"
    ref = _read(d / "initial_uv.obj")
    f = _read(d / "meshes" / "mesh_05.obj")
    flipped = Mesh(f.vertices * [1, -1, 1], f.faces)  # Y axis reversed: a mirror image
    with pytest.raises(InputError, match="mirror image"):
        T.transfer_uv(ref, flipped)
    res = T.rigid_align(ref, f)  # the true frame: no suspicion, a proper rotation near identity
    assert not res.mirror_suspected and res.mirror_distance is None
    assert np.linalg.det(res.rotation) > 0 and np.abs(res.rotation - np.eye(3)).max() < 0.1


def test_loose_vertices_are_not_part_of_the_surface():
    # OBJ files (Blender exports, btc's Drosophila mesh) may hold vertices that no face uses;
    # one far away must not make the frames "not overlap" nor fail the QC distances
    ref = ellipsoid_mesh((0, 0, 0), AXES, 24, 48)
    ico = trimesh.creation.icosphere(3)  # 642 vertices: all of them are ICP samples
    v = np.asarray(ico.vertices) * AXES
    tgt = Mesh(np.vstack([v, [[1e4, 0.0, 0.0]]]), np.asarray(ico.faces))
    plain = Mesh(v, np.asarray(ico.faces))
    for method in ("shrinkwrap", "conformal"):
        out, rep = T.transfer_uv(ref, tgt, method, return_report=True)
        assert rep["rigid_mean_distance"] < 0.5
        qc = T.transfer_qc(out, tgt, ref)
        assert qc["ok"], (method, qc["reason"])
        assert qc["hausdorff"] < 0.5 and qc["max_distance_back"] < 0.5
        # the loose vertex changes nothing
        np.testing.assert_allclose(out.vertices, T.transfer_uv(ref, plain, method).vertices, atol=1e-9)
    loose_ref = Mesh(np.vstack([ref.vertices, [[1e4, 0.0, 0.0]]]), ref.faces, uv=ref.uv, uv_faces=ref.uv_faces)
    for method in ("rigid", "shrinkwrap", "conformal"):
        out = T.transfer_uv(loose_ref, plain, method)
        assert np.array_equal(out.faces, loose_ref.faces)
        qc = T.transfer_qc(out, plain, loose_ref)
        assert qc["ok"], (method, qc["reason"])
        assert qc["max_distance"] < 0.5 and not qc["mirror"]
