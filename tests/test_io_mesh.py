"""read_mesh: PLY / STL / OFF / OBJ against files libigl and trimesh write, UV kept, STL welding."""

from __future__ import annotations

import struct

import igl
import numpy as np
import pytest
import trimesh

import napari_tissue_cartography as ntc
from napari_tissue_cartography import InputError, read_mesh


@pytest.fixture(scope="module")
def ellipsoid():
    """An icosphere (2 subdivisions: 162 vertices, 320 faces) stretched to semi-axes
    (30, 20, 10) µm about (40, 50, 60), outward (CCW) winding, with a per-vertex UV."""
    s = trimesh.creation.icosphere(2)
    v = np.asarray(s.vertices) * (30.0, 20.0, 10.0) + (40.0, 50.0, 60.0)
    f = np.asarray(s.faces, dtype=np.int64)
    d = np.asarray(s.vertices)
    uv = np.column_stack([(np.arctan2(d[:, 1], d[:, 2]) + np.pi) / (2 * np.pi), (d[:, 0] + 1) / 2])
    assert v.shape == (162, 3) and f.shape == (320, 3)
    return v, f, uv


def _face_normals(v, f):
    return np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_ply_from_libigl_exact_with_uv_and_normals(tmp_path, ellipsoid, encoding):
    v, f, uv = ellipsoid
    n = (v - (40, 50, 60)) / np.linalg.norm(v - (40, 50, 60), axis=1)[:, None]
    p = tmp_path / f"e_{encoding}.ply"
    enc = igl.pyigl_core.FileEncoding.Binary if encoding == "binary" else igl.pyigl_core.FileEncoding.Ascii
    igl.writePLY(str(p), v, f, N=n, UV=uv, encoding=enc)
    m = read_mesh(p)
    assert m.n_vertices == 162 and m.n_faces == 320 and m.name == p.stem
    if encoding == "ascii":  # igl's ascii has 6 digits: the oracle is the file's text (numpy's parse)
        body = p.read_text().split("end_header\n", 1)[1].splitlines()
        table = np.loadtxt(body[:162])
        v, n, uv = table[:, :3], table[:, 3:6], table[:, 6:8]
        assert np.abs(v - ellipsoid[0]).max() < 1e-4
    assert np.array_equal(m.vertices, v) and np.array_equal(m.faces, f)
    assert m.has_uv and np.array_equal(m.uv, uv) and np.array_equal(m.uv_faces, f)
    assert m.has_file_normals and np.abs(m.normals - n / np.linalg.norm(n, axis=1)[:, None]).max() < 1e-12
    assert m.face_polygon is None


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_ply_from_trimesh_keeps_order_and_st_uv(tmp_path, ellipsoid, encoding):
    v, f, uv = ellipsoid
    tm = trimesh.Trimesh(v, f, process=False, visual=trimesh.visual.TextureVisuals(uv=uv))
    p = tmp_path / "t.ply"
    tm.export(p, encoding=encoding)
    assert b"property double s" in p.read_bytes()[:400]  # trimesh names the UV s, t
    m = read_mesh(p)
    # trimesh stores the positions as float32: exactly those values, in file order
    assert np.array_equal(m.vertices, v.astype(np.float32).astype(np.float64)) if encoding == "binary" else \
        np.abs(m.vertices - v).max() < 1e-5
    assert np.array_equal(m.faces, f) and np.abs(m.uv - uv).max() < 1e-7


def _ply_header(fmt, nv, vprops, nf, fprops):
    h = ["ply", f"format {fmt} 1.0", "comment made by the test", f"element vertex {nv}"]
    h += [f"property {t} {n}" for t, n in vprops]
    h += [f"element face {nf}"] + [f"property {t}" for t in fprops] + ["end_header"]
    return ("\n".join(h) + "\n").encode()


