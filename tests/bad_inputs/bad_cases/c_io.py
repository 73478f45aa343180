"""IO: readers given missing, odd, empty or hostile files (the malformed-file corpus in
tests/test_bad_input.py covers the byte-level cases; these are the path-level ones plus the
real-world files other tools write)."""

from __future__ import annotations

import json
import os

import numpy as np

from _harness import case

from ._common import InputError, InputFileNotFoundError, InputWarning, ntc, tetra, unprivileged

TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"


@case("io", raises=(InputFileNotFoundError, r"missing\.obj"))
def read_obj_missing(tmp):
    ntc.read_obj(tmp / "missing.obj")


@case("io", raises=(InputError, r"folder\.obj.*(directory|folder)"))
def read_obj_directory(tmp):
    (tmp / "folder.obj").mkdir()
    ntc.read_obj(tmp / "folder.obj")


@case("io", raises=(InputFileNotFoundError, r"missing\.tif"))
def read_volume_missing(tmp):
    ntc.read_volume(tmp / "missing.tif")


@case("io", raises=(InputError, r"vol\.tif.*(directory|folder)"))
def read_volume_directory(tmp):
    (tmp / "vol.tif").mkdir()
    ntc.read_volume(tmp / "vol.tif")


@case("io", raises=(InputError, r"empty\.tif.*empty"))
def read_volume_empty_file(tmp):
    (tmp / "empty.tif").write_bytes(b"")
    ntc.read_volume(tmp / "empty.tif")


@case("io", raises=(InputError, r"notes\.txt"))
def read_volume_text_file(tmp):
    (tmp / "notes.txt").write_text("not an image\n")
    ntc.read_volume(tmp / "notes.txt")


@case("io", raises=(InputError, r"spacing"))
def read_volume_spacing_string(tmp):
    np.save(tmp / "a.npy", np.zeros((4, 4, 4), np.float32))
    ntc.read_volume(tmp / "a.npy", spacing="1.0")


@case("io", raises=(InputError, r"spacing"))
def read_volume_spacing_negative(tmp):
    np.save(tmp / "a.npy", np.zeros((4, 4, 4), np.float32))
    ntc.read_volume(tmp / "a.npy", spacing=(-1, 1, 1))


@case("io", raises=(InputError, r"spacing"))
def read_volume_spacing_nan(tmp):
    np.save(tmp / "a.npy", np.zeros((4, 4, 4), np.float32))
    ntc.read_volume(tmp / "a.npy", spacing=(np.nan, 1, 1))


@case("io", raises=(InputError, r"spacing"))
def read_volume_spacing_two_values(tmp):
    np.save(tmp / "a.npy", np.zeros((4, 4, 4), np.float32))
    ntc.read_volume(tmp / "a.npy", spacing=(1, 1))


@case("io", raises=(InputError, r"a\.npy.*(empty|size|zero)"))
def read_volume_npy_empty_array(tmp):
    np.save(tmp / "a.npy", np.zeros((0, 4, 4), np.float32))
    ntc.read_volume(tmp / "a.npy")


@case("io", raises=(InputError, r"a\.npy.*(dimension|shape|axes)"))
def read_volume_npy_1d(tmp):
    np.save(tmp / "a.npy", np.zeros(10, np.float32))
    ntc.read_volume(tmp / "a.npy")


@case("io", raises=(InputError, r"a\.npy"))
def read_volume_npy_object_array(tmp):
    np.save(tmp / "a.npy", np.array([[[{"a": 1}]]], dtype=object), allow_pickle=True)
    ntc.read_volume(tmp / "a.npy")


