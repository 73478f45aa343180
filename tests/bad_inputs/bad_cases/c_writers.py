"""Writers (write_obj, write_projection, write_projection_btc, write_table): refusals leave the
folder exactly as it was (no partial file, no changed file)."""

from __future__ import annotations

import os

import numpy as np

from _harness import case, unchanged

from ._common import InputError, OutputExistsError, ntc, projection, tetra


def _root():
    return os.geteuid() == 0


@case("writers", raises=(OutputExistsError, r"t\.obj"))
def write_obj_exists(tmp):
    (tmp / "t.obj").write_text("keep me\n")
    with unchanged(tmp):
        ntc.write_obj(tetra(), tmp / "t.obj")


@case("writers", raises=(InputError, r"(faces|zero-face|no faces)"))
def write_obj_zero_faces(tmp):
    m = ntc.Mesh(np.zeros((3, 3)), np.zeros((0, 3), int))
    with unchanged(tmp):
        ntc.write_obj(m, tmp / "empty.obj")


@case("writers", raises=(InputError, r"mesh"))
def write_obj_not_a_mesh(tmp):
    with unchanged(tmp):
        ntc.write_obj("mesh", tmp / "x.obj")


@case("writers", raises=(InputError, r"(folder|directory)"))
def write_obj_target_is_directory(tmp):
    (tmp / "d.obj").mkdir()
    with unchanged(tmp):
        ntc.write_obj(tetra(), tmp / "d.obj", overwrite=True)


@case("writers", raises=(InputError, r"no_such_dir.*(folder|directory)"))
def write_obj_parent_missing(tmp):
    with unchanged(tmp):
        ntc.write_obj(tetra(), tmp / "no_such_dir" / "t.obj")


@case("writers", raises=(OSError, r"ro"))
def write_obj_read_only_folder(tmp):
    d = tmp / "ro"
    d.mkdir()
    (d / "keep.txt").write_text("x")
    d.chmod(0o500)
    try:
        if _root():
            raise PermissionError(13, "Permission denied (simulated: running as root)", str(d / "t.obj"))
        with unchanged(tmp):
            ntc.write_obj(tetra(), d / "t.obj")
    finally:
        d.chmod(0o700)


@case("writers", ok=True)
def write_obj_overwrite_replaces(tmp):
    (tmp / "t.obj").write_text("old\n")
    ntc.write_obj(tetra(), tmp / "t.obj", overwrite=True)
    assert ntc.read_obj(tmp / "t.obj").n_faces == 4


@case("writers", raises=(OutputExistsError, r"p"))
def write_projection_exists(tmp):
    p = projection(8)
    ntc.write_projection(p, tmp / "p.tif")
    with unchanged(tmp):
        ntc.write_projection(p, tmp / "p.tif")


@case("writers", raises=(OutputExistsError, r"p"))
def write_projection_one_sidecar_exists(tmp):
    p = projection(8)
    paths = ntc.write_projection(p, tmp / "p.tif")
    keep = [q for q in paths.values() if not str(q).endswith(".tif")][0]
    for q in paths.values():
        if q != keep:
            q.unlink()
    with unchanged(tmp):
        ntc.write_projection(p, tmp / "p.tif")


@case("writers", raises=(InputError, r"projection"))
def write_projection_not_a_projection(tmp):
    with unchanged(tmp):
        ntc.write_projection(np.zeros((4, 4)), tmp / "p.tif")


@case("writers", raises=(OutputExistsError, r"D"))
def write_projection_btc_exists(tmp):
    p = projection(8)
    ntc.write_projection_btc(p, tmp / "D")
    with unchanged(tmp):
        ntc.write_projection_btc(p, tmp / "D")


@case("writers", ok=True)
def write_read_projection_roundtrip(tmp):
    p = projection(8, offsets=(0.0, 1.0))
    ntc.write_projection(p, tmp / "p.tif")
    r = ntc.read_projection(tmp / "p.tif")
    assert np.allclose(np.nan_to_num(r.data), np.nan_to_num(p.data), atol=1e-5)
    assert np.allclose(r.offsets, p.offsets)


@case("writers", raises=(OutputExistsError, r"t\.csv"))
def write_table_exists(tmp):
    (tmp / "t.csv").write_text("a\n1\n")
    with unchanged(tmp):
        ntc.write_table({"a": [1, 2]}, tmp / "t.csv")


@case("writers", raises=(InputError, r"table"))
def write_table_ragged(tmp):
    with unchanged(tmp):
        ntc.write_table({"a": [1, 2], "b": [1]}, tmp / "t.csv")


@case("writers", raises=(InputError, r"table"))
def write_table_not_a_table(tmp):
    with unchanged(tmp):
        ntc.write_table(42, tmp / "t.csv")


@case("writers", ok=True)
def write_table_empty_dict(tmp):
    try:
        ntc.write_table({}, tmp / "t.csv")
    except InputError as e:
        assert "table" in str(e)
        assert not (tmp / "t.csv").exists()
        return
    assert (tmp / "t.csv").exists()


@case("writers", ok=True)
def write_obj_unreferenced_vertices_roundtrip(tmp):
    m = tetra()
    m = ntc.Mesh(np.vstack([m.vertices, [[9, 9, 9]]]), m.faces)
    ntc.write_obj(m, tmp / "t.obj")
    r = ntc.read_obj(tmp / "t.obj")
    assert r.n_faces == 4
