"""The malformed-file corpus: every bad file raises InputError naming the file and the problem.

The corpus is generated into a temporary folder (deterministic bytes; binary tif / h5 files
are cut from valid ones), one test per file. OBJ messages must also give the line number.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from napari_tissue_cartography import InputError, read_ilastik, read_obj, read_volume
from napari_tissue_cartography.io.obj import InputFileNotFoundError

tifffile = pytest.importorskip("tifffile")
h5py = pytest.importorskip("h5py")

TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"


def _cut(data: bytes, frac: float) -> bytes:
    return data[: int(len(data) * frac)]


def _tif_bytes(tmp: Path, arr, **kw) -> bytes:
    p = tmp / "_src.tif"
    tifffile.imwrite(p, arr, **kw)
    b = p.read_bytes()
    p.unlink()
    return b


def _h5(p: Path, build):
    with h5py.File(p, "w") as f:
        build(f)


def _ds(f, name, arr, tags=None):
    d = f.create_dataset(name, data=arr)
    if tags is not None:
        d.attrs["axistags"] = tags
    return d


_TAGS3 = json.dumps({"axes": [{"key": k, "typeFlags": 2, "resolution": 0} for k in "zyx"]})
_TAGS5 = json.dumps({"axes": [{"key": k, "typeFlags": 2, "resolution": 0} for k in "tzyxc"]})

# name -> (content: bytes | callable(path, tmp) | None for "do not create", reader, pattern)
# ``pattern`` is the problem; the file name is checked separately for every case.
CORPUS = {
    # -- OBJ ------------------------------------------------------------------------------------
    "index_out_of_range.obj": (TRI + "f 1 2 4\n", read_obj, r"line 4: face: vertex index 4 out of range \(the file has 3\)"),
    "index_zero.obj": (TRI + "f 0 1 2\n", read_obj, r"line 4: face: vertex index 0 \(OBJ indices start at 1\)"),
    "relative_index_too_far.obj": (TRI + "f -1 -2 -4\n", read_obj, r"line 4: face: relative vertex index -4 out of range \(3 defined before this line\)"),
    "vt_index_zero.obj": (TRI + "vt 0 0\nf 1/0 2/1 3/1\n", read_obj, r"line 5: face: texture \(vt\) index 0"),
    "nan_coordinate.obj": ("v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n", read_obj, r"line 2: vertex \(v\): non-finite coordinate"),
    "inf_coordinate.obj": (TRI + "v 0 0 -inf\nf 1 2 4\n", read_obj, r"line 4: vertex \(v\): non-finite coordinate"),
    "nan_uv.obj": (TRI + "vt 0 NaN\nf 1/1 2/1 3/1\n", read_obj, r"line 4: texture coordinate \(vt\): non-finite"),
    "no_faces.obj": (TRI + "l 1 2 3\n", read_obj, r"no faces \(no 'f' lines; 3 vertices\)"),
    "garbage_bytes.obj": (bytes(np.random.default_rng(0).integers(0, 256, 600, dtype=np.uint8)), read_obj, r"line \d+: binary data \(byte 0x[0-9a-f]{2}\); not a text OBJ file"),
    "utf16_text.obj": ((TRI + "f 1 2 3\n").encode("utf-16"), read_obj, r"line 1: binary data"),
    "empty.obj": (b"", read_obj, r"empty file"),
    "only_whitespace.obj": (b"\n   \n\t\r\n", read_obj, r"empty file"),
    "two_corner_face.obj": (TRI + "f 1 2\n", read_obj, r"line 4: face: 2 corner\(s\), expected at least 3"),
    "not_obj_text.obj": ("Hello, this is a README\nnot a mesh\n", read_obj, r"line 1: unknown statement 'Hello,'"),
    "short_vertex.obj": ("v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n", read_obj, r"line 2: vertex \(v\): expected 3 to 7 numbers, got 2"),
    "short_normal.obj": (TRI + "vn 0 1\nf 1//1 2//1 3//1\n", read_obj, r"line 4: normal \(vn\): expected 3 numbers, got 2"),
    "word_in_coordinate.obj": ("v 0 0 0\nv 1 abc 0\nv 0 1 0\nf 1 2 3\n", read_obj, r"line 2: vertex \(v\): 'abc' is not a number"),
    "comma_decimal.obj": ("v 0 0 0\nv 1,5 0 0\nv 0 1 0\nf 1 2 3\n", read_obj, r"line 2: vertex \(v\): '1,5' is not a number"),
    "too_many_slashes.obj": (TRI + "f 1/1/1/1 2 3\n", read_obj, r"line 4: face: '1/1/1/1' is not a vertex reference"),
    "float_index.obj": (TRI + "f 1.0 2 3\n", read_obj, r"line 4: face: '1\.0' is not a vertex reference"),
    "corner_without_vertex.obj": (TRI + "vt 0 0\nf /1 2 3\n", read_obj, r"line 5: face: a corner has no vertex index"),
    "missing.obj": (None, read_obj, r"no such file"),
    # -- tif ------------------------------------------------------------------------------------
    "truncated_pages.tif": (lambda p, t: p.write_bytes(_cut(_tif_bytes(t, np.zeros((6, 32, 32), np.uint16), photometric="minisblack"), 0.6)), read_volume, r"truncated"),
    "truncated_imagej.tif": (lambda p, t: p.write_bytes(_cut(_tif_bytes(t, np.zeros((6, 2, 32, 32), np.uint16), imagej=True, metadata={"axes": "ZCYX"}), 0.7)), read_volume, r"truncated"),
    "truncated_compressed.tif": (lambda p, t: p.write_bytes(_cut(_tif_bytes(t, np.random.default_rng(1).integers(0, 9, (5, 40, 40)).astype(np.uint8), compression="zlib", photometric="minisblack"), 0.6)), read_volume, r"truncated or corrupted"),
    "truncated_single_page.tif": (lambda p, t: p.write_bytes(_cut(_tif_bytes(t, np.zeros((200, 200), np.uint16)), 0.5)), read_volume, r"truncated file: the image data end at byte \d+, the file has \d+ bytes"),
    "six_d_without_axes.tif": (lambda p, t: tifffile.imwrite(p, np.zeros((2, 3, 2, 3, 8, 8), np.uint8), photometric="minisblack"), read_volume, r"6D image of shape \(2, 3, 2, 3, 8, 8\) has no axis metadata.*pass axes="),
    "not_a_tif.tif": (b"GIF89a" + bytes(range(50)), read_volume, r"unknown file format"),
    "tif_header_only.tif": (b"II*\x00" + b"\xff" * 20, read_volume, r"contains no image|not a readable tif"),
    "empty.tif": (b"", read_volume, r"empty file"),
    "missing.tif": (None, read_volume, r"no such file"),
    # -- h5 / ilastik ---------------------------------------------------------------------------
    "no_exported_data.h5": (lambda p, t: _h5(p, lambda f: _ds(f, "raw", np.zeros((3, 4, 5)))), read_ilastik, r"no dataset 'exported_data' \(not an ilastik export\?\); datasets in the file: \['raw'\]"),
    "bad_axistags_json.h5": (lambda p, t: _h5(p, lambda f: _ds(f, "exported_data", np.zeros((3, 4, 5)), "{axes: zyx")), read_ilastik, r"attribute 'axistags' is not ilastik axistags JSON"),
    "axistags_wrong_count.h5": (lambda p, t: _h5(p, lambda f: _ds(f, "exported_data", np.zeros((3, 4, 5, 2)), _TAGS3)), read_ilastik, r"axistags name 3 axes \(zyx\) for 4D data"),
    "time_axis_without_t.h5": (lambda p, t: _h5(p, lambda f: _ds(f, "exported_data", np.zeros((2, 3, 4, 5, 2)), _TAGS5)), read_ilastik, r"time axis with 2 frames; pass t="),
    "no_layout_without_axistags.h5": (lambda p, t: _h5(p, lambda f: _ds(f, "exported_data", np.zeros((30, 30, 30, 30)))), read_ilastik, r"no axistags and no small channel axis"),
    "truncated.h5": (lambda p, t: (_h5(t / "_s.h5", lambda f: _ds(f, "exported_data", np.zeros((8, 16, 16, 2), np.float32))), p.write_bytes(_cut((t / "_s.h5").read_bytes(), 0.5))), read_volume, r"not a readable HDF5 file"),
    "missing.h5": (None, read_ilastik, r"no such file"),
    "truncated.npy": (lambda p, t: (np.save(t / "_s.npy", np.zeros((10, 20, 30))), p.write_bytes(_cut((t / "_s.npy").read_bytes(), 0.5))), read_volume, r"not a readable \.npy file"),
}  # fmt: skip


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("bad")
    scratch = tmp_path_factory.mktemp("scratch")
    for name, (content, _, _) in CORPUS.items():
        p = d / name
        if content is None:
            continue
        if callable(content):
            content(p, scratch)
        else:
            p.write_bytes(content.encode() if isinstance(content, str) else content)
    return d


def test_corpus_is_large_enough():
    assert len(CORPUS) >= 15
    assert sum(n.endswith(".obj") for n in CORPUS) >= 10
    assert sum(not n.endswith(".obj") for n in CORPUS) >= 10


@pytest.mark.parametrize("name", sorted(CORPUS))
def test_bad_file_raises_input_error(corpus, name):
    _, reader, pattern = CORPUS[name]
    path = corpus / name
    with pytest.raises(InputError) as ei:
        reader(path)
    msg = str(ei.value)
    assert str(path) in msg, msg  # names the file (full path)
    assert ei.match(pattern), msg
    if name.endswith(".obj") and name not in ("missing.obj", "empty.obj", "only_whitespace.obj", "no_faces.obj"):
        assert f"{path}, line " in msg  # OBJ content problems give the line
    if name.startswith("missing"):
        assert isinstance(ei.value, InputFileNotFoundError) and isinstance(ei.value, FileNotFoundError)
        assert ei.value.filename == str(path)


def test_strict_mode_rejects_dangling_texture_index(tmp_path):
    p = tmp_path / "dangling_vt.obj"
    p.write_text(TRI + "vt 0 0\nf 1/1 2/1 3/5\n")
    with pytest.raises(InputError, match=r"dangling_vt\.obj, line 5: face: texture coordinate \(vt\) index 5 out of range"):
        read_obj(p, strict=True)
    with pytest.warns(UserWarning) as rec:
        m = read_obj(p)
    msgs = [str(w.message) for w in rec]
    assert any("line 5: face: texture coordinate (vt) index 5 out of range" in t for t in msgs)
    assert any("line 5: face with texture coordinate (vt) on only some corners" in t for t in msgs)
    assert np.all(m.uv_faces == -1)


def test_directory_instead_of_file(tmp_path):
    with pytest.raises(InputError, match="is a directory"):
        read_obj(tmp_path)
    with pytest.raises(InputError, match="is a directory"):
        read_volume(tmp_path)


def test_not_a_path():
    with pytest.raises(InputError, match="expected a file path"):
        read_obj(42)
