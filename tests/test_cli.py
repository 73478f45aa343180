"""The ``ntc`` command line: exit codes and one-line errors."""

from __future__ import annotations

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography.cli import main


@pytest.fixture
def files(tmp_path):
    vol = tmp_path / "vol.tif"
    import tifffile

    tifffile.imwrite(vol, np.zeros((4, 5, 6), np.float32), imagej=True, resolution=(1.0, 1.0),
                     metadata={"spacing": 1.0, "unit": "um", "axes": "ZYX"})
    mesh = tmp_path / "mesh.obj"
    ntc.write_obj(ntc.uv_spherical(ntc.datasets.ellipsoid_mesh(center=(2, 2, 3), semi_axes=(1.5, 1.5, 1.5), n_lat=8, n_lon=16)), mesh)
    return vol, mesh


def test_os_error_is_one_line_and_exit_2(files, tmp_path, capsys):
    vol, mesh = files
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    # writing under a regular file: NotADirectoryError (an OSError) must not print a traceback
    rc = main(["project", str(vol), str(mesh), "--size", "8", "--out", str(blocker / "out.tif")])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("ntc project: error: ") and "Traceback" not in err
    assert len(err.splitlines()) == 1 and "a_file" in err


def test_missing_input_names_the_file(tmp_path, capsys):
    rc = main(["info", str(tmp_path / "nope.obj")])
    err = capsys.readouterr().err
    assert rc == 2 and "nope.obj" in err and "Traceback" not in err


def test_project_writes_and_exit_0(files, tmp_path, capsys):
    vol, mesh = files
    rc = main(["project", str(vol), str(mesh), "--size", "8", "--out", str(tmp_path / "p.tif")])
    assert rc == 0 and (tmp_path / "p.tif").is_file()
