"""OBJ reader / writer: index forms, polygons, objects, exactness, round trips, atomic writes."""

from __future__ import annotations

import os
import stat
import warnings
from pathlib import Path

import numpy as np
import pytest

from napari_tissue_cartography import InputError, Mesh
from napari_tissue_cartography.io import obj as objmod
from napari_tissue_cartography.io import _files as filesmod
from napari_tissue_cartography.io.obj import (
    InputWarning,
    OutputExistsError,
    read_obj,
    write_obj,
)

from _shared import shared_data_dir as _shared_data_dir

# Every OBJ of the reference data (the list below is what the folder held when these tests
# were written; the glob picks up any that are added).
_KNOWN = [
    "basics/basics_example_mesh_marching_cubes.obj",
    "basics/basics_example_mesh_remeshed.obj",
    "basics/basics_example_mesh_uv.obj",
    "drosophila/Drosophila_CAAX-mCherry_mesh_remeshed.obj",
    "drosophila/Drosophila_CAAX-mCherry_mesh_uv.obj",
    "midgut/initial_uv.obj",
    *[f"midgut/meshes/mesh_{i:02d}.obj" for i in range(1, 11)],
    "obj_cases/cube.obj",
    "obj_cases/cube_mixed.obj",
    "obj_cases/cube_no_uv.obj",
    "obj_cases/cube_only_normals.obj",
    "obj_cases/cube_partial_uv.obj",
    "obj_cases/mixed_faces_example.obj",
    "obj_cases/torus.obj",
    "obj_cases/uv_sphere.obj",
]
_BTC = _shared_data_dir() / "btc"
_ALL_OBJ = sorted(
    set(_KNOWN) | {p.relative_to(_BTC).as_posix() for p in _BTC.glob("**/*.obj")} if _BTC.is_dir() else _KNOWN
)


def _write(tmp_path: Path, text: str, name: str = "m.obj") -> Path:
    p = tmp_path / name
    p.write_bytes(text.encode())
    return p


def _assert_same_mesh(a: Mesh, b: Mesh):
    for k in ("vertices", "faces", "uv", "uv_faces", "corner_normals", "normal_faces", "face_polygon"):
        x, y = getattr(a, k), getattr(b, k)
        assert (x is None) == (y is None), k
        if x is not None:
            assert x.shape == y.shape, k
            # bitwise: the round trip must be exact, not merely close
            assert np.array_equal(x, y), k
    assert np.array_equal(a.normals, b.normals)
    assert a.objects == b.objects
    assert a.name == b.name


def _assert_no_dangling(m: Mesh):
    assert m.faces.min() >= 0 and m.faces.max() < m.n_vertices
    if m.uv is not None:
        assert m.uv_faces.max() < len(m.uv) and m.uv_faces.min() >= -1
    if m.corner_normals is not None:
        assert m.normal_faces.max() < len(m.corner_normals) and m.normal_faces.min() >= -1


# -- reference data --------------------------------------------------------------------------


def test_reference_obj_list_is_complete(shared_data):
    found = sorted(p.relative_to(shared_data).as_posix() for p in shared_data.glob("**/*.obj"))
    assert len(found) >= 24
    assert set(_KNOWN) <= set(found)


@pytest.mark.parametrize("rel", _ALL_OBJ)
def test_round_trip_every_reference_obj(shared_data, tmp_path, rel):
    src = shared_data / rel
    with warnings.catch_warnings():
        # cube_partial_uv.obj has a dangling vt index and mixed corners on purpose
        warnings.simplefilter("ignore", InputWarning)
        m1 = read_obj(src)
    _assert_no_dangling(m1)
    out = write_obj(m1, tmp_path / "rt.obj")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # what we write is clean
        m2 = read_obj(out)
    _assert_same_mesh(m1, m2)
    # Polygons come back as polygons: as many face lines as the source's polygons.
    n_face_lines = sum(1 for ln in out.read_text().splitlines() if ln.startswith("f "))
    n_poly = m1.n_faces if m1.face_polygon is None else len(np.unique(m1.face_polygon))
    assert n_face_lines == n_poly


