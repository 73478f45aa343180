"""The README's main command with a display: the textured surface beside the 2D projection."""

import numpy as np

from napari_tissue_cartography.demo import run_demo


def test_demo_shows_textured_surface_beside_the_projection(make_napari_viewer, tmp_path):
    from napari_tissue_cartography.viewer import show_pipeline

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


def test_texture_on_the_surface_is_not_a_mirror_of_the_map(make_napari_viewer):
    """As napari draws them, the texture seen from outside the surface and the flat map have
    the same handedness: a triangle that turns counter-clockwise on screen in the map (u right,
    v up) turns counter-clockwise on the surface too (the same cells in the same arrangement)."""
    import napari_tissue_cartography as ntc
    from napari_tissue_cartography import datasets
    from napari_tissue_cartography.viewer import show_pipeline
    from napari_tissue_cartography.mesh import face_normals

    vol, mesh = datasets.synthetic_embryo(), datasets.embryo_mesh(24, 48)
    viewer = make_napari_viewer(show=True)
    show_pipeline(viewer, vol, mesh, ntc.project(vol, mesh, 64))
    canvas = viewer.window._qt_viewer.canvas
    surf = next(lay for lay in viewer.layers if type(lay).__name__ == "Surface")
    flat = viewer.layers["map membrane"]

    def on_screen(layer, zyx):  # canvas pixels, y up
        tr = canvas.layer_to_visual[layer].node.get_transform("visual", "canvas")
        p = tr.map(np.asarray(zyx, float)[:, ::-1])
        return p[:, :2] / p[:, 3:4] * [1, -1]

    def turn(p, f):
        a, b, c = p[f[:, 0]], p[f[:, 1]], p[f[:, 2]]
        return np.sign((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])

    camera = viewer.scene.camera if hasattr(viewer, "scene") else viewer.camera  # napari >= 0.9: scene
    for angles in ((0.0, 0.0, 0.0), (-30.0, 30.0, 0.0), (20.0, -40.0, 10.0)):
        camera.angles = angles
        front = face_normals(mesh.vertices, mesh.faces) @ -np.asarray(camera.view_direction) > 0.3
        same = turn(on_screen(surf, mesh.vertices), mesh.faces) * turn(mesh.uv, mesh.uv_faces)
        # the map: pixel (row, col) = (0, 0), (0, W-1), (H-1, 0) are (u, v) = (0, 1), (1, 1), (0, 0)
        h, w = flat.data.shape[-2:]  # (L, 1, H, W): the displayed axes are (Z plane, H, W)
        corners = on_screen(flat, [[0, 0, 0], [0, 0, w - 1], [0, h - 1, 0]])
        map_turn = turn(corners, np.array([[0, 1, 2]]))[0] * turn(np.array([[0, 1], [1, 1], [0, 0.0]]),
                                                                    np.array([[0, 1, 2]]))[0]
        assert front.sum() > 100
        assert np.all(same[front] == map_turn), angles
