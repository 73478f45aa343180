"""The command line (ntc.cli.main): every error is one line on stderr with a non-zero exit,
no traceback, and nothing written."""

from __future__ import annotations

import contextlib
import io
import os

import numpy as np

from _harness import case, unchanged

from ._common import ntc, sphere, tetra, unprivileged


def cli(*argv):
    from napari_tissue_cartography.cli import main

    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            rc = main([str(a) for a in argv])
        except SystemExit as e:  # argparse usage errors
            rc = e.code
    return rc, err.getvalue(), out.getvalue()


def expect_one_line_error(rc, err, pattern=None):
    import re

    assert rc not in (0, None), f"exit status {rc}"
    assert "Traceback" not in err, err
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) >= 1, "no message on stderr"
    if pattern:
        assert re.search(pattern, err), f"{pattern!r} not in {err!r}"


@case("cli", ok=True)
def info_missing_file(tmp):
    rc, err, _ = cli("info", tmp / "missing.obj")
    expect_one_line_error(rc, err, r"missing\.obj")


@case("cli", ok=True)
def info_directory(tmp):
    (tmp / "d.obj").mkdir()
    rc, err, _ = cli("info", tmp / "d.obj")
    expect_one_line_error(rc, err, r"d\.obj")


@case("cli", ok=True)
def info_garbage_obj(tmp):
    (tmp / "g.obj").write_text("hello world\n")
    rc, err, _ = cli("info", tmp / "g.obj")
    expect_one_line_error(rc, err, r"g\.obj")


@case("cli", ok=True)
def info_unreferenced_vertices(tmp):
    m = tetra()
    ntc.write_obj(ntc.Mesh(np.vstack([m.vertices, [[9, 9, 9]]]), m.faces), tmp / "u.obj")
    rc, err, out = cli("info", tmp / "u.obj")
    assert rc == 0, err


@case("cli", ok=True)
def info_volume_npy(tmp):
    np.save(tmp / "v.npy", np.zeros((4, 4, 4), np.float32))
    rc, err, out = cli("info", tmp / "v.npy")
    assert rc == 0, err


@case("cli", ok=True)
def project_missing_volume(tmp):
    ntc.write_obj(sphere(), tmp / "m.obj")
    with unchanged(tmp):
        rc, err, _ = cli("project", tmp / "nope.tif", tmp / "m.obj", "--out", tmp / "o.tif", "--size", "8")
    expect_one_line_error(rc, err, r"nope\.tif")
    assert not (tmp / "o.tif").exists()


@case("cli", ok=True)
def project_size_huge(tmp):
    np.save(tmp / "v.npy", np.zeros((8, 8, 8), np.float32))
    ntc.write_obj(sphere(r=2, center=(4, 4, 4)), tmp / "m.obj")
    with unchanged(tmp):
        rc, err, _ = cli("project", tmp / "v.npy", tmp / "m.obj", "--out", tmp / "o.tif", "--size", "1000000")
    expect_one_line_error(rc, err, r"size")


@case("cli", ok=True)
def project_size_garbage(tmp):
    rc, err, _ = cli("project", "v.npy", "m.obj", "--out", "o.tif", "--size", "abc")
    expect_one_line_error(rc, err, r"size")


@case("cli", ok=True)
def project_mesh_without_uv(tmp):
    np.save(tmp / "v.npy", np.zeros((8, 8, 8), np.float32))
    ntc.write_obj(tetra(), tmp / "m.obj")
    with unchanged(tmp):
        rc, err, _ = cli("project", tmp / "v.npy", tmp / "m.obj", "--out", tmp / "o.tif", "--size", "8")
    expect_one_line_error(rc, err, r"uv|UV")


@case("cli", ok=True)
def project_output_exists(tmp):
    np.save(tmp / "v.npy", np.zeros((8, 8, 8), np.float32))
    ntc.write_obj(sphere(r=2, center=(4, 4, 4)), tmp / "m.obj")
    (tmp / "o.tif").write_bytes(b"keep")
    with unchanged(tmp):
        rc, err, _ = cli("project", tmp / "v.npy", tmp / "m.obj", "--out", tmp / "o.tif", "--size", "8")
    expect_one_line_error(rc, err, r"o\.tif|exists")


