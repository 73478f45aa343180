"""The README's main command with a display: the textured surface beside the 2D projection."""

import numpy as np

from napari_tissue_cartography.demo import run_demo


def test_demo_shows_textured_surface_beside_the_projection(make_napari_viewer, tmp_path):
    from napari_tissue_cartography._napari.scripting import show_pipeline

    res = run_demo(tmp_path / "demo", size=128, verbose=False)
    viewer = make_napari_viewer(show=True)
    show_pipeline(viewer, res["volume"], res["mesh"], res["projection"])
    kinds = {lay.name: type(lay).__name__ for lay in viewer.layers}
    surfaces = [lay for lay in viewer.layers if type(lay).__name__ == "Surface"]
    assert len(surfaces) == 1
    surf = surfaces[0]
    assert surf.texture is not None and surf.texcoords is not None
    assert len(surf.texcoords) == len(surf.data[0])  # vertices split at the seams
    maps = [lay for lay in viewer.layers if lay.name.startswith("map")]
    assert len(maps) == 2, kinds  # one flat map per channel
    for m in maps:
        assert m.data.shape[-2:] == (128, 128)
        assert 0.3 < np.isfinite(np.asarray(m.data)).mean() < 0.6
    # the map lies beside the surface, not on top of it
    s_hi = np.asarray(surf.extent.world)[1]
    m_lo = np.asarray(maps[0].extent.world)[0]
    assert m_lo[-1] > s_hi[-1]
    assert viewer.dims.ndisplay == 3
    shot = viewer.screenshot(canvas_only=True, flash=False)
    assert shot[..., :3].std() > 5  # something is drawn (a hidden viewer gives black)
