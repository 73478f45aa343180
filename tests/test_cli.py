"""The ``ntc`` command line: exit codes and one-line errors."""

from __future__ import annotations

import os
from pathlib import Path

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


# --- ntc --version, ntc doctor ---------------------------------------------------------------


def test_version_flag(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"napari-tissue-cartography {ntc.__version__}"


def test_doctor_reports_every_field(capsys, monkeypatch):
    import json
    import os
    import platform
    from importlib import metadata

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["doctor", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["version"] == ntc.__version__
    assert info["cpu_count"] == os.cpu_count()
    assert info["platform"] == platform.platform()
    assert info["memory"]["total"] > 2**28  # bytes: at least 256 MiB
    pk = info["packages"]
    for name in ("numpy", "scipy", "numba", "napari", "npe2", "vispy", "qtpy"):
        assert pk[name] == metadata.version(name), name
    assert info["qt"]["binding"] in ("PyQt5", "PyQt6", "PySide2", "PySide6")
    assert info["opengl"] == {"status": "no display"}
    nc = info["numba_cache"]
    srcs = [p for p in Path(ntc.__file__).parent.rglob("*.py") if p.name != "_doctor.py"]
    assert nc["kernels"] == sum(p.read_text().count("@njit(cache=True") for p in srcs) > 0
    assert info["compiled_kernels"]["status"] == "ok" and "_ckernels" in info["compiled_kernels"]["path"]
    assert nc["cached"] >= 0 and nc["dirs"]
    assert Path(info["data"]["package"]) == Path(ntc.__file__).resolve().parent

    # the text form: one "name: value" line per fact
    assert main(["doctor"]) == 0
    text = capsys.readouterr().out
    for field in ("napari-tissue-cartography:", "python:", "platform:", "cpus:", "memory:",
                  "qt binding:", "opengl: no display", "numba cache:", "compiled projection kernels:", "shared data:",
                  "packages:"):
        assert field in text, field
    assert "  numpy" in text and metadata.version("numpy") in text


def test_doctor_counts_cached_kernels(tmp_path, monkeypatch):
    import numba.core.config as nconf

    from napari_tissue_cartography import _doctor

    monkeypatch.setattr(nconf, "CACHE_DIR", str(tmp_path))
    assert _doctor.numba_cache()["dir"] == str(tmp_path)
    deep = tmp_path / "some" / "mirrored" / "path"  # numba mirrors the source folder there
    deep.mkdir(parents=True)
    for name in ("_polyline._fill-38.py311.nbi", "_forest._bake-45.py311.nbi", "other.f-1.py311.nbi"):
        (deep / name).write_text("")
    nc = _doctor.numba_cache()
    in_tree = sum(len(list((Path(m).parent / "__pycache__").glob(f"{Path(m).stem}.*.nbi"))) for m in nc["modules"])
    assert nc["cached"] == 2 + in_tree


def test_doctor_opengl_under_a_display(monkeypatch):
    from napari_tissue_cartography import _doctor

    if not os.environ.get("DISPLAY"):
        pytest.skip("no X display (pytest-xvfb provides one in the test suite)")
    gl = _doctor.opengl()
    assert gl["status"] == "ok", gl
    major = int(gl["version"].split(".")[0])
    assert major >= 2 and gl["renderer"]