def test_ply_big_endian_mixed_polygons_texture_uv(tmp_path):
    # a unit square split into a quad and two triangles, plus an 'edge' element to skip
    v = np.array([[0, 0, 0], [0, 1, 0], [0, 1, 1], [0, 0, 1], [0, 2, 0], [0, 2, 1]], float)
    uv = v[:, 1:] / 2
    faces = [[0, 1, 2, 3], [1, 4, 5], [1, 5, 2]]
    hdr = _ply_header("binary_big_endian", 6, [("double", "x"), ("double", "y"), ("double", "z"),
                                                ("float", "texture_u"), ("float", "texture_v")],
                      3, ["list uchar uint vertex_indices", "uchar flag"])
    hdr = hdr.replace(b"end_header", b"element edge 1\nproperty int a\nproperty int b\nend_header")
    body = b"".join(struct.pack(">dddff", *row, *t) for row, t in zip(v, uv))
    body += b"".join(struct.pack(">B", len(fc)) + struct.pack(f">{len(fc)}I", *fc) + b"\x07" for fc in faces)
    body += struct.pack(">ii", 0, 1)
    (tmp_path / "mixed.ply").write_bytes(hdr + body)
    m = read_mesh(tmp_path / "mixed.ply")
    assert np.array_equal(m.vertices, v)
    assert m.faces.tolist() == [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]]
    assert m.face_polygon.tolist() == [0, 0, 1, 2]
    assert np.array_equal(m.uv, uv.astype(np.float32)) and np.array_equal(m.uv_faces, m.faces)


def test_ply_ascii_per_corner_texcoord(tmp_path):
    # MeshLab's wedge UVs: one (u, v) per face corner, so a seam needs no split vertices
    hdr = _ply_header("ascii", 4, [("float", "x"), ("float", "y"), ("float", "z")], 2,
                      ["list uchar int vertex_indices", "list uchar float texcoord"])
    body = b"0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2 6 0 0 1 0 1 1\n3 0 2 3 6 0.5 0.5 0.9 0.9 0.5 0.9\n"
    (tmp_path / "w.ply").write_bytes(hdr + body)
    m = read_mesh(tmp_path / "w.ply")
    assert m.n_faces == 2 and m.uv.shape == (6, 2) and m.uv_faces.tolist() == [[0, 1, 2], [3, 4, 5]]
    assert m.uv[m.uv_faces[1, 1]].tolist() == [0.9, 0.9]


@pytest.mark.parametrize("writer", ["igl_binary", "igl_ascii", "trimesh_binary", "trimesh_ascii"])
def test_stl_welds_exactly_to_the_original_mesh(tmp_path, ellipsoid, writer):
    v, f, _ = ellipsoid
    p = tmp_path / f"{writer}.stl"
    if writer.startswith("igl"):
        igl.writeSTL(str(p), v, f, writer == "igl_binary")
    else:
        trimesh.Trimesh(v, f, process=False).export(p, file_type="stl" if writer.endswith("binary") else "stl_ascii")
    m = read_mesh(p)
    # 320 facets = 960 corners in the file; welded: the 162 vertices of the icosphere
    assert m.n_faces == 320 and m.n_vertices == 162
    # the same triangles, corner for corner (winding kept), to the file's precision
    tol = 1e-5 * 60 if "ascii" in writer and writer.startswith("igl") else 1e-5
    assert np.abs(m.vertices[m.faces] - v[f]).max() < tol
    assert np.all(np.einsum("ij,ij->i", _face_normals(m.vertices, m.faces), _face_normals(v, f)) > 0)
    # first-appearance order: vertex k is first used by a corner before vertex k + 1
    first = np.array([np.argmax(m.faces.reshape(-1) == k) for k in range(m.n_vertices)])
    assert np.all(np.diff(first) > 0)


def test_stl_weld_is_exact_not_tolerant(tmp_path):
    # two triangles sharing an edge, one shared corner 1 ulp off in the second: 5 vertices, not 4
    a = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    b = np.array([[1, 0, 0], [1, 1, 0], [0, np.nextafter(np.float32(1), np.float32(2)), 0]], np.float32)
    data = b"\0" * 80 + struct.pack("<I", 2)
    for tri in (a, b):
        data += struct.pack("<3f", 0, 0, 1) + tri.astype("<f4").tobytes() + b"\0\0"
    (tmp_path / "two.stl").write_bytes(data)
    m = read_mesh(tmp_path / "two.stl")
    assert m.n_vertices == 5 and m.faces.tolist() == [[0, 1, 2], [1, 3, 4]]
    # -0.0 and 0.0 are the same position: welded
    b[0] = [-0.0, 0, 0]
    b[2] = [0, 1, -0.0]
    data = b"\0" * 80 + struct.pack("<I", 2)
    for tri in (a, b):
        data += struct.pack("<3f", 0, 0, 1) + tri.astype("<f4").tobytes() + b"\0\0"
    (tmp_path / "zero.stl").write_bytes(data)
    assert read_mesh(tmp_path / "zero.stl").n_vertices == 4