@pytest.mark.parametrize(
    "rel",
    [
        "midgut/meshes/mesh_01.obj",
        "midgut/initial_uv.obj",
        "drosophila/Drosophila_CAAX-mCherry_mesh_uv.obj",
        "basics/basics_example_mesh_remeshed.obj",  # has exponents (e-07)
        "obj_cases/torus.obj",
    ],
)
def test_triangle_files_match_libigl_exactly(shared_data, rel):
    igl = pytest.importorskip("igl")
    V, TC, N, F, FTC, FN = igl.readOBJ(str(shared_data / rel))
    m = read_obj(shared_data / rel)
    assert np.array_equal(m.vertices, V)  # same float64 bits: both parse correctly rounded
    assert np.array_equal(m.faces, F)
    if len(TC):
        assert np.array_equal(m.uv, TC) and np.array_equal(m.uv_faces, FTC)
    else:
        assert m.uv is None
    if len(N):
        assert np.array_equal(m.corner_normals, N) and np.array_equal(m.normal_faces, FN)
        # btc's per-vertex rule: mean of corner normals per face, then mean over the faces
        n = np.stack([igl.average_onto_vertices(V, F, c) for c in N[FN].mean(axis=1).T], axis=-1)
        with np.errstate(invalid="ignore"):
            n = n / np.linalg.norm(n, axis=1, keepdims=True)
        ok = np.isfinite(n).all(axis=1)  # btc has NaN at vertices no face uses
        assert ok.mean() > 0.99
        np.testing.assert_allclose(m.normals[ok], n[ok], atol=1e-12)
        assert np.allclose(np.linalg.norm(m.normals[ok], axis=1), 1.0)
    else:
        assert m.corner_normals is None and not m.has_file_normals


def test_midgut_mesh_shape_and_winding(shared_data):
    m = read_obj(shared_data / "midgut/meshes/mesh_01.obj")
    assert m.vertices.shape == (20212, 3) and m.faces.shape == (40420, 3)
    assert m.uv is None and m.face_polygon is None and m.objects == []
    np.testing.assert_array_equal(m.faces[:2], [[1098, 1100, 1099], [0, 1, 1101]])  # file order, 0-based
    np.testing.assert_array_equal(m.vertices[0], [47.29392645721436, 53.737107646179204, 78.99177505187988])


def test_reference_polygons(shared_data):
    cube = read_obj(shared_data / "obj_cases/cube.obj")
    assert cube.n_vertices == 8 and cube.n_faces == 12  # 6 quads
    np.testing.assert_array_equal(cube.face_polygon, np.repeat(np.arange(6), 2))
    # fan of "f 1/1/1 2/2/1 4/3/1 3/4/1"
    np.testing.assert_array_equal(cube.faces[:2], [[0, 1, 3], [0, 3, 2]])
    np.testing.assert_array_equal(cube.uv_faces[:2], [[0, 1, 2], [0, 2, 3]])
    np.testing.assert_array_equal(cube.normal_faces[:2], [[0, 0, 0], [0, 0, 0]])
    assert cube.objects == [("Cube", 0)] and cube.name == "Cube"
    # a flat-shaded cube: each vertex normal is the mean of its three face normals
    np.testing.assert_allclose(np.abs(cube.normals), 1 / np.sqrt(3), atol=1e-12)
    mixed = read_obj(shared_data / "obj_cases/mixed_faces_example.obj")
    assert mixed.n_faces == 2 * 5 + 2 and mixed.uv is None and mixed.corner_normals is None
    np.testing.assert_array_equal(np.bincount(mixed.face_polygon), [2, 2, 2, 2, 1, 2, 1])
    sphere = read_obj(shared_data / "obj_cases/uv_sphere.obj")
    assert sphere.n_faces == 64 + 448 * 2  # 64 triangles (the poles), 448 quads
    assert len(np.unique(sphere.face_polygon)) == 512