@case("io", raises=(InputError, r"a\.npy"))
def read_volume_npy_truncated(tmp):
    np.save(tmp / "a.npy", np.zeros((8, 8, 8), np.float32))
    b = (tmp / "a.npy").read_bytes()
    (tmp / "a.npy").write_bytes(b[: len(b) // 2])
    ntc.read_volume(tmp / "a.npy")


@case("io", raises=(InputError, r"t\b|frame"))
def read_volume_t_out_of_range(tmp):
    np.save(tmp / "a.npy", np.zeros((4, 4, 4), np.float32))
    ntc.read_volume(tmp / "a.npy", t=5)


@case("io", raises=(InputError, r"axes"))
def read_volume_bad_axes(tmp):
    np.save(tmp / "a.npy", np.zeros((4, 4, 4), np.float32))
    ntc.read_volume(tmp / "a.npy", axes="QYX")


@case("io", raises=(InputError, r"axes"))
def read_volume_axes_wrong_length(tmp):
    np.save(tmp / "a.npy", np.zeros((4, 4, 4), np.float32))
    ntc.read_volume(tmp / "a.npy", axes="TCZYX")


@case("io", raises=(InputError, r"a\.npy.*(complex|dtype)"))
def read_volume_complex(tmp):
    np.save(tmp / "a.npy", np.zeros((4, 4, 4), np.complex64))
    ntc.read_volume(tmp / "a.npy")


@case("io", raises=(InputFileNotFoundError, r"missing\.h5"))
def read_ilastik_missing(tmp):
    ntc.read_ilastik(tmp / "missing.h5")


@case("io", raises=(InputError, r"dataset|nope"))
def read_ilastik_missing_dataset(tmp):
    import h5py

    with h5py.File(tmp / "p.h5", "w") as f:
        f.create_dataset("exported_data", data=np.zeros((4, 4, 4, 2), np.float32))
    ntc.read_ilastik(tmp / "p.h5", dataset="nope")


@case("io", raises=(InputFileNotFoundError, r"missing\.npy"))
def n_frames_missing(tmp):
    ntc.n_frames(tmp / "missing.npy")


@case("io", raises=(InputFileNotFoundError, r"nothing"))
def read_projection_missing(tmp):
    ntc.read_projection(tmp / "nothing.tif")


@case("io", raises=(InputError, r"(sidecar|json).*(positions|key|missing)"))
def read_projection_sidecar_missing_key(tmp):
    from ._common import projection

    paths = ntc.write_projection(projection(8), tmp / "p.tif")
    side = [p for p in paths.values() if str(p).endswith(".json")][0]
    meta = json.loads(side.read_text())
    meta.pop(next(iter(meta)))
    side.write_text(json.dumps(meta))
    ntc.read_projection(tmp / "p.tif")


@case("io", raises=(InputError, r"json"))
def read_projection_sidecar_not_json(tmp):
    from ._common import projection

    paths = ntc.write_projection(projection(8), tmp / "p.tif")
    side = [p for p in paths.values() if str(p).endswith(".json")][0]
    side.write_text("{not json")
    ntc.read_projection(tmp / "p.tif")


@case("io", raises=(InputError, r"json"))
def read_projection_sidecar_is_list(tmp):
    from ._common import projection

    paths = ntc.write_projection(projection(8), tmp / "p.tif")
    side = [p for p in paths.values() if str(p).endswith(".json")][0]
    side.write_text("[1, 2, 3]")
    ntc.read_projection(tmp / "p.tif")


@case("io", ok=True, warns=r"line \d+.*(nan|normal)")
def read_obj_vn_nan_loose_vertices(tmp):
    # other tools write `vn nan nan nan` for vertices no face uses
    text = TRI + "v 5 5 5\nvn 0 0 1\nvn 0 0 1\nvn 0 0 1\nvn nan nan nan\nf 1//1 2//2 3//3\n"
    (tmp / "m.obj").write_text(text)
    m = ntc.read_obj(tmp / "m.obj")
    assert m.n_vertices == 4 and m.n_faces == 1
    n = np.asarray(m.normals)
    assert np.all(np.isfinite(n)), n
    assert np.allclose(n[:3], [0, 0, 1])


@case("io", ok=True, warns=r"line \d+.*(nan|normal)")
def read_obj_vn_nan_used_normal_recomputed(tmp):
    text = TRI + "vn nan nan nan\nvn nan nan nan\nvn nan nan nan\nf 1//1 2//2 3//3\n"
    (tmp / "m.obj").write_text(text)
    m = ntc.read_obj(tmp / "m.obj")
    n = np.asarray(m.normals)
    assert np.all(np.isfinite(n)), n
    assert np.allclose(np.linalg.norm(n, axis=1), 1)


@case("io", ok=True)
def read_obj_unreferenced_vertices_quality(tmp):
    (tmp / "m.obj").write_text(TRI + "v 9 9 9\nv 0 0 1\nf 1 2 3\nf 1 3 5\n")
    m = ntc.read_obj(tmp / "m.obj")
    q = ntc.mesh_quality(m)
    assert isinstance(q, dict)


@case("io", ok=True)
def read_obj_crlf_line_endings(tmp):
    (tmp / "m.obj").write_bytes((TRI + "f 1 2 3\n").replace("\n", "\r\n").encode())
    m = ntc.read_obj(tmp / "m.obj")
    assert m.n_faces == 1


@case("io", ok=True)
def read_obj_quads_triangulated(tmp):
    (tmp / "m.obj").write_text(TRI + "v 1 1 0\nf 1 2 4 3\n")
    m = ntc.read_obj(tmp / "m.obj")
    assert m.n_faces == 2


@case("io", raises=(InputError, r"strict|line"))
def read_obj_strict_unknown_statement(tmp):
    (tmp / "m.obj").write_text(TRI + "zz 1 2\nf 1 2 3\n")
    ntc.read_obj(tmp / "m.obj", strict=True)


@case("io", ok=True)
def read_obj_path_as_str(tmp):
    (tmp / "m.obj").write_text(TRI + "f 1 2 3\n")
    assert ntc.read_obj(str(tmp / "m.obj")).n_faces == 1


@case("io", raises=(InputError, r"path"))
def read_obj_path_not_a_path():
    ntc.read_obj(12345)


@case("io", raises=(InputError, r"unreadable\.obj.*(permission|read)"))
def read_obj_no_permission(tmp):
    p = tmp / "unreadable.obj"
    p.write_text(TRI + "f 1 2 3\n")
    p.chmod(0)
    with unprivileged(tmp):
        ntc.read_obj(p)


@case("io", ok=True)
def read_write_obj_roundtrip_unchanged(tmp):
    m = tetra()
    ntc.write_obj(m, tmp / "t.obj")
    r = ntc.read_obj(tmp / "t.obj")
    assert np.allclose(r.vertices, m.vertices) and np.array_equal(r.faces, m.faces)


# --- io.movie.read_frames ---

def _read_frames(*a, **k):
    from napari_tissue_cartography.io.movie import read_frames

    return read_frames(*a, **k)


@case("io", raises=(InputFileNotFoundError, r"movie\.tif"))
def read_frames_missing(tmp):
    _read_frames(tmp / "movie.tif")


@case("io", raises=(InputError, r"kind: expected 'auto', 'volume' or 'ilastik'"))
def read_frames_kind_unknown(tmp):
    np.save(tmp / "a.npy", np.zeros((2, 4, 4, 4), np.float32))
    _read_frames(tmp / "a.npy", kind="movie")


@case("io", raises=(InputError, r"axes: unknown letter"))
def read_frames_axes_bad_letter(tmp):
    np.save(tmp / "a.npy", np.zeros((2, 4, 4, 4), np.float32))
    _read_frames(tmp / "a.npy", axes="WZYX")


@case("io", ok=True)
def read_frames_time_axis(tmp):
    np.save(tmp / "a.npy", np.arange(2 * 3 * 4 * 5, dtype=np.float32).reshape(2, 3, 4, 5))
    fr = _read_frames(tmp / "a.npy", axes="TZYX", spacing=1.0)
    assert len(fr) == 2 and fr[1].shape == (1, 3, 4, 5)
    assert float(np.asarray(fr[1].data)[0, 0, 0, 0]) == 60.0


@case("io", raises=(InputError, r"a\.npy.*complex"))
def read_frames_complex(tmp):
    np.save(tmp / "a.npy", np.zeros((4, 4, 4), np.complex64))
    _read_frames(tmp / "a.npy")


@case("io", raises=(InputError, r"a\.tif"))
def read_frames_garbage_file(tmp):
    (tmp / "a.tif").write_bytes(b"II*\x00garbage")
    _read_frames(tmp / "a.tif")


# --- io.session ---

def _session_io():
    from napari_tissue_cartography.io import session

    return session


@case("io", raises=(InputFileNotFoundError, r"s\.json"))
def read_session_missing(tmp):
    _session_io().read_session(tmp / "s.json")


@case("io", raises=(InputError, r"s\.json: not a session file \(not valid JSON"))
def read_session_not_json(tmp):
    (tmp / "s.json").write_text("{oops")
    _session_io().read_session(tmp / "s.json")


@case("io", raises=(InputError, r"s\.json: not a session file"))
def read_session_is_a_list(tmp):
    (tmp / "s.json").write_text("[1, 2]")
    _session_io().read_session(tmp / "s.json")


@case("io", raises=(InputError, r"s\.json: session format 99 is newer"))
def read_session_newer_version(tmp):
    s = _session_io()
    (tmp / "s.json").write_text(json.dumps({"format": s.SESSION_FORMAT, "format_version": 99, "steps": []}))
    s.read_session(tmp / "s.json")


@case("io", raises=(InputError, r"s\.json: 'steps' must be a list"))
def read_session_steps_not_a_list(tmp):
    s = _session_io()
    (tmp / "s.json").write_text(json.dumps({"format": s.SESSION_FORMAT, "format_version": 1, "steps": {"a": 1}}))
    s.read_session(tmp / "s.json")


@case("io", raises=(InputError, r"s\.json: steps\[1\] must be an object"))
def read_session_step_not_an_object(tmp):
    s = _session_io()
    (tmp / "s.json").write_text(json.dumps({"format": s.SESSION_FORMAT, "format_version": 1,
                                            "steps": [{"step": "project"}, 3]}))
    s.read_session(tmp / "s.json")


@case("io", raises=(InputError, r"s\.json: not a session file \(not valid JSON"))
def read_session_binary(tmp):
    (tmp / "s.json").write_bytes(b"\xff\xfe\x00\x01")
    _session_io().read_session(tmp / "s.json")


@case("io", ok=True)
def session_roundtrip(tmp):
    s = _session_io()
    s.write_session({"steps": [{"step": "load_volume", "path": "v.tif"}]}, tmp / "s.json")
    rec = s.read_session(tmp / "s.json")
    assert rec["steps"] == [{"step": "load_volume", "path": "v.tif"}] and rec["format_version"] == 1


@case("io", raises=(InputError, r"p\.json: the sidecar has no field 'shape\.height'"))
def read_projection_sidecar_missing_nested_key(tmp):
    from ._common import projection

    paths = ntc.write_projection(projection(8), tmp / "p.tif")
    side = [p for p in paths.values() if str(p).endswith(".json")][0]
    rec = json.loads(side.read_text())
    del rec["shape"]["height"]
    side.write_text(json.dumps(rec))
    ntc.read_projection(tmp / "p.tif")


@case("io", raises=(InputError, r"p\.json: field 'offsets_um' has 3 offsets for 1 layers"))
def read_projection_sidecar_offsets_mismatch(tmp):
    from ._common import projection

    paths = ntc.write_projection(projection(8), tmp / "p.tif")
    side = [p for p in paths.values() if str(p).endswith(".json")][0]
    rec = json.loads(side.read_text())
    rec["offsets_um"] = [0, 1, 2]
    side.write_text(json.dumps(rec))
    ntc.read_projection(tmp / "p.tif")


@case("io", raises=(InputError, r"p_positions\.tif: missing positions file"))
def read_projection_positions_file_missing(tmp):
    from ._common import projection

    paths = ntc.write_projection(projection(8), tmp / "p.tif")
    paths["positions"].unlink()
    ntc.read_projection(tmp / "p.tif")
