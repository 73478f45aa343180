"""The wheel build hook compiles the C kernels outside the wheel's output folder and cleans up."""

import importlib.util
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_build_hook_leaves_only_the_wheel_in_the_output_folder(tmp_path):
    pytest.importorskip("hatchling")
    pytest.importorskip("setuptools")
    if not any(shutil.which(c) for c in ("cc", "gcc", "clang")):
        pytest.skip("no C compiler")
    spec = importlib.util.spec_from_file_location("_ntc_hatch_build", ROOT / "hatch_build.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    out = tmp_path / "dist"
    out.mkdir()
    hook = mod.CKernelsBuildHook(str(ROOT), {}, None, None, str(out), "wheel")
    build_data = {"force_include": {}}
    hook.initialize("standard", build_data)
    (lib, dest), = build_data["force_include"].items()
    assert Path(lib).is_file() and Path(lib).stat().st_size > 1000
    assert dest.startswith("napari_tissue_cartography/_ckernels") and not Path(lib).is_relative_to(out)
    hook.finalize("standard", build_data, str(out / "x.whl"))
    assert not Path(lib).exists()
    assert list(out.iterdir()) == []  # before: a stray _ckernels_build/ beside the wheel
