"""The README's main command: the whole pipeline on the synthetic embryo, headless."""

import json

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography.cli import main
from napari_tissue_cartography.datasets import EMBRYO_CENTER, EMBRYO_SEMI_AXES


def test_demo_command_writes_the_pipeline_outputs(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--size", "256", "--no-show"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for name in ("embryo_mesh_uv.obj", "embryo_projection.tif", "embryo_projection.json",
                 "embryo_projection_positions.tif", "nuclei_measurements.csv"):
        assert (out / name).is_file(), name
    assert summary["projection_shape_clhw"] == [2, 5, 256, 256]
    assert summary["uv_flipped_triangles"] == 0
    # the distortion-corrected area of the projection is the mesh's area
    assert summary["projection_area_um2"] == pytest.approx(summary["mesh_area_um2"], rel=0.02)
    assert summary["n_nuclei"] > 50

    mesh = ntc.read_obj(out / "embryo_mesh_uv.obj")
    assert mesh.has_uv and mesh.n_faces == summary["mesh_faces"]
    q = ntc.mesh_quality(mesh)
    assert q["genus"] == 0 and q["closed"]
    # the surface sits in the middle of the sheet, on the analytic ellipsoid
    c, a = np.asarray(EMBRYO_CENTER), np.asarray(EMBRYO_SEMI_AXES)
    d = (np.sqrt((((mesh.vertices - c) / a) ** 2).sum(1)) - 1) * a.mean()
    assert abs(d.mean()) < 0.75 and d.std() < 1.0


def test_cli_reports_bad_input_with_exit_status_2(tmp_path, capsys):
    assert main(["project", str(tmp_path / "missing.tif"), str(tmp_path / "m.obj"), "--out", str(tmp_path / "p.tif")]) == 2
    err = capsys.readouterr().err
    assert "missing.tif" in err