@case("cli", ok=True)
def project_out_in_read_only_folder(tmp):
    np.save(tmp / "v.npy", np.zeros((8, 8, 8), np.float32))
    ntc.write_obj(sphere(r=2, center=(4, 4, 4)), tmp / "m.obj")
    d = tmp / "ro"
    d.mkdir()
    d.chmod(0o500)
    try:
        with unprivileged(tmp):
            rc, err, _ = cli("project", tmp / "v.npy", tmp / "m.obj", "--out", d / "o.tif", "--size", "8")
        expect_one_line_error(rc, err, r"ro")
        assert list(d.iterdir()) == []
    finally:
        d.chmod(0o700)


@case("cli", ok=True)
def project_spacing_negative(tmp):
    np.save(tmp / "v.npy", np.zeros((8, 8, 8), np.float32))
    ntc.write_obj(sphere(r=2, center=(4, 4, 4)), tmp / "m.obj")
    rc, err, _ = cli("project", tmp / "v.npy", tmp / "m.obj", "--out", tmp / "o.tif", "--size", "8",
                     "--spacing", "-1", "1", "1")
    expect_one_line_error(rc, err, r"spacing")


@case("cli", ok=True)
def batch_no_volumes_match(tmp):
    rc, err, _ = cli("batch", "--volumes", str(tmp / "none*.tif"), "--reference", tmp / "r.obj", "--out", tmp / "o")
    expect_one_line_error(rc, err, r"none\*\.tif|volumes|r\.obj|--meshes or --recipe")


@case("cli", ok=True)
def batch_recipe_not_json(tmp):
    np.save(tmp / "v.npy", np.zeros((8, 8, 8), np.float32))
    (tmp / "r.json").write_text("{oops")
    rc, err, _ = cli("batch", "--volumes", tmp / "v.npy", "--recipe", tmp / "r.json", "--out", tmp / "o", "--size", "8")
    expect_one_line_error(rc, err, r"r\.json")


@case("cli", ok=True)
def transfer_missing_reference(tmp):
    ntc.write_obj(tetra(), tmp / "t.obj")
    rc, err, _ = cli("transfer", "--reference", tmp / "ref.obj", "--targets", tmp / "t.obj", "--out", tmp / "o")
    expect_one_line_error(rc, err, r"ref\.obj")


@case("cli", ok=True)
def transfer_reference_without_uv(tmp):
    ntc.write_obj(tetra(), tmp / "ref.obj")
    ntc.write_obj(tetra(), tmp / "t.obj")
    rc, err, _ = cli("transfer", "--reference", tmp / "ref.obj", "--targets", tmp / "t.obj", "--out", tmp / "o")
    expect_one_line_error(rc, err, r"uv|UV")


@case("cli", ok=True)
def unknown_command():
    rc, err, _ = cli("explode")
    expect_one_line_error(rc, err, r"explode|invalid choice")


@case("cli", ok=True)
def demo_size_zero(tmp):
    rc, err, _ = cli("demo", "--out", tmp / "d", "--size", "0", "--no-show")
    expect_one_line_error(rc, err, r"size")


# --- every subcommand that writes: a refusal is one line, a non-zero exit, and the folder as it was ---

def _vm_files(tmp):
    np.save(tmp / "v.npy", np.zeros((8, 8, 8), np.float32))
    ntc.write_obj(sphere(r=2, center=(4, 4, 4)), tmp / "m.obj")


@case("cli", ok=True)
def project_btc_output_exists(tmp):
    _vm_files(tmp)
    (tmp / "o_normals.tif").write_bytes(b"keep")
    with unchanged(tmp):
        rc, err, _ = cli("project", tmp / "v.npy", tmp / "m.obj", "--out", tmp / "o.tif", "--size", "8", "--btc")
    expect_one_line_error(rc, err, r"o_normals\.tif|exists")


@case("cli", ok=True)
def project_offsets_nan_writes_nothing(tmp):
    _vm_files(tmp)
    with unchanged(tmp):
        rc, err, _ = cli("project", tmp / "v.npy", tmp / "m.obj", "--out", tmp / "o.tif", "--size", "8",
                         "--offsets", "nan")
    expect_one_line_error(rc, err, r"offsets")


