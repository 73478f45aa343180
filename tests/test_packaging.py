"""The wheel carries the napari manifest and the metadata the napari hub needs."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    pytest.importorskip("hatchling")
    out = tmp_path_factory.mktemp("wheel")
    r = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(out), str(REPO)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    (whl,) = out.glob("napari_tissue_cartography-*.whl")
    return whl


def test_wheel_has_manifest_entry_point_and_classifiers(wheel):
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        assert "napari_tissue_cartography/napari.yaml" in names
        manifest = z.read("napari_tissue_cartography/napari.yaml").decode()
        assert manifest == (REPO / "napari.yaml").read_text()
        meta_name = next(n for n in names if n.endswith(".dist-info/METADATA"))
        meta = z.read(meta_name).decode()
        ep = z.read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    assert "Classifier: Framework :: napari" in meta
    assert "License-Expression: BSD-3-Clause" in meta or "License: BSD-3-Clause" in meta
    assert "Requires-Python: >=3.11" in meta
    assert "napari-tissue-cartography = napari_tissue_cartography:napari.yaml" in ep
    # the core package must not pin a Qt binding; only extras may
    for line in meta.splitlines():
        if line.startswith("Requires-Dist:") and "extra ==" not in line:
            assert not any(q in line.lower() for q in ("pyqt", "pyside", "[pyqt")), line


def test_manifest_symlink_is_tracked():
    link = REPO / "src" / "napari_tissue_cartography" / "napari.yaml"
    assert link.is_symlink() and link.resolve() == (REPO / "napari.yaml").resolve()


def test_wheel_carries_the_compiled_kernels(wheel):
    """The projection's C kernels are built into the wheel, which is tagged for its platform."""
    import importlib.machinery

    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        tag = z.read(next(n for n in names if n.endswith(".dist-info/WHEEL"))).decode()
    libs = [n for n in names if n.startswith("napari_tissue_cartography/_ckernels.")
            and any(n.endswith(s) for s in importlib.machinery.EXTENSION_SUFFIXES)]
    assert len(libs) == 1, names
    assert "Root-Is-Purelib: false" in tag and "-none-any" not in tag, tag
