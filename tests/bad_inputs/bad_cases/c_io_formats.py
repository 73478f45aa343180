"""IO, the formats users bring: read_mesh (PLY / STL / OFF), export_for_ilastik, PNG textures."""

from __future__ import annotations

import struct

import numpy as np

from _harness import case, unchanged

from ._common import InputError, InputFileNotFoundError, OutputExistsError, ntc

_PLY_HEAD = ("ply\nformat {fmt} 1.0\nelement vertex {nv}\nproperty float x\nproperty float y\nproperty float z\n"
             "element face {nf}\nproperty list uchar int vertex_indices\nend_header\n")
_TRI_ASCII = "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"


def _ply(tmp, name, body, fmt="ascii", nv=3, nf=1):
    p = tmp / name
    data = _PLY_HEAD.format(fmt=fmt, nv=nv, nf=nf).encode() + (body.encode() if isinstance(body, str) else body)
    p.write_bytes(data)
    return p


@case("io", raises=(InputFileNotFoundError, r"missing\.ply"))
def read_mesh_missing(tmp):
    ntc.read_mesh(tmp / "missing.ply")


@case("io", raises=(InputError, r"m\.xyz: unknown mesh format '\.xyz'; expected one of \.obj, \.ply, \.stl, \.off"))
def read_mesh_wrong_extension(tmp):
    (tmp / "m.xyz").write_text("0 0 0\n")
    ntc.read_mesh(tmp / "m.xyz")


@case("io", raises=(InputError, r"m\.ply: empty file, expected a PLY mesh"))
def read_mesh_empty_ply(tmp):
    (tmp / "m.ply").write_bytes(b"")
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.ply: not a PLY file"))
def read_mesh_ply_is_an_obj(tmp):
    (tmp / "m.ply").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.ply: PLY header line 3 .*expected 'element NAME COUNT'"))
def read_mesh_ply_garbled_header(tmp):
    (tmp / "m.ply").write_text("ply\nformat ascii 1.0\nelement vertex three\nend_header\n")
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.ply: truncated PLY: the header declares 1 face records"))
def read_mesh_ply_ascii_truncated(tmp):
    _ply(tmp, "m.ply", "0 0 0\n1 0 0\n0 1 0\n")
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.ply: truncated PLY: the header declares 3 vertex records"))
def read_mesh_ply_binary_truncated(tmp):
    _ply(tmp, "m.ply", np.zeros(5, "<f4").tobytes(), fmt="binary_little_endian")
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.ply: truncated PLY: the header declares 1000000000000 face records"))
def read_mesh_ply_header_claims_1e12_faces(tmp):
    # refused by the file's size before anything of that size is allocated (RLIMIT_AS guards)
    body = np.zeros(9, "<f4").tobytes() + b"\x03" + np.zeros(3, "<i4").tobytes()
    _ply(tmp, "m.ply", body, fmt="binary_little_endian", nf=10**12)
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.ply: vertex 1 has a non-finite coordinate \(NaN or inf\)"))
def read_mesh_ply_nan_vertex(tmp):
    _ply(tmp, "m.ply", "0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n")
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.ply: face 0 uses vertex index 7, out of range \(the file has 3 vertices\)"))
def read_mesh_ply_face_out_of_range(tmp):
    _ply(tmp, "m.ply", "0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n")
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.ply: face 0 uses vertex index -1"))
def read_mesh_ply_face_negative(tmp):
    _ply(tmp, "m.ply", "0 0 0\n1 0 0\n0 1 0\n3 0 1 -1\n")
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.ply: no faces \(3 vertices\); expected a surface mesh, not a point cloud"))
def read_mesh_ply_point_cloud(tmp):
    _ply(tmp, "m.ply", "0 0 0\n1 0 0\n0 1 0\n", nf=0)
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.ply: PLY data line 2 after the header: 'abc' is not a number"))
def read_mesh_ply_ascii_garbage_number(tmp):
    _ply(tmp, "m.ply", "0 0 0\n1 abc 0\n0 1 0\n3 0 1 2\n")
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.ply: face 0 has 2 corner\(s\), expected at least 3"))
def read_mesh_ply_face_two_corners(tmp):
    _ply(tmp, "m.ply", "0 0 0\n1 0 0\n0 1 0\n2 0 1\n")
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.stl: truncated binary STL: the header declares 2 triangles \(184 bytes\), the file has 134"))
def read_mesh_stl_binary_truncated(tmp):
    (tmp / "m.stl").write_bytes(b"\0" * 80 + struct.pack("<I", 2) + b"\0" * 50)
    ntc.read_mesh(tmp / "m.stl")


@case("io", raises=(InputError, r"m\.stl: truncated binary STL: the header declares 4294967295 triangles"))
def read_mesh_stl_header_claims_4e9_triangles(tmp):
    (tmp / "m.stl").write_bytes(b"\0" * 80 + struct.pack("<I", 2**32 - 1) + b"\0" * 50)
    ntc.read_mesh(tmp / "m.stl")


