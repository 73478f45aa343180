"""Release metadata: the version, the changelog, the napari hub files, the PyPI metadata.

The built wheel itself (installed in a clean virtual environment, demo, GUI smoke test, the
sdist rebuilding the same wheel) is checked by scripts/check_release.sh in .ci/run.
"""

from __future__ import annotations

import re
import tomllib

import yaml

import napari_tissue_cartography as ntc
from _shared import REPO

PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))


def test_version_is_in_the_changelog():
    assert re.fullmatch(r"\d+\.\d+\.\d+(?:(?:a|b|rc)\d+)?", ntc.__version__), ntc.__version__
    text = (REPO / "CHANGELOG.md").read_text(encoding="utf-8")
    assert re.search(rf"^## {re.escape(ntc.__version__)}\b", text, re.M), "no CHANGELOG section for the version"
    assert "### First wave" in text and "### Second wave" in text


def test_napari_hub_config():
    cfg = yaml.safe_load((REPO / ".napari-hub" / "config.yml").read_text(encoding="utf-8"))
    assert 40 < len(cfg["summary"]) < 400
    assert cfg["labels"]["ontology"].startswith("EDAM-BIOIMAGING")
    assert len(cfg["labels"]["terms"]) >= 3
    urls = cfg["project_urls"]
    for key in ("Documentation", "Source Code", "Bug Tracker", "User Support"):
        assert urls[key].startswith("https://"), key
    # the same links as the PyPI metadata
    py_urls = PYPROJECT["project"]["urls"]
    for key in ("Documentation", "Source Code", "Bug Tracker"):
        assert urls[key] == py_urls[key], key


def test_napari_hub_description_images_exist():
    text = (REPO / ".napari-hub" / "DESCRIPTION.md").read_text(encoding="utf-8")
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(images) >= 3
    for url in images:
        # the hub shows the description outside the repository: absolute links to docs/images
        assert url.startswith("https://") and "/docs/images/" in url, url
        assert (REPO / "docs" / "images" / url.rsplit("/", 1)[1]).is_file(), url


def test_pypi_metadata():
    proj = PYPROJECT["project"]
    assert proj["readme"] == "README.md" and proj["requires-python"] == ">=3.11"
    assert proj["license"] == "BSD-3-Clause"
    assert "Framework :: napari" in proj["classifiers"]
    assert {"Documentation", "Source Code", "Bug Tracker", "Changelog"} <= set(proj["urls"])
    extras = proj["optional-dependencies"]
    assert any(d.startswith("mkdocs-material") for d in extras["docs"])
    assert any(d.startswith("mkdocstrings[python]") for d in extras["docs"])
    assert any(d.startswith("build") for d in extras["release"])
    assert proj["scripts"]["ntc"] == "napari_tissue_cartography.cli:main"
