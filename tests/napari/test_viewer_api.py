"""The public viewer API (napari_tissue_cartography.viewer): keyword-only parameters, layers
returned, projection_of, and a scripted session saved and replayed headless."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

pytestmark = pytest.mark.gui

import napari_tissue_cartography as ntc  # noqa: E402
from napari_tissue_cartography import viewer as ntv  # noqa: E402

PUBLIC = ["load_sample", "load_volume", "segment_preview", "mesh_volume", "compute_uv", "add_seam_points_layer",
          "project_to_layers", "shade_vertices", "save_results", "show_pipeline"]
# positional parameters allowed: the viewer and the layers (or the file / folder they act on)
POSITIONAL = {"load_sample": {"viewer"}, "load_volume": {"viewer", "path"}, "segment_preview": {"viewer", "layer"},
              "mesh_volume": {"viewer", "layer"}, "compute_uv": {"viewer", "surface_layer"},
              "add_seam_points_layer": {"viewer", "surface_layer"},
              "project_to_layers": {"viewer", "image_layers", "surface_layer"},
              "shade_vertices": {"viewer", "image_layer", "surface_layer"}, "save_results": {"folder"},
              "show_pipeline": {"viewer", "volume", "mesh", "projection"}}


def test_every_parameter_after_the_layers_is_keyword_only():
    for name in PUBLIC:
        sig = inspect.signature(getattr(ntv, name))
        pos = {p.name for p in sig.parameters.values() if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)}
        assert pos == POSITIONAL[name], (name, pos)
    assert set(PUBLIC) | {"projection_of", "pick_on_surface"} <= set(ntv.__all__)


def test_scripted_session_saved_and_replayed(make_napari_viewer, tmp_path):
    from napari_tissue_cartography.cli import main
    from napari_tissue_cartography.pipeline import replay_session

    viewer = make_napari_viewer()
    # a real file as the session's input: the sample's membrane channel as a calibrated tif
    import tifffile

    vol = ntc.datasets.synthetic_embryo()
    sp = tuple(float(s) for s in vol.spacing)
    tifffile.imwrite(tmp_path / "membrane.tif", np.asarray(vol.data[0]), imagej=True,
                     resolution=(1 / sp[2], 1 / sp[1]), metadata={"spacing": sp[0], "unit": "um", "axes": "ZYX"})
    (img,) = ntv.load_volume(viewer, tmp_path / "membrane.tif")
    assert img.name == "membrane" and np.allclose(img.scale, sp, rtol=1e-5)
    (surf,) = ntv.mesh_volume(viewer, img, sigma=2.0, smooth_iterations=5)
    assert type(surf).__name__ == "Surface"
    layers = ntv.compute_uv(viewer, surf, method="sphere")
    assert layers[0] is viewer.layers[surf.name]
    out = ntv.project_to_layers(viewer, img, surf, size=64, offsets=(-1, 0, 1))
    assert all(lay in viewer.layers for lay in out)
    proj = ntv.projection_of(out[0])
    assert isinstance(proj, ntc.Projection) and proj.data.shape == (1, 3, 64, 64)
    assert ntv.projection_of(img) is None
    with pytest.raises(TypeError):
        ntv.compute_uv(viewer, surf, "sphere")  # keyword-only

    paths = ntv.save_results(tmp_path / "saved", basename="embryo", surface_layer=viewer.layers[surf.name],
                             projection_layer=out[0])
    session = tmp_path / "saved" / "embryo_session.json"
    assert str(session) in paths
    from napari_tissue_cartography.io.session import read_session

    rec = read_session(session)
    steps = [s["step"] for s in rec["steps"]]
    assert steps == ["load_volume", "mesh_volume", "compute_uv", "project"]

    # headless replay redoes the same mesh and projection
    objs = replay_session(session)
    saved_mesh = ntc.read_obj(tmp_path / "saved" / "embryo.obj")
    m = objs[surf.name]
    np.testing.assert_allclose(m.vertices, saved_mesh.vertices, atol=1e-5)
    np.testing.assert_array_equal(m.faces, saved_mesh.faces)
    np.testing.assert_allclose(m.uv, saved_mesh.uv, atol=1e-6)
    p = objs[out[0].metadata["ntc_projection"].metadata.get("ntc_history")[-1]["name"]]
    np.testing.assert_allclose(p.data, proj.data, atol=1e-4, equal_nan=True)

    # and the command line writes it
    assert main(["replay", str(session), "--out", str(tmp_path / "replayed"), "--quiet"]) == 0
    assert (tmp_path / "replayed" / f"{surf.name.replace(' ', '_')}.obj").is_file()
    assert main(["replay", str(session), "--out", str(tmp_path / "replayed"), "--quiet"]) == 2  # no overwrite