def test_reference_partial_uv(shared_data):
    with pytest.warns(InputWarning) as rec:
        m = read_obj(shared_data / "obj_cases/cube_partial_uv.obj")
    msgs = " ".join(str(w.message) for w in rec)
    assert "cube_partial_uv.obj, line 34" in msgs and "index 13 out of range" in msgs
    assert "line 32" in msgs and "only some corners" in msgs
    assert m.uv.shape == (7, 2) and m.n_faces == 12
    has = (m.uv_faces >= 0).all(axis=1)
    np.testing.assert_array_equal(np.flatnonzero(has), [3, 5, 9, 11])
    assert np.all(m.uv_faces[~has] == -1) and not m.has_uv
    with pytest.raises(InputError, match=r"cube_partial_uv\.obj, line 34: face: texture coordinate \(vt\) index 13"):
        read_obj(shared_data / "obj_cases/cube_partial_uv.obj", strict=True)


# -- index forms and statements --------------------------------------------------------------

_QUAD = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nvn 0 0 -1\n"


@pytest.mark.parametrize(
    "face, uv, nrm",
    [
        ("f 1 2 3 4", None, None),
        ("f 1/1 2/2 3/3 4/4", [0, 1, 2, 3], None),
        ("f 1//2 2//2 3//2 4//2", None, [1, 1, 1, 1]),
        ("f 1/1/1 2/2/1 3/3/1 4/4/1", [0, 1, 2, 3], [0, 0, 0, 0]),
        ("f -4/-4/-2 -3/-3/-2 -2/-2/-2 -1/-1/-2", [0, 1, 2, 3], [0, 0, 0, 0]),  # relative
        ("f\t1/4/1   2/3/1\t3/2/1 4/1/1  ", [3, 2, 1, 0], [0, 0, 0, 0]),  # odd whitespace
    ],
)
def test_index_forms(tmp_path, face, uv, nrm):
    m = read_obj(_write(tmp_path, _QUAD + face + "\n"))
    np.testing.assert_array_equal(m.faces, [[0, 1, 2], [0, 2, 3]])
    np.testing.assert_array_equal(m.face_polygon, [0, 0])
    if uv is None:
        assert m.uv is None or np.all(m.uv_faces == -1)
    else:
        u = np.array(uv)
        np.testing.assert_array_equal(m.uv_faces, [u[[0, 1, 2]], u[[0, 2, 3]]])
        np.testing.assert_array_equal(m.uv[m.uv_faces[0]], [m.uv[u[0]], m.uv[u[1]], m.uv[u[2]]])
    if nrm is None:
        assert m.normal_faces is None or np.all(m.normal_faces == -1)
        np.testing.assert_allclose(m.normals, [[0, 0, 1]] * 4)  # computed from the winding
    else:
        n = np.array(nrm)
        np.testing.assert_array_equal(m.normal_faces, [n[[0, 1, 2]], n[[0, 2, 3]]])
        np.testing.assert_allclose(m.normals, np.tile(m.corner_normals[n[0]], (4, 1)))


def test_mixed_forms_in_one_file(tmp_path):
    text = _QUAD + "v 0 0 1\nf 1 2 3\nf 1/1 3/3 4/4\nf 1//1 4//1 5//1\nf 2/2/2 3/3/2 5/1/2\n"
    m = read_obj(_write(tmp_path, text))
    np.testing.assert_array_equal(m.faces, [[0, 1, 2], [0, 2, 3], [0, 3, 4], [1, 2, 4]])
    np.testing.assert_array_equal(m.uv_faces, [[-1] * 3, [0, 2, 3], [-1] * 3, [1, 2, 0]])
    np.testing.assert_array_equal(m.normal_faces, [[-1] * 3, [-1] * 3, [0, 0, 0], [1, 1, 1]])
    assert m.face_polygon is None  # all triangles


