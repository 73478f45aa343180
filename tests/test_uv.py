"""Tests of the UV maps (uv.py) on surfaces with known answers, and on btc's real meshes."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial import Delaunay

from napari_tissue_cartography import datasets
from napari_tissue_cartography import uv as U
from napari_tissue_cartography.mesh import boundary_loops, signed_volume, submesh
from napari_tissue_cartography.types import InputError, Mesh


# ------------------------------------------------------------------------------------------
# analytic meshes
# ------------------------------------------------------------------------------------------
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


# ------------------------------------------------------------------------------------------
# uv_quality, face_to_vertex, normalize_uv
# ------------------------------------------------------------------------------------------
def test_quality_identity_and_affine_stretch():
    m = plane_grid()
    yx = m.vertices[:, 1:]
    ident = m.copy(uv=yx[:, ::-1] / 10.0, uv_faces=m.faces)  # u = X, v = Y: an isometry
    q = U.uv_quality(ident)
    assert q["n_flipped"] == 0 and not q["mirrored"]
    np.testing.assert_allclose(q["conformal_distortion_per_face"], 1.0, atol=1e-12)
    np.testing.assert_allclose(q["area_distortion_per_face"], 0.0, atol=1e-12)
    assert q["uv_per_um"] == pytest.approx(0.1)
    # an affine stretch by 3 along u: sigma1/sigma2 = 3 everywhere, no area distortion
    st = m.copy(uv=np.stack([3 * yx[:, 1], yx[:, 0]], 1) / 30.0, uv_faces=m.faces)
    q = U.uv_quality(st)
    np.testing.assert_allclose(q["conformal_distortion_per_face"], 3.0, rtol=1e-12)
    assert q["conformal_mean"] == pytest.approx(3.0) and q["conformal_p95"] == pytest.approx(3.0)
    np.testing.assert_allclose(q["area_distortion_per_face"], 0.0, atol=1e-12)
    # a mirrored map is legal: no flipped triangles, reported as mirrored
    mir = m.copy(uv=np.stack([-yx[:, 1], yx[:, 0]], 1), uv_faces=m.faces)
    q = U.uv_quality(mir)
    assert q["mirrored"] and q["n_flipped"] == 0


def test_quality_area_ratio_of_two_scaled_halves():
    # left half of the plane mapped at scale 1, right half at scale 2 (separate charts):
    # shares of UV area are 1/5 and 4/5 of halves with equal 3D area -> r = 2/5 and 8/5
    m = plane_grid(nx=10, ny=4)
    cen = m.vertices[m.faces].mean(1)
    right = cen[:, 2] > 5
    uv_left = m.vertices[:, [2, 1]]
    uv_right = m.vertices[:, [2, 1]] * 2 + np.array([20.0, 0.0])
    uv = np.concatenate([uv_left, uv_right])
    uvf = np.where(right[:, None], m.faces + m.n_vertices, m.faces)
    q = U.uv_quality(m.copy(uv=uv, uv_faces=uvf))
    np.testing.assert_allclose(q["area_ratio_per_face"][~right], 2 / 5, rtol=1e-12)
    np.testing.assert_allclose(q["area_ratio_per_face"][right], 8 / 5, rtol=1e-12)
    assert q["area_log_min"] == pytest.approx(np.log(0.4))
    assert q["area_log_max"] == pytest.approx(np.log(1.6))
    np.testing.assert_allclose(q["conformal_distortion_per_face"], 1.0, atol=1e-12)
    assert q["n_charts"] == 2 and q["n_uv_boundary_loops"] == 2


def test_quality_counts_flipped_faces_and_missing_uv():
    m = plane_grid()
    uvf = m.faces.copy()
    bad = np.array([3, 17, 40])
    uvf[bad] = uvf[bad][:, [0, 2, 1]]  # these three are drawn clockwise
    q = U.uv_quality(m.copy(uv=m.vertices[:, [2, 1]], uv_faces=uvf))
    assert q["n_flipped"] == 3
    assert np.array_equal(np.flatnonzero(q["flipped"]), bad)
    # faces without UV: NaN, excluded
    uvf2 = m.faces.copy()
    uvf2[:5] = -1
    q = U.uv_quality(m.copy(uv=m.vertices[:, [2, 1]], uv_faces=uvf2))
    assert q["n_faces_without_uv"] == 5
    assert np.isnan(q["conformal_distortion_per_face"][:5]).all()
    assert np.isfinite(q["conformal_distortion_per_face"][5:]).all()
    with pytest.raises(InputError, match="no UV"):
        U.uv_quality(m)


def test_face_to_vertex_area_weighted():
    # two triangles sharing vertices 0 and 2, areas 1/2 and 2
    v = np.array([[0, 0, 0], [0, 0, 1], [0, 1, 0], [0, -2, 0]], float)
    m = Mesh(v, [[0, 1, 2], [0, 3, 1]])
    a = np.array([0.5, 1.0])
    assert np.allclose([0.5, 1.0], 0.5 * np.linalg.norm(np.cross(v[[1, 3]] - v[0], v[[2, 1]] - v[0]), axis=1))
    out = U.face_to_vertex(m, [1.0, 4.0])
    w = (1.0 * a[0] + 4.0 * a[1]) / a.sum()
    np.testing.assert_allclose(out, [w, w, 1.0, 4.0])
    out = U.face_to_vertex(m, [np.nan, 4.0])
    np.testing.assert_allclose(out, [4.0, 4.0, np.nan, 4.0])
    with pytest.raises(InputError):
        U.face_to_vertex(m, [1.0, 2.0, 3.0])


def test_normalize_uv_keeps_aspect_and_centres():
    uv = np.array([[10.0, 5.0], [14.0, 5.0], [14.0, 7.0]])
    out = U.normalize_uv(uv)
    np.testing.assert_allclose(out, [[0, 0.25], [1, 0.25], [1, 0.75]])
    out = U.normalize_uv(uv, margin=0.1)
    np.testing.assert_allclose(out, [[0.1, 0.3], [0.9, 0.3], [0.9, 0.7]])
    with pytest.raises(InputError):
        U.normalize_uv(np.ones((3, 2)))
    with pytest.raises(InputError):
        U.normalize_uv(uv, margin=0.5)


# ------------------------------------------------------------------------------------------
# disk maps
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["harmonic", "lscm", "arap", "slim"])
def test_flat_disk_is_mapped_isometrically(method):
    m = flat_disk()
    out = U.uv_disk(m, method=method)
    assert np.array_equal(out.faces, m.faces) and np.array_equal(out.vertices, m.vertices)
    q = U.uv_quality(out)
    assert q["n_flipped"] == 0 and not q["mirrored"]
    # a flat disk: every method reproduces it up to a similarity
    assert q["conformal_max"] < 1 + 1e-3
    assert max(abs(q["area_log_min"]), abs(q["area_log_max"])) < 5e-3
    assert out.uv.min() >= 0 and out.uv.max() <= 1
    # fits the unit square: one extent is 1, centred
    ext = out.uv.max(0) - out.uv.min(0)
    assert ext.max() == pytest.approx(1.0)
    np.testing.assert_allclose((out.uv.max(0) + out.uv.min(0)) / 2, 0.5, atol=1e-12)


def test_hemisphere_disk_maps():
    m = hemisphere()
    res = {meth: U.uv_quality(U.uv_disk(m, method=meth)) for meth in ("harmonic", "lscm", "arap", "slim")}
    for meth, q in res.items():
        assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0, meth
        assert q["n_uv_boundary_loops"] == 1 and q["n_charts"] == 1, meth
    # conformal maps are nearly angle preserving; area-preserving energies trade angles for area
    assert res["harmonic"]["conformal_mean"] < 1.08
    assert res["lscm"]["conformal_p95"] < 1.12
    assert res["slim"]["area_log_abs_mean"] < 0.7 * res["lscm"]["area_log_abs_mean"]
    assert res["arap"]["area_log_abs_mean"] < 0.8 * res["lscm"]["area_log_abs_mean"]
    # harmonic with a circle boundary: the boundary loop is on a circle in UV
    out = U.uv_disk(m, method="harmonic")
    bnd = boundary_loops(out.uv_faces)[0]
    r = np.linalg.norm(out.uv[bnd] - 0.5, axis=1)
    np.testing.assert_allclose(r, 0.5, atol=1e-9)


def test_disk_map_rejects_non_disks():
    with pytest.raises(InputError, match="closed .*uv_from_seam"):
        U.uv_disk(unit_sphere(12, 24))
    with pytest.raises(InputError, match="uv_tube"):
        U.uv_disk(open_cylinder())
    d = flat_disk()
    two = Mesh(np.concatenate([d.vertices, d.vertices + [0, 50, 0]]), np.concatenate([d.faces, d.faces + d.n_vertices]))
    with pytest.raises(InputError, match="2 connected components"):
        U.uv_disk(two)
    # two fans touching at one vertex (a bowtie)
    v = np.array([[0, 0, 0], [0, 1, 0], [0, 1, 1], [0, -1, 0], [0, -1, -1]], float)
    with pytest.raises(InputError, match="vertex 0 is non-manifold"):
        U.uv_disk(Mesh(v, [[0, 1, 2], [0, 3, 4]]))
    # a fin: three faces on one edge
    v = np.array([[0, 0, 0], [0, 1, 0], [0, 0, 1], [0, 1, 1], [1, 0.5, 0.5], [0, -1, 0.5]], float)
    with pytest.raises(InputError, match="non-manifold edge"):
        U.uv_disk(Mesh(v, [[0, 1, 2], [1, 0, 3], [0, 1, 4]]))
    with pytest.raises(InputError, match="method"):
        U.uv_disk(d, method="magic")
    with pytest.raises(InputError, match="harmonic"):
        U.uv_disk(d, method="harmonic", boundary="free")


# ------------------------------------------------------------------------------------------
# seams
# ------------------------------------------------------------------------------------------
def test_closest_vertices_and_far_points():
    m = unit_sphere(12, 24)
    idx = np.array([0, 5, 77, m.n_vertices - 1])
    p = m.vertices[idx] * 1.01
    assert np.array_equal(U.closest_vertices(m, p), idx)
    assert np.array_equal(U.closest_vertices(m, m.vertices[5]), [5])
    with pytest.raises(InputError, match="point 1 .* from the surface"):
        U.closest_vertices(m, [m.vertices[0], [5.0, 5.0, 5.0]])


def test_geodesic_path_on_grid_and_sphere():
    m = plane_grid(nx=10, ny=6)
    # along the bottom row: a straight edge path of length 10
    path = U.geodesic_path(m, [0, 10])
    assert np.array_equal(path, np.arange(11))
    # through a middle stop
    p2 = U.geodesic_path(m, [0, 5 * 11 + 5, 10])
    assert p2[0] == 0 and p2[-1] == 10 and 5 * 11 + 5 in p2
    # sphere: pole to pole along a meridian (n_lat - 1 rings + 2 poles), length ~ pi
    s = unit_sphere(24, 48)
    long_y = datasets.ellipsoid_mesh(semi_axes=(1, 2, 1), n_lat=24, n_lon=48)
    assert sorted(U.principal_poles(long_y).tolist()) == [0, s.n_vertices - 1]
    path = U.geodesic_path(s, [0, s.n_vertices - 1])
    assert len(path) == 25
    length = np.linalg.norm(np.diff(s.vertices[path], axis=0), axis=1).sum()
    assert length == pytest.approx(24 * 2 * np.sin(np.pi / 48))  # chords of the meridian
    with pytest.raises(InputError):
        U.geodesic_path(s, [3])


def test_cut_sphere_pole_to_pole_gives_a_flip_free_disk():
    s = unit_sphere(24, 48)
    path = U.geodesic_path(s, [0, s.n_vertices - 1])
    cut, new_to_old = U.cut_along_path(s, path)
    # interior seam vertices are doubled, the two end points are not
    assert cut.n_vertices == s.n_vertices + len(path) - 2
    assert np.array_equal(cut.vertices, s.vertices[new_to_old])
    assert np.array_equal(new_to_old[cut.faces], s.faces)
    assert len(boundary_loops(cut.faces)) == 1
    for method in ("harmonic", "lscm", "slim"):
        out = U.uv_from_seam(s, path, method=method)
        assert np.array_equal(out.faces, s.faces) and np.array_equal(out.vertices, s.vertices)
        q = U.uv_quality(out)
        assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0, method
        assert q["n_uv_boundary_loops"] == 1 and q["n_charts"] == 1, method
        assert out.uv.min() >= 0 and out.uv.max() <= 1
    # seam vertices have two UV copies, the others one
    copies = np.bincount(out.faces.ravel()[np.unique(out.uv_faces.ravel(), return_index=True)[1]], minlength=s.n_vertices)
    assert np.all(copies[path[1:-1]] == 2)
    assert np.all(np.delete(copies, path[1:-1]) == 1)


def test_cut_rejects_bad_paths():
    s = unit_sphere(12, 24)
    with pytest.raises(InputError, match="not an edge"):
        U.cut_along_path(s, [0, s.n_vertices - 1])
    with pytest.raises(InputError, match="closed"):
        U.cut_along_path(s, [1, 2, 3, 1])
    with pytest.raises(InputError, match="simple"):
        U.cut_along_path(s, [1, 2, 1, 25])
    with pytest.raises(InputError, match="at least 2"):
        U.cut_along_path(s, [1])
    # a tube cut along a path that does not join its two loops is still a tube
    c = open_cylinder(n_along=10)
    inner = [5, 6, 7]  # along the tube in the middle, away from both ends
    with pytest.raises(InputError, match="does not give a disk"):
        U.cut_along_path(c, inner)
    # a torus cut along an open path is a slit torus, not a disk
    t = torus()
    with pytest.raises(InputError, match="does not give a disk"):
        U.uv_from_seam(t, [0, 12, 24, 36])  # vertices (i, 0), i = 0..3: edges along u
    # ...while a path from one loop to the other cuts the tube into a disk
    cut, _ = U.cut_along_path(c, np.arange(11))
    assert len(boundary_loops(cut.faces)) == 1


# ------------------------------------------------------------------------------------------
# tubes
# ------------------------------------------------------------------------------------------
def test_tube_of_a_cylinder_is_an_isometric_rectangle():
    r, L, n = 5.0, 40.0, 32
    c = open_cylinder(r, L, n_around=n)
    out = U.uv_tube(c)
    assert np.array_equal(out.faces, c.faces)
    q = U.uv_quality(out)
    assert q["n_flipped"] == 0 and q["n_charts"] == 1 and q["n_uv_boundary_loops"] == 1
    # the prism is developable: the map is an isometry up to scale
    assert q["conformal_max"] < 1 + 1e-6
    assert max(abs(q["area_log_min"]), abs(q["area_log_max"])) < 1e-6
    ext = out.uv.max(0) - out.uv.min(0)
    perimeter = n * 2 * r * np.sin(np.pi / n)
    assert ext[0] / ext[1] == pytest.approx(perimeter / L, rel=1e-6)
    # v runs along the axis (Y), u around it
    v_of_vertex = np.zeros(c.n_vertices)
    v_of_vertex[out.faces.ravel()] = out.uv[out.uv_faces.ravel(), 1]
    y = c.vertices[:, 1]
    np.testing.assert_allclose((v_of_vertex - v_of_vertex.min()) / ext[1], y / L, atol=1e-9)
    # ends[0] near the far loop (y = L) puts v = 0 there
    far = int(np.argmax(y))
    rev = U.uv_tube(c, ends=[far, 0])
    v_rev = np.zeros(c.n_vertices)
    v_rev[rev.faces.ravel()] = rev.uv[rev.uv_faces.ravel(), 1]
    np.testing.assert_allclose((v_rev - v_rev.min()) / ext[1], 1 - y / L, atol=1e-9)


def test_tube_of_a_closed_elongated_surface_has_caps():
    e = datasets.ellipsoid_mesh(semi_axes=(10.0, 30.0, 10.0), n_lat=32, n_lon=32)
    out = U.uv_tube(e)
    assert np.array_equal(out.faces, e.faces)
    q = U.uv_quality(out)
    assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0
    assert q["n_charts"] == 3  # the rectangle and two caps
    assert out.uv.min() >= 0 and out.uv.max() <= 1
    part = U.uv_tube(e, caps="none")
    qp = U.uv_quality(part)
    assert qp["n_charts"] == 1 and 0 < qp["n_faces_without_uv"] < e.n_faces // 3
    with pytest.raises(InputError, match="not a tube"):
        U.uv_tube(flat_disk())
    with pytest.raises(InputError, match="cap_size"):
        U.uv_tube(e, cap_size=0.7)


# ------------------------------------------------------------------------------------------
# projections
# ------------------------------------------------------------------------------------------
def test_axis_projection_of_a_height_field():
    m = plane_grid(nx=8, ny=4)
    v = m.vertices.copy()
    v[:, 0] = 0.3 * np.sin(v[:, 2]) + 0.1 * v[:, 1]  # z = f(y, x)
    hf = Mesh(v, m.faces)
    out = U.uv_axis(hf, axis=0)
    # u = X, v = -Y, scaled by 1/8 (X extent), centred
    np.testing.assert_allclose(out.uv[:, 0], v[:, 2] / 8)
    np.testing.assert_allclose(out.uv[:, 1], 0.5 + (2 - v[:, 1]) / 8)
    assert U.uv_quality(out)["n_flipped"] == 0
    # btc's project_from_axis(axis1, axis2): u, v along given directions
    d = U.uv_axis(hf, directions=[(0, 0, 2.0), (0, 1.0, 0)])
    np.testing.assert_allclose(d.uv[:, 0], v[:, 2] / 8)
    np.testing.assert_allclose(d.uv[:, 1], 0.5 + (v[:, 1] - 2) / 8)
    with pytest.raises(InputError, match="parallel"):
        U.uv_axis(hf, directions=[(0, 0, 1.0), (0, 0, 2.0)])
    with pytest.warns(UserWarning, match="fold back"):
        U.uv_axis(unit_sphere(12, 24), axis=1)


def test_cylindrical_map_of_a_cylinder():
    r, L, n = 5.0, 40.0, 32
    c = open_cylinder(r, L, n_around=n)
    for axis in (1, None):  # given, and the principal axis found by itself
        out = U.uv_cylindrical(c, axis=axis)
        q = U.uv_quality(out)
        assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0
        assert out.uv.min() >= 0 and out.uv.max() <= 1
        assert q["conformal_max"] < 1.01  # flat facets vs the arc: chord/arc ~ 0.998
        # a proper seam: one extra column of UVs, no face spans the map
        assert len(out.uv) == c.n_vertices + 21  # one column of n_along + 1 copies
        span = np.ptp(out.uv[out.uv_faces][:, :, 0], axis=1)
        assert span.max() < 1.5 / n
    # u proportional to the angle: within every face, du = (r / L) dtheta (the map is scaled
    # by 1/L, the longer side) with theta counter-clockwise about +Y, i.e. atan2(Z, X)
    out = U.uv_cylindrical(c, axis=1, center=(0, 0, 0))
    corner_uv = out.uv[out.uv_faces]  # (F, 3, 2)
    theta = np.arctan2(c.vertices[:, 0], c.vertices[:, 2])[c.faces]
    dth = np.angle(np.exp(1j * (theta[:, 1:] - theta[:, :1])))  # wrapped to (-pi, pi]
    du = corner_uv[:, 1:, 0] - corner_uv[:, :1, 0]
    np.testing.assert_allclose(du, r / L * dth, atol=1e-12)
    ext = out.uv.max(0) - out.uv.min(0)
    assert ext[0] / ext[1] == pytest.approx(2 * np.pi * r / L, rel=1e-9)
    vv = corner_uv[:, :, 1].ravel()
    np.testing.assert_allclose((vv - vv.min()) / ext[1], c.vertices[c.faces.ravel(), 1] / L, atol=1e-9)


def test_given_axis_is_aimed_through_the_poles():
    """A closed surface whose poles are off the given axis (a mesh from marching cubes, a
    slightly tilted embryo): the axis is re-aimed through the extreme vertices, so no face
    surrounds it (such a face is smeared across the whole map: a stray line, flipped)."""
    m = datasets.ellipsoid_mesh((0, 0, 0), (10, 30, 10), 16, 32, polar_axis=1)
    a = np.deg2rad(2.0)  # the long axis tilted from Y towards Z; poles ~1 µm off the Y line
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    tilted = Mesh(m.vertices @ rot.T + (1.0, 2.0, 3.0), m.faces)
    poles = [0, tilted.n_vertices - 1]
    for fn in (U.uv_cylindrical, U.uv_spherical):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # "faces surround the axis": smeared triangles
            out = fn(tilted, axis=1)
        q = U.uv_quality(out)
        assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0, fn.__name__
        span = np.ptp(out.uv[out.uv_faces][:, :, 0], axis=1)
        assert span.max() < 0.1, (fn.__name__, span.max())  # a face spans at most ~1/32 turn (+ pole fan)
        for p in poles:  # the poles are on the axis: one UV per face around them
            at = tilted.faces == p
            assert len(np.unique(out.uv_faces[at])) == at.sum(), fn.__name__
    # an explicit centre is kept as given (no re-aiming): the analytic frame of the user
    out = U.uv_cylindrical(m, axis=1, center=(0, 0, 0))
    assert U.uv_quality(out)["n_flipped"] == 0


def test_spherical_map_of_a_sphere_and_the_embryo():
    s = unit_sphere(24, 48)
    out = U.uv_spherical(s)
    q = U.uv_quality(out)
    assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0 and q["n_charts"] == 1
    assert np.array_equal(out.faces, s.faces)
    ext = out.uv.max(0) - out.uv.min(0)
    assert ext[0] / ext[1] == pytest.approx(2.0, rel=0.05)
    # v = 0.25 + 0.5 (1 - colatitude / pi) at every corner (the polar axis is Y)
    v_corner = out.uv[out.uv_faces][:, :, 1]
    colat = np.arccos(np.clip(s.vertices[s.faces][:, :, 1], -1, 1))
    np.testing.assert_allclose(v_corner, 0.25 + 0.5 * (1 - colat / np.pi), atol=1e-9)
    # each pole has one UV per face around it
    n_pole_faces = np.sum(s.faces == 0)
    assert len(np.unique(out.uv_faces[s.faces == 0])) == n_pole_faces
    # the synthetic embryo: long axis Y found as the polar axis, flip-free
    emb = datasets.embryo_mesh(24, 48)
    qe = U.uv_quality(U.uv_spherical(emb))
    assert qe["n_flipped"] == 0 and qe["n_degenerate_uv"] == 0
    with pytest.raises(InputError, match="axis"):
        U.uv_spherical(s, axis=(0, 0, 0))


# ------------------------------------------------------------------------------------------
# atlas
# ------------------------------------------------------------------------------------------
def test_xatlas_atlas_on_a_small_mesh():
    m = datasets.ellipsoid_mesh(n_lat=12, n_lon=24)
    out = U.uv_atlas(m)
    assert np.array_equal(out.faces, m.faces) and np.array_equal(out.vertices, m.vertices)
    q = U.uv_quality(out)
    assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0
    assert out.uv.min() >= 0 and out.uv.max() <= 1
    assert q["n_charts"] > 1 and q["conformal_p95"] < 1.5
    # packing charts made otherwise: the tube's three charts keep their shapes
    e = datasets.ellipsoid_mesh(semi_axes=(10.0, 30.0, 10.0), n_lat=24, n_lon=24)
    tube = U.uv_tube(e)
    packed = U.uv_atlas(tube, pack_only=True)
    qp, qt = U.uv_quality(packed), U.uv_quality(tube)
    assert qp["n_charts"] == 3 and qp["n_flipped"] == 0
    np.testing.assert_allclose(qp["conformal_distortion_per_face"], qt["conformal_distortion_per_face"], rtol=1e-3)
    with pytest.raises(InputError, match="pack_only"):
        U.uv_atlas(m.copy(uv=None), pack_only=True)


# ------------------------------------------------------------------------------------------
# btc's real meshes
# ------------------------------------------------------------------------------------------
def test_drosophila_seam_from_pole_to_pole(shared_data):
    m = load_obj(shared_data / "drosophila" / "Drosophila_CAAX-mCherry_mesh_uv.obj")
    # closed genus 0 (Euler 2, no boundary)
    assert len(boundary_loops(m.faces)) == 0
    # Blender's own UV map of this file: three charts, no flipped triangles
    qf = U.uv_quality(m)
    assert qf["n_charts"] == 3 and qf["n_flipped"] == 0
    plain = Mesh(m.vertices, m.faces)
    poles = U.principal_poles(plain)
    # the embryo's long axis is its mesh-x (the stack's z for this file): ~500 µm apart
    d = plain.vertices[poles[1]] - plain.vertices[poles[0]]
    assert np.argmax(np.abs(d)) == int(np.argmax(np.ptp(plain.vertices, axis=0)))
    # picked points (µm) 1 µm off the surface snap back to the poles
    n = plain.normals[poles]
    assert np.array_equal(U.closest_vertices(plain, plain.vertices[poles] + n), poles)
    path = U.geodesic_path(plain, poles)
    out = U.uv_from_seam(plain, path)
    q = U.uv_quality(out)
    assert np.array_equal(out.faces, m.faces)
    assert q["n_flipped"] == 0 and q["n_uv_boundary_loops"] == 1 and q["n_charts"] == 1
    assert q["conformal_p95"] < 1.5
    qs = U.uv_quality(U.uv_spherical(plain))
    assert qs["n_flipped"] <= 2  # the pole fans of an irregular mesh


def test_midgut_tube(shared_data):
    m = load_obj(shared_data / "midgut" / "meshes" / "mesh_01.obj")
    assert signed_volume(m.vertices, m.faces) < 0  # btc's midgut winds inward; legal here
    out = U.uv_tube(m)
    q = U.uv_quality(out)
    assert np.array_equal(out.faces, m.faces)
    assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0 and q["n_charts"] == 3
    assert np.median(q["conformal_distortion_per_face"]) < 1.1
    assert out.uv.min() >= 0 and out.uv.max() <= 1