@case("io", raises=(InputError, r"m\.stl: no faces \(binary STL with 0 triangles\)"))
def read_mesh_stl_zero_triangles(tmp):
    (tmp / "m.stl").write_bytes(b"\0" * 80 + struct.pack("<I", 0))
    ntc.read_mesh(tmp / "m.stl")


@case("io", raises=(InputError, r"m\.stl: truncated ascii STL: no 'endsolid'"))
def read_mesh_stl_ascii_truncated(tmp):
    (tmp / "m.stl").write_text("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n")
    ntc.read_mesh(tmp / "m.stl")


@case("io", raises=(InputError, r"m\.stl: garbled ascii STL: 1 'facet', 1 'endfacet' and 2 'vertex'"))
def read_mesh_stl_ascii_two_vertices(tmp):
    (tmp / "m.stl").write_text("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                               "endloop\nendfacet\nendsolid x\n")
    ntc.read_mesh(tmp / "m.stl")


@case("io", raises=(InputError, r"m\.stl: corner 1 has a non-finite coordinate"))
def read_mesh_stl_nan_corner(tmp):
    tri = np.array([[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]], "<f4")
    (tmp / "m.stl").write_bytes(b"\0" * 80 + struct.pack("<I", 1) + np.zeros(3, "<f4").tobytes() + tri.tobytes() + b"\0\0")
    ntc.read_mesh(tmp / "m.stl")


@case("io", raises=(InputError, r"m\.off: not an OFF file: first word 'PLY', expected 'OFF'"))
def read_mesh_off_wrong_keyword(tmp):
    (tmp / "m.off").write_text("PLY\n3 1 0\n")
    ntc.read_mesh(tmp / "m.off")


@case("io", raises=(InputError, r"m\.off: truncated OFF: the header declares 3 vertices and 1 faces, the file has 3 data lines"))
def read_mesh_off_truncated(tmp):
    (tmp / "m.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n")
    ntc.read_mesh(tmp / "m.off")


@case("io", raises=(InputError, r"m\.off: truncated OFF: the header declares 1000000000000 vertices"))
def read_mesh_off_header_claims_1e12_vertices(tmp):
    (tmp / "m.off").write_text("OFF\n1000000000000 1 0\n0 0 0\n")
    ntc.read_mesh(tmp / "m.off")


@case("io", raises=(InputError, r"m\.off: face 0 uses vertex index 3, out of range"))
def read_mesh_off_face_out_of_range(tmp):
    (tmp / "m.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n")
    ntc.read_mesh(tmp / "m.off")


@case("io", raises=(InputError, r"m\.off: OFF face 0 declares 4 corners and lists 3"))
def read_mesh_off_face_short(tmp):
    (tmp / "m.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n")
    ntc.read_mesh(tmp / "m.off")


@case("io", raises=(InputError, r"m\.off: vertex 2 has a non-finite coordinate"))
def read_mesh_off_inf_vertex(tmp):
    (tmp / "m.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 inf 0\n3 0 1 2\n")
    ntc.read_mesh(tmp / "m.off")


@case("io", ok=True)
def read_mesh_off_tri(tmp):
    (tmp / "m.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    m = ntc.read_mesh(tmp / "m.off")
    assert m.n_vertices == 3 and m.faces.tolist() == [[0, 1, 2]] and m.name == "m"


# -- export_for_ilastik ---------------------------------------------------------------------------

def _vol():
    return ntc.Volume(np.arange(4 * 5 * 6, dtype=np.float32).reshape(4, 5, 6), (2.0, 1.0, 1.0))


@case("io", raises=(InputError, r"path: v\.tif: expected an \.h5 or \.hdf5 file name"))
def export_for_ilastik_wrong_suffix(tmp):
    ntc.export_for_ilastik(_vol(), tmp / "v.tif")


@case("io", raises=(InputError, r"nowhere.*does not exist"))
def export_for_ilastik_missing_folder(tmp):
    ntc.export_for_ilastik(_vol(), tmp / "nowhere" / "v.h5")


@case("io", raises=(OutputExistsError, r"v\.h5: file exists; pass overwrite=True"))
def export_for_ilastik_exists(tmp):
    (tmp / "v.h5").write_bytes(b"keep me")
    try:
        ntc.export_for_ilastik(_vol(), tmp / "v.h5")
    finally:
        assert (tmp / "v.h5").read_bytes() == b"keep me"


@case("io", raises=(InputError, r"downsample: expected an integer >= 1, three integers or 'isotropic', got 'iso'"))
def export_for_ilastik_downsample_text(tmp):
    ntc.export_for_ilastik(_vol(), tmp / "v.h5", downsample="iso")


@case("io", raises=(InputError, r"downsample"))
def export_for_ilastik_downsample_zero(tmp):
    ntc.export_for_ilastik(_vol(), tmp / "v.h5", downsample=0)


@case("io", raises=(InputError, r"downsample"))
def export_for_ilastik_downsample_fraction(tmp):
    ntc.export_for_ilastik(_vol(), tmp / "v.h5", downsample=(1, 1.5, 2))


@case("io", raises=(InputError, r"voxel_size: only with downsample='isotropic'"))
def export_for_ilastik_voxel_size_without_isotropic(tmp):
    ntc.export_for_ilastik(_vol(), tmp / "v.h5", voxel_size=2.0)


@case("io", raises=(InputError, r"voxel_size"))
def export_for_ilastik_voxel_size_negative(tmp):
    ntc.export_for_ilastik(_vol(), tmp / "v.h5", downsample="isotropic", voxel_size=-1)


@case("io", raises=(InputError, r"normalize: percentiles must satisfy 0 <= lo < hi <= 100, got \(90.0, 10.0\)"))
def export_for_ilastik_normalize_reversed(tmp):
    ntc.export_for_ilastik(_vol(), tmp / "v.h5", normalize=(90, 10))


@case("io", raises=(InputError, r"dtype: 'uint8' needs normalize="))
def export_for_ilastik_dtype_without_normalize(tmp):
    ntc.export_for_ilastik(_vol(), tmp / "v.h5", dtype="uint8")


@case("io", raises=(InputError, r"dtype: expected one of float32, uint8, uint16, got 'int64'"))
def export_for_ilastik_dtype_unknown(tmp):
    ntc.export_for_ilastik(_vol(), tmp / "v.h5", normalize=True, dtype="int64")


@case("io", raises=(InputError, r"volume: channel 0 has NaN or inf values"))
def export_for_ilastik_nan(tmp):
    a = np.zeros((4, 5, 6), np.float32)
    a[1, 2, 3] = np.nan
    try:
        ntc.export_for_ilastik(a, tmp / "v.h5")
    finally:
        assert not list(tmp.iterdir())  # nothing written


@case("io", raises=(InputError, r"volume: frame 1 has shape"))
def export_for_ilastik_frames_differ(tmp):
    ntc.export_for_ilastik([np.zeros((4, 5, 6)), np.zeros((4, 5, 7))], tmp / "v.h5")


@case("io", raises=(InputError, r"volume: the exported volume would need about"))
def export_for_ilastik_too_large(tmp):
    # a lazy (dask) volume of 10^15 voxels: refused before anything is computed
    import dask.array as da

    ntc.export_for_ilastik(da.zeros((100000, 100000, 100000), chunks=20000, dtype=np.uint8), tmp / "v.h5")


@case("io", raises=(InputError, r"method: expected 'mean'"))
def export_for_ilastik_method_unknown(tmp):
    ntc.export_for_ilastik(_vol(), tmp / "v.h5", method="cubic")


# -- PNG textures (write_projection(..., png=True)) ------------------------------------------------

@case("writers", raises=(InputError, r"png_bits: expected 8 or 16, got 32"))
def write_projection_png_bits(tmp):
    from ._common import projection

    ntc.write_projection(projection(8), tmp / "p.tif", png=True, png_bits=32)


@case("writers", raises=(InputError, r"png_limits: expected vmin < vmax, got \(1.0, 1.0\)"))
def write_projection_png_limits_equal(tmp):
    from ._common import projection

    ntc.write_projection(projection(8), tmp / "p.tif", png=True, png_limits=(1, 1))


@case("writers", raises=(InputError, r"png_limits"))
def write_projection_png_limits_nan(tmp):
    from ._common import projection

    ntc.write_projection(projection(8), tmp / "p.tif", png=True, png_limits=(np.nan, 1))


@case("writers", raises=(OutputExistsError, r"p_channel_0\.png: file exists"))
def write_projection_png_exists(tmp):
    from ._common import projection

    (tmp / "p_channel_0.png").write_bytes(b"mine")
    try:
        ntc.write_projection(projection(8), tmp / "p.tif", png=True)
    finally:
        assert sorted(q.name for q in tmp.iterdir()) == ["p_channel_0.png"]


@case("io", raises=(InputError, r"m\.stl: not an STL file: text starting 'ply', expected 'solid'"))
def read_mesh_stl_is_a_ply(tmp):
    _ply(tmp, "m.stl", _TRI_ASCII)
    ntc.read_mesh(tmp / "m.stl")


# -- found in review (wip-rev-api): PLY list counts and index values past what numpy takes ----------

@case("io", raises=(InputError, r"m\.ply: PLY face 0: list length inf is not a count"))
def read_mesh_ply_ascii_list_count_inf(tmp):
    _ply(tmp, "m.ply", "0 0 0\n1 0 0\n0 1 0\ninf 0 1 2\n")
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.ply: truncated PLY: .*record 0: a list of 4294967295"))
def read_mesh_ply_binary_list_count_4e9(tmp):
    head = _PLY_HEAD.replace("list uchar int", "list uint int")
    body = np.zeros(9, "<f4").tobytes() + struct.pack("<I", 0xFFFFFFFF) + np.zeros(3, "<i4").tobytes()
    (tmp / "m.ply").write_bytes(head.format(fmt="binary_little_endian", nv=3, nf=1).encode() + body)
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.ply: truncated PLY: .*record 0: a list of -1"))
def read_mesh_ply_binary_list_count_negative(tmp):
    head = _PLY_HEAD.replace("list uchar int", "list int int")
    body = np.zeros(9, "<f4").tobytes() + struct.pack("<i", -1) + np.zeros(3, "<i4").tobytes()
    (tmp / "m.ply").write_bytes(head.format(fmt="binary_little_endian", nv=3, nf=1).encode() + body)
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.ply: PLY vertex property 'x' is a list; expected a scalar"))
def read_mesh_ply_vertex_x_is_a_list(tmp):
    head = _PLY_HEAD.replace("property float x", "property list uchar float x")
    (tmp / "m.ply").write_text(head.format(fmt="ascii", nv=3, nf=1) + "1 0 0 0\n1 1 0 0\n1 0 1 0\n3 0 1 2\n")
    ntc.read_mesh(tmp / "m.ply")


@case("io", raises=(InputError, r"m\.ply: PLY face vertex_indices: vertex index 1e\+30 is out of range"))
def read_mesh_ply_float_index_past_int64(tmp):
    head = _PLY_HEAD.replace("list uchar int", "list uchar float")
    (tmp / "m.ply").write_text(head.format(fmt="ascii", nv=3, nf=1) + "0 0 0\n1 0 0\n0 1 0\n3 0 1 1e30\n")
    ntc.read_mesh(tmp / "m.ply")


@case("writers", raises=(InputError, r"metadata\['maps'\] name 'a\\x00b' is not usable as a file name part"))
def write_projection_map_name_with_nul(tmp):
    # was ValueError: embedded null byte, from tifffile
    g = np.array([[2.0, 0, 0], [2.0, 9, 0], [2.0, 0, 9]])
    mesh = ntc.Mesh(g, np.array([[0, 1, 2]]), uv=g[:, [2, 1]] / 9.0)
    proj = ntc.project(np.ones((4, 10, 10), np.float32), mesh, 8, spacing=(1, 1, 1))
    proj.metadata["maps"] = {"a\0b": np.zeros((8, 8), np.float32)}
    ntc.write_projection(proj, tmp / "p")


# -- found in review (wip-rev-api): export_for_ilastik ------------------------------------------

@case("io", raises=(InputError, r"downsample: a step of 1e\+30 voxels is wider than the volume \(6 voxels"))
def export_for_ilastik_downsample_1e30(tmp):
    # was ValueError: Maximum allowed size exceeded (the box filter's weights)
    ntc.export_for_ilastik(_vol(), tmp / "v.h5", downsample=10**30)


@case("io", raises=(InputError, r"voxel_size: a step of .* voxels is wider than the volume"))
def export_for_ilastik_voxel_size_1e30(tmp):
    ntc.export_for_ilastik(_vol(), tmp / "v.h5", downsample="isotropic", voxel_size=1e30)


@case("io", raises=(InputError, r"path: .* contains a NUL character"))
def export_for_ilastik_nul_in_path(tmp):
    # was ValueError: embedded null byte, after h5py had left a file '.a' (the name cut at the NUL)
    with unchanged(tmp):
        ntc.export_for_ilastik(_vol(), str(tmp / "a") + "\0b.h5")


@case("io", raises=(InputError, r"x\.h5: cannot write a file in /proc"))
def export_for_ilastik_into_proc():
    # was FileNotFoundError from h5py (its temporary file), even for root
    ntc.export_for_ilastik(_vol(), "/proc/x.h5")


@case("io", raises=(InputError, r"m\.off: face 0 uses vertex index 1e\+30, out of range \(the file has 3 vertices\)"))
def read_mesh_off_index_past_int64(tmp):
    # was reported as index -9223372036854775808 (the float cast wrapped)
    (tmp / "m.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 1e30\n")
    ntc.read_mesh(tmp / "m.off")


@case("io", raises=(InputError, r"m\.off: a face uses vertex index 99999999999999999999999, out of range"))
def read_mesh_off_mixed_polygons_index_past_int64(tmp):
    # was OverflowError: Python int too large to convert to C long
    (tmp / "m.off").write_text("OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 99999999999999999999999\n4 0 1 2 3\n")
    ntc.read_mesh(tmp / "m.off")