def test_stl_ascii_header_solid_but_binary(tmp_path, ellipsoid):
    # binary STLs whose 80-byte header begins with 'solid' are common (SolidWorks): sized as binary
    v, f, _ = ellipsoid
    p = tmp_path / "b.stl"
    igl.writeSTL(str(p), v, f, True)
    data = bytearray(p.read_bytes())
    data[:80] = b"solid exported by a CAD tool".ljust(80, b" ")
    p.write_bytes(bytes(data))
    assert read_mesh(p).n_vertices == 162


def test_off_from_libigl_and_trimesh(tmp_path, ellipsoid):
    v, f, _ = ellipsoid
    igl.writeOFF(str(tmp_path / "i.off"), v, f)
    m = read_mesh(tmp_path / "i.off")
    assert np.array_equal(m.faces, f) and np.abs(m.vertices - v).max() < 1e-12
    trimesh.Trimesh(v, f, process=False).export(tmp_path / "t.off")
    m = read_mesh(tmp_path / "t.off")
    assert np.array_equal(m.faces, f) and np.abs(m.vertices - v).max() < 1e-6


def test_off_stoff_uv_quads_comments_colours(tmp_path):
    text = ("# a comment\nSTCOFF\n4 1 0\n0 0 0  255 0 0 255  0.0 0.0\n0 1 0  0 255 0 255  1 0 # c\n"
            "\n0 1 1 0 0 255 255 1 1\n0 0 1 9 9 9 255 0 1\n4 0 1 2 3 200 200 200\n")
    (tmp_path / "q.off").write_text(text)
    m = read_mesh(tmp_path / "q.off")
    assert m.faces.tolist() == [[0, 1, 2], [0, 2, 3]] and m.face_polygon.tolist() == [0, 0]
    assert m.uv.tolist() == [[0, 0], [1, 0], [1, 1], [0, 1]] and m.has_uv
    # counts on the keyword line
    (tmp_path / "one.off").write_text("OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    assert read_mesh(tmp_path / "one.off").n_faces == 1


def test_obj_goes_through_read_obj(tmp_path):
    mesh = ntc.datasets.ellipsoid_mesh((20, 20, 20), (10, 8, 6), 8, 16)
    ntc.write_obj(mesh, tmp_path / "e.OBJ")
    a, b = read_mesh(tmp_path / "e.OBJ"), ntc.read_obj(tmp_path / "e.OBJ")
    for k in ("vertices", "faces", "uv", "uv_faces"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k


def test_huge_binary_header_refused_by_file_size(tmp_path):
    import resource
    import time

    hdr = _ply_header("binary_little_endian", 3, [("float", "x"), ("float", "y"), ("float", "z")],
                      10**12, ["list uchar int vertex_indices"])
    (tmp_path / "h.ply").write_bytes(hdr + np.zeros(9, "<f4").tobytes() + b"\x03" + np.zeros(3, "<i4").tobytes())
    r0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    with pytest.raises(InputError, match=r"h\.ply: truncated PLY: the header declares 1000000000000 face"):
        read_mesh(tmp_path / "h.ply")
    assert time.perf_counter() - t0 < 1.0
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - r0 < 50_000  # kB: nothing allocated
    data = b"\0" * 80 + struct.pack("<I", 2**32 - 1) + b"\0" * 50
    (tmp_path / "h.stl").write_bytes(data)
    with pytest.raises(InputError, match=r"h\.stl: truncated binary STL: the header declares 4294967295"):
        read_mesh(tmp_path / "h.stl")
