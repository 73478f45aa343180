"""Writers (write_obj, write_projection, write_projection_btc, write_table): refusals leave the
folder exactly as it was (no partial file, no changed file)."""

from __future__ import annotations

import os

import numpy as np

from _harness import case, unchanged

from ._common import InputError, OutputExistsError, ntc, projection, sphere, tetra, unprivileged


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
        with unchanged(tmp), unprivileged(tmp):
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


# --- every writer: a refusal leaves the folder (with a file of someone else's in it) as it was ---

def _other(tmp):
    (tmp / "other.txt").write_text("someone else's file\n")


@case("writers", raises=(InputError, r"does not exist"))
def write_projection_parent_missing(tmp):
    _other(tmp)
    with unchanged(tmp):
        ntc.write_projection(projection(8), tmp / "nope" / "p.tif")


@case("writers", raises=(OutputExistsError, r"_normals\.tif"))
def write_projection_btc_one_file_exists(tmp):
    p = projection(8)
    (tmp / "D_normals.tif").write_bytes(b"keep")
    with unchanged(tmp):
        ntc.write_projection_btc(p, tmp / "D")


@case("writers", raises=(InputError, r"projection"))
def write_projection_btc_not_a_projection(tmp):
    _other(tmp)
    with unchanged(tmp):
        ntc.write_projection_btc({"data": 1}, tmp / "D")


@case("writers", raises=(InputError, r"directory"))
def write_projection_target_is_directory(tmp):
    (tmp / "p.tif").mkdir()
    with unchanged(tmp):
        ntc.write_projection(projection(8), tmp / "p.tif")


@case("writers", ok=True)
def write_projection_read_only_folder(tmp):
    d = tmp / "ro"
    d.mkdir()
    d.chmod(0o500)
    try:
        try:
            with unprivileged(tmp):
                ntc.write_projection(projection(8), d / "p.tif")
        except OSError:
            pass
        else:
            raise AssertionError("wrote into a read-only folder")
        assert list(d.iterdir()) == []
    finally:
        d.chmod(0o700)


@case("writers", raises=(InputError, r"does not exist"))
def write_table_parent_missing(tmp):
    _other(tmp)
    with unchanged(tmp):
        ntc.write_table({"a": [1]}, tmp / "nope" / "t.csv")


@case("writers", raises=(InputError, r"table: column 'a' is not one-dimensional"))
def write_table_2d_column(tmp):
    with unchanged(tmp):
        ntc.write_table({"a": np.zeros((2, 2))}, tmp / "t.csv")


@case("writers", raises=(OutputExistsError, r"s\.json"))
def write_session_exists(tmp):
    from napari_tissue_cartography.io.session import write_session

    (tmp / "s.json").write_text("{}")
    with unchanged(tmp):
        write_session({"steps": []}, tmp / "s.json")


@case("writers", raises=(InputError, r"session: expected a dict"))
def write_session_not_a_dict(tmp):
    from napari_tissue_cartography.io.session import write_session

    _other(tmp)
    with unchanged(tmp):
        write_session([1, 2], tmp / "s.json")


@case("writers", raises=(InputError, r"session: not representable as JSON"))
def write_session_nan_value(tmp):
    from napari_tissue_cartography.io.session import write_session

    _other(tmp)
    with unchanged(tmp):
        write_session({"steps": [{"step": "project", "size": float("nan")}]}, tmp / "s.json")


@case("writers", raises=(InputError, r"steps\[0\].*expected one of"))
def write_session_unknown_step(tmp):
    from napari_tissue_cartography.io.session import write_session

    _other(tmp)
    with unchanged(tmp):
        write_session({"steps": [{"step": "explode"}]}, tmp / "s.json")


@case("writers", raises=(OutputExistsError, r"qc\.svg"))
def plot_qc_exists(tmp):
    (tmp / "qc.svg").write_text("<svg/>")
    with unchanged(tmp):
        ntc.plot_qc([{"frame": 0, "ok": True, "mean_distance": 0.1}], tmp / "qc.svg")


@case("writers", raises=(InputError, r"path: expected a file ending in one of"))
def plot_qc_bad_suffix(tmp):
    _other(tmp)
    with unchanged(tmp):
        ntc.plot_qc([{"frame": 0, "ok": True}], tmp / "qc.txt")


@case("writers", raises=(InputError, r"table: the QC table has no rows"))
def plot_qc_empty_unchanged(tmp):
    _other(tmp)
    with unchanged(tmp):
        ntc.plot_qc([], tmp / "qc.svg")


@case("writers", ok=True)
def plot_qc_overwrite_replaces(tmp):
    (tmp / "qc.svg").write_text("old")
    ntc.plot_qc([{"frame": 0, "ok": False, "mean_distance": 0.1}], tmp / "qc.svg", overwrite=True)
    assert (tmp / "qc.svg").read_text().lstrip().startswith("<?xml")
    assert sorted(p.name for p in tmp.iterdir()) == ["qc.svg"]  # no temporary file left


@case("writers", raises=(InputError, r"out_dir: .* exists"))
def transfer_meshes_existing_outputs_kept(tmp):
    ref = sphere()
    (tmp / "out").mkdir()
    (tmp / "out" / "qc.csv").write_text("keep\n")
    with unchanged(tmp):
        ntc.transfer_meshes(ref, [ntc.Mesh(ref.vertices, ref.faces, name="t")], out_dir=tmp / "out")


@case("writers", raises=(InputError, r"out_dir: .* is not a folder"))
def transfer_meshes_out_dir_is_a_file(tmp):
    ref = sphere()
    (tmp / "out").write_text("a file")
    with unchanged(tmp):
        ntc.transfer_meshes(ref, [ntc.Mesh(ref.vertices, ref.faces)], out_dir=tmp / "out")


@case("writers", raises=(InputError, r"reference: the mesh has no .*UV"))
def transfer_meshes_reference_without_uv_writes_nothing(tmp):
    with unchanged(tmp):
        ntc.transfer_meshes(tetra(), [tetra()], out_dir=tmp / "out")


@case("writers", raises=(InputError, r"size"))
def batch_bad_size_writes_nothing(tmp):
    from ._common import ball_volume

    with unchanged(tmp):
        ntc.batch_project([ball_volume(24, 9.0)], meshes=[sphere(r=5.0, center=(11.5, 11.5, 11.5))],
                          size=0, out_dir=tmp / "out")