def test_fan_triangulation_of_ngon_keeps_winding(tmp_path):
    k = 7
    ang = 2 * np.pi * np.arange(k) / k
    text = "".join(f"v {float(np.cos(a))!r} {float(np.sin(a))!r} 0\n" for a in ang)
    text += "f " + " ".join(str(i + 1) for i in range(k)) + "\nf 3 2 1\n"
    m = read_obj(_write(tmp_path, text))
    assert m.n_faces == (k - 2) + 1
    np.testing.assert_array_equal(m.faces[: k - 2], [[0, i, i + 1] for i in range(1, k - 1)])
    np.testing.assert_array_equal(m.face_polygon, [0] * (k - 2) + [1])
    from napari_tissue_cartography.mesh import face_normals

    fn = face_normals(m.vertices, m.faces)
    np.testing.assert_allclose(fn[: k - 2, 2], 1.0)  # counter-clockwise: +z
    np.testing.assert_allclose(fn[-1, 2], -1.0)  # the file's clockwise triangle stays clockwise


def test_statements_tolerated_and_objects(tmp_path):
    text = """# header comment
mtllib scene.mtl
o first  
v 0 0 0 # trailing comment
v 1 0 0 1.0
v 1 1 0 0.5 0.5 0.5
   v 0 1 0
vp 0.5 0.5
usemtl skin
s 1
f 1 2 3 4
l 1 2 3
p 1
o second
s off
v 0 0 1\r
v 1 0 1
v 1 1 1
f 5 6 7
f 7 \\
 6 5
"""
    m = read_obj(_write(tmp_path, text))
    np.testing.assert_array_equal(m.vertices[1], [1, 0, 0])  # w dropped
    np.testing.assert_array_equal(m.vertices[2], [1, 1, 0])  # colour dropped
    np.testing.assert_array_equal(m.faces, [[0, 1, 2], [0, 2, 3], [4, 5, 6], [6, 5, 4]])
    np.testing.assert_array_equal(m.face_polygon, [0, 0, 1, 2])
    assert m.objects == [("first", 0), ("second", 2)] and m.name == "first"


