"""Smoke test of an INSTALLED wheel in napari (scripts/check_release.sh copies it to a temp dir).

Run with pytest under Xvfb, from a folder outside the checkout: the plugin must come from the
installed distribution, found through its npe2 manifest (entry point), not from sources.
"""

import sys
from pathlib import Path

import numpy as np

PLUGIN = "napari-tissue-cartography"


def test_installed_plugin_opens_its_dock_and_sample(make_napari_viewer):
    import napari_tissue_cartography as ntc
    import npe2

    # the package imported is the installed one (site-packages), not a checkout
    assert "site-packages" in Path(ntc.__file__).parts, ntc.__file__
    viewer = make_napari_viewer(show=True)
    # the plugin is found the way napari finds it: its entry point names the manifest
    pm = npe2.PluginManager.instance()
    if PLUGIN not in pm._manifests:
        pm.discover()
    manifest = pm.get_manifest(PLUGIN)
    assert manifest.package_metadata.version == ntc.__version__
    widgets = {w.display_name for w in manifest.contributions.widgets}
    assert {"Tissue cartography", "1 Load volume", "11 Distortion"} <= widgets
    dock, widget = viewer.window.add_plugin_dock_widget(PLUGIN, "Tissue cartography")
    assert type(widget).__name__ == "TissueCartographyWidget"
    assert "site-packages" in Path(sys.modules[type(widget).__module__].__file__).parts
    for attr in ("load", "mesh", "uv", "project", "shading", "save", "timelapse", "measure", "distortion"):
        assert getattr(widget, attr) is not None, attr

    layers = viewer.open_sample(PLUGIN, "embryo")
    names = sorted(lay.name for lay in layers)
    assert names == ["membrane", "nuclei"], names
    membrane = viewer.layers["membrane"]
    assert membrane.data.shape == (56, 128, 72)
    np.testing.assert_allclose(membrane.scale, (2.0, 1.5, 1.5))
    # the reader contribution: an OBJ written by the library opens as a Surface with its UV map
    path = Path.cwd() / "smoke_mesh.obj"
    ntc.write_obj(ntc.datasets.embryo_mesh(n_lat=8, n_lon=16), path, overwrite=True)
    (surface,) = viewer.open(str(path), plugin=PLUGIN)
    assert surface._type_string == "surface" and len(surface.data[0]) > 0
