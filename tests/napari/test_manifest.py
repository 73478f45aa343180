"""The napari manifest: valid for npe2, every command importable, contributions complete."""

from __future__ import annotations

from pathlib import Path

import pytest

npe2 = pytest.importorskip("npe2")

REPO = Path(__file__).resolve().parents[2]


def _manifest():
    from npe2 import PluginManifest

    return PluginManifest.from_file(REPO / "napari.yaml")


def test_manifest_valid_and_symlinked():
    pm = _manifest()  # parsing runs npe2's validation (raises on an invalid manifest)
    assert pm.name == "napari-tissue-cartography"
    assert pm.display_name == "Tissue Cartography"
    link = REPO / "src" / "napari_tissue_cartography" / "napari.yaml"
    assert link.is_symlink() and link.resolve() == (REPO / "napari.yaml").resolve()
    # the installed distribution's manifest is the same file
    installed = npe2.PluginManifest.from_distribution("napari-tissue-cartography")
    assert installed.name == pm.name
    assert {c.id for c in installed.contributions.commands} == {c.id for c in pm.contributions.commands}


def test_manifest_validates_with_imports():
    from npe2 import PluginManifest

    pm = _manifest()
    PluginManifest.validate_imports(pm)  # raises when a python_name does not import


def test_contributions_cover_every_stage():
    pm = _manifest()
    c = pm.contributions
    widget_names = {w.display_name for w in c.widgets}
    for stage in ("Load volume", "Segment and mesh", "UV map", "Project", "Vertex shading", "Save",
                  "Time-lapse", "Align and transfer", "Measure", "Distortion"):
        assert any(stage in n for n in widget_names), stage
    patterns = {p for r in c.readers for p in r.filename_patterns}
    assert {"*.obj", "*.h5"} <= patterns
    writer_types = {(tuple(w.layer_types), tuple(w.filename_extensions)) for w in c.writers}
    assert (("surface",), (".obj",)) in writer_types
    assert any(t == ("image",) and ".tif" in ext for t, ext in writer_types)
    assert {s.key for s in c.sample_data} == {"embryo", "embryo_mesh"}


def test_sample_data_layers():
    import numpy as np

    from napari_tissue_cartography import datasets
    from napari_tissue_cartography.viewer._sample import embryo_mesh_sample, embryo_sample

    img = embryo_sample()
    assert [t[1]["name"] for t in img] == ["membrane", "nuclei"]
    for data, kw, lt in img:
        assert lt == "image" and data.shape == datasets.EMBRYO_SHAPE and data.dtype == np.uint16
        assert kw["scale"] == datasets.EMBRYO_SPACING
    (verts, faces, values), kw, lt = embryo_mesh_sample()[0]
    assert lt == "surface" and "scale" not in kw  # vertices are µm already: scale 1
    mesh = kw["metadata"]["ntc_mesh"]
    assert mesh.has_uv and np.allclose(verts, mesh.vertices, atol=1e-4)
    # the mesh lies on the embryo's ellipsoid, inside the volume's extent
    r = np.sqrt((((verts - datasets.EMBRYO_CENTER) / datasets.EMBRYO_SEMI_AXES) ** 2).sum(1))
    assert np.allclose(r, 1, atol=1e-5)
    ext = (np.asarray(datasets.EMBRYO_SHAPE) - 1) * np.asarray(datasets.EMBRYO_SPACING)
    assert np.all(verts.min(0) >= 0) and np.all(verts.max(0) <= ext)