def test_groups_used_when_no_objects(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\ng a\nf 1 2 3\ng b\nf 1 2 4\nf 2 3 4\n"
    assert read_obj(_write(tmp_path, text)).objects == [("a", 0), ("b", 1)]
    text = "o obj\n" + text
    assert read_obj(_write(tmp_path, text)).objects == [("obj", 0)]


def test_forward_references_and_vt_defaults(tmp_path):
    text = "f 1/1 2/2 3/3\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.25\nvt 1 0 0\nvt 0 1\n"
    m = read_obj(_write(tmp_path, text))
    np.testing.assert_array_equal(m.faces, [[0, 1, 2]])
    np.testing.assert_array_equal(m.uv, [[0.25, 0], [1, 0], [0, 1]])  # missing v is 0, w dropped


def test_relative_indices_count_back_from_their_line(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 0 0 1\nf -4 -3 -1\nf -1 -2 -3\n"
    m = read_obj(_write(tmp_path, text))
    np.testing.assert_array_equal(m.faces, [[0, 1, 2], [0, 1, 3], [3, 2, 1]])


def test_dangling_normal_dropped_with_warning(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nvn 0 0 1\nf 1//1 2//1 3//1\nf 1//9 2//9 4//9\n"
    with pytest.warns(InputWarning, match=r"m\.obj, line 7: face: normal \(vn\) index 9 out of range"):
        m = read_obj(_write(tmp_path, text))
    np.testing.assert_array_equal(m.normal_faces, [[0, 0, 0], [-1, -1, -1]])
    # vertex 3 has no file normal: it gets its face's geometric normal (-y for face 1 2 4)
    np.testing.assert_allclose(m.normals[3], [0, -1, 0])
    np.testing.assert_allclose(m.normals[2], [0, 0, 1])


def test_reader_warnings_point_at_the_caller(tmp_path):
    """Recoverable-problem warnings are attributed to the line that called read_obj (where
    a user can filter them), whichever helper of the reader found the problem."""
    texts = [
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//9 2//9 3//9\n",  # dangling vn index
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2 3\n",  # vt on some corners only
    ]
    for text in texts:
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            read_obj(_write(tmp_path, text))
        assert rec and all(r.filename == __file__ for r in rec), [(r.filename, r.lineno) for r in rec]


# -- exact number parsing --------------------------------------------------------------------


def test_long_double_float_parsing_is_exact():
    """The long-double fast path gives float()'s result bit for bit, ties and subnormals included."""
    from decimal import Decimal, getcontext

    if not objmod._LD80:
        pytest.skip("no x87 long double here: the reader parses with strtod directly")
    getcontext().prec = 60
    rng = np.random.default_rng(7)
    xs = np.r_[rng.uniform(-1000, 1000, 4000), rng.uniform(0, 1, 4000) * 10.0 ** rng.integers(-300, 300, 4000)]
    toks = [repr(float(x)) for x in xs]
    for x in xs[:1500].tolist():
        mid = (Decimal(x) + Decimal(float(np.nextafter(x, np.inf)))) / 2
        toks += [str(mid), f"{mid:.25e}", str(mid + Decimal(x) * Decimal("1e-25"))]  # ties, near-ties
    toks += ["0.0", "-0.0", "1e-320", "5e-324", "2.4703282292062327e-324", "1.7976931348623157e308",
             "2.2250738585072011e-308", "123456789.123456789012345"]  # fmt: skip
    blob = " ".join(toks).encode()
    sep = np.flatnonzero(np.frombuffer(blob, np.uint8) <= 32)
    got = objmod._ld_to_f64(np.fromstring(blob, dtype=np.longdouble, sep=" "), blob, sep)
    want = np.array([float(t) for t in toks])
    assert np.array_equal(got.view(np.int64), want.view(np.int64))


def test_numbers_with_exponents_and_plain_integers(tmp_path):
    text = "v 1e-3 -2.5E+2 7\nv +1 0 0\nv 0 1 0\nf 1 2 3\n"
    m = read_obj(_write(tmp_path, text))
    np.testing.assert_array_equal(m.vertices[0], [1e-3, -250.0, 7.0])
    np.testing.assert_array_equal(m.vertices[1], [1, 0, 0])


# -- writer ----------------------------------------------------------------------------------


def _tetra(**kw) -> Mesh:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float) + 0.1
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return Mesh(v, f, **kw)


def test_write_refuses_to_overwrite(tmp_path):
    p = tmp_path / "t.obj"
    p.write_text("keep me")
    with pytest.raises(OutputExistsError, match=r"t\.obj: file exists; pass overwrite=True") as ei:
        write_obj(_tetra(), p)
    assert isinstance(ei.value, FileExistsError) and isinstance(ei.value, InputError)
    assert ei.value.filename == str(p)
    assert p.read_text() == "keep me"
    write_obj(_tetra(), p, overwrite=True)
    assert read_obj(p).n_faces == 4
    assert sorted(os.listdir(tmp_path)) == ["t.obj"]  # no temporary left behind


def test_write_is_atomic_when_interrupted(tmp_path, monkeypatch):
    p = tmp_path / "t.obj"
    write_obj(_tetra(), p)
    before = p.read_bytes()

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(filesmod.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        write_obj(_tetra(name="other"), p, overwrite=True)
    assert p.read_bytes() == before  # the old file is untouched
    assert sorted(os.listdir(tmp_path)) == ["t.obj"]


def test_written_file_permissions_follow_umask(tmp_path):
    p = write_obj(_tetra(), tmp_path / "t.obj")
    mode = stat.S_IMODE(p.stat().st_mode)
    um = os.umask(0)
    os.umask(um)
    assert mode == 0o666 & ~um


def test_write_bad_targets(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        write_obj(_tetra(), tmp_path / "no_dir" / "t.obj")
    with pytest.raises(InputError, match="is a directory"):
        write_obj(_tetra(), tmp_path)
    with pytest.raises(InputError, match="expected a napari_tissue_cartography Mesh"):
        write_obj((np.zeros((3, 3)), np.array([[0, 1, 2]])), tmp_path / "x.obj")


def test_write_normals_rules(tmp_path):
    # computed normals are not written
    write_obj(_tetra(), tmp_path / "a.obj")
    assert "vn " not in (tmp_path / "a.obj").read_text()
    # explicit per-vertex normals are written one per vertex, indexed like the vertices
    n = np.array([[-1, -1, -1], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    write_obj(_tetra(normals=n), tmp_path / "b.obj")
    m = read_obj(tmp_path / "b.obj")
    np.testing.assert_allclose(m.corner_normals, n / np.linalg.norm(n, axis=1, keepdims=True))
    np.testing.assert_array_equal(m.normal_faces, m.faces)
    text = (tmp_path / "b.obj").read_text()
    assert "f 1//1 3//3 2//2" in text


def test_write_name_objects_and_uv(tmp_path):
    uv = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], float)
    m = _tetra(uv=uv, name="tet")
    p = write_obj(m, tmp_path / "t.obj")
    text = p.read_text()
    assert "\no tet\n" in text and "f 1/1 3/3 2/2" in text
    r = read_obj(p)
    assert r.objects == [("tet", 0)] and r.name == "tet"
    np.testing.assert_array_equal(r.uv, uv)
    np.testing.assert_array_equal(r.uv_faces, m.faces)


def test_stale_face_polygon_never_merges_wrong_triangles(tmp_path):
    text = _QUAD + "f 1 2 3 4\n"
    m = read_obj(_write(tmp_path, text))
    flipped = Mesh(m.vertices, m.faces[:, [0, 2, 1]], face_polygon=m.face_polygon)
    r = read_obj(write_obj(flipped, tmp_path / "f.obj"))
    np.testing.assert_array_equal(r.faces, flipped.faces)  # written as two triangles
    assert r.face_polygon is None


def test_write_lossless_for_awkward_floats(tmp_path):
    rng = np.random.default_rng(3)
    v = rng.normal(size=(50, 3)) * 10.0 ** rng.integers(-8, 8, size=(50, 1))
    v[0] = [0.1, 1 / 3, -0.0]
    v[1] = [1e-300, 5e-324, 1.7976931348623157e308]
    f = np.array([[i, i + 1, i + 2] for i in range(48)])
    m = Mesh(v, f, uv=rng.random((50, 2)), uv_faces=f)
    r = read_obj(write_obj(m, tmp_path / "a.obj"))
    assert np.array_equal(r.vertices.view(np.int64), v.view(np.int64))
    assert np.array_equal(r.uv, m.uv)


def test_mesh_with_partial_uv_round_trips(tmp_path):
    uv = np.array([[0, 0], [1, 0], [0, 1]], float)
    uf = np.array([[0, 1, 2], [-1, -1, -1], [0, 2, 1], [-1, -1, -1]])
    m = _tetra(uv=uv, uv_faces=uf)
    r = read_obj(write_obj(m, tmp_path / "p.obj"))
    np.testing.assert_array_equal(r.uv_faces, uf)
    assert not r.has_uv


def test_write_table_is_atomic_and_refuses_overwrite(tmp_path):
    from napari_tissue_cartography.io import write_table

    p = write_table({"label": [1, 2], "area_um2": [3.5, 4.0]}, tmp_path / "t.csv")
    assert p.read_text().splitlines() == ["label,area_um2", "1,3.5", "2,4.0"]
    with pytest.raises(OutputExistsError):
        write_table({"label": [9]}, p)
    assert p.read_text().startswith("label,area_um2")
    write_table({"label": [9]}, p, overwrite=True)
    assert p.read_text().splitlines() == ["label", "9"]
    assert sorted(os.listdir(tmp_path)) == ["t.csv"]