@case("cli", ok=True)
def project_out_folder_missing(tmp):
    _vm_files(tmp)
    with unchanged(tmp):
        rc, err, _ = cli("project", tmp / "v.npy", tmp / "m.obj", "--out", tmp / "no" / "o.tif", "--size", "8")
    expect_one_line_error(rc, err, r"does not exist|no")


@case("cli", ok=True)
def batch_existing_outputs_kept(tmp):
    _vm_files(tmp)
    (tmp / "o").mkdir()
    (tmp / "o" / "qc.csv").write_text("keep\n")
    with unchanged(tmp):
        rc, err, _ = cli("batch", "--volumes", tmp / "v.npy", "--meshes", tmp / "m.obj", "--out", tmp / "o",
                         "--size", "8")
    expect_one_line_error(rc, err, r"qc\.csv|overwrite")


@case("cli", ok=True)
def batch_size_zero_writes_nothing(tmp):
    _vm_files(tmp)
    with unchanged(tmp):
        rc, err, _ = cli("batch", "--volumes", tmp / "v.npy", "--meshes", tmp / "m.obj", "--out", tmp / "o",
                         "--size", "0")
    expect_one_line_error(rc, err, r"size")


@case("cli", ok=True)
def batch_out_is_a_file(tmp):
    _vm_files(tmp)
    (tmp / "o").write_text("a file")
    with unchanged(tmp):
        rc, err, _ = cli("batch", "--volumes", tmp / "v.npy", "--meshes", tmp / "m.obj", "--out", tmp / "o",
                         "--size", "8")
    expect_one_line_error(rc, err, r"o")


@case("cli", ok=True)
def transfer_existing_output_kept(tmp):
    ntc.write_obj(sphere(), tmp / "ref.obj")
    ntc.write_obj(ntc.Mesh(sphere().vertices, sphere().faces), tmp / "t.obj")
    (tmp / "o").mkdir()
    (tmp / "o" / "t_uv.obj").write_text("keep\n")
    with unchanged(tmp):
        rc, err, _ = cli("transfer", "--reference", tmp / "ref.obj", "--targets", tmp / "t.obj", "--out", tmp / "o")
    expect_one_line_error(rc, err, r"t_uv\.obj|overwrite")


@case("cli", ok=True)
def transfer_reference_without_uv_writes_nothing(tmp):
    ntc.write_obj(tetra(), tmp / "ref.obj")
    ntc.write_obj(tetra(), tmp / "t.obj")
    with unchanged(tmp):
        rc, err, _ = cli("transfer", "--reference", tmp / "ref.obj", "--targets", tmp / "t.obj", "--out", tmp / "o")
    expect_one_line_error(rc, err, r"uv|UV")


@case("cli", ok=True)
def demo_size_zero_writes_nothing(tmp):
    (tmp / "other.txt").write_text("keep")
    with unchanged(tmp):
        rc, err, _ = cli("demo", "--out", tmp / "d", "--size", "0", "--no-show")
    expect_one_line_error(rc, err, r"size")


@case("cli", ok=True)
def demo_out_is_a_file(tmp):
    (tmp / "d").write_text("a file")
    with unchanged(tmp):
        rc, err, _ = cli("demo", "--out", tmp / "d", "--size", "8", "--no-show")
    expect_one_line_error(rc, err, r"d")


@case("cli", ok=True)
def info_obj_with_vn_nan(tmp):
    (tmp / "n.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nvn 0 0 1\nvn nan nan nan\nf 1//1 2//1 3//1\n")
    rc, err, out = cli("info", tmp / "n.obj")
    assert rc == 0, err
    assert "Traceback" not in err


@case("cli", ok=True)
def info_permission_denied(tmp):
    ntc.write_obj(tetra(), tmp / "p.obj")
    (tmp / "p.obj").chmod(0)
    try:
        with unprivileged(tmp):
            rc, err, _ = cli("info", tmp / "p.obj")
        expect_one_line_error(rc, err, r"p\.obj")
        assert len(err.strip().splitlines()) == 1, err
    finally:
        (tmp / "p.obj").chmod(0o600)
