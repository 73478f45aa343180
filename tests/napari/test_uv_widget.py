"""The UV widget with several seams: picking on the surface, the live seam paths, solver and
boundary choices, the checker preview, the map beside the surface; screenshots for
docs/widgets/uv.md (written there with NTC_DOCS_SCREENSHOTS=1)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from _uv_meshes import three_fingers

DOCS_IMAGES = Path(__file__).resolve().parents[2] / "docs" / "images"


def _click(lay, surf, target):
    """What a click on the surface over ``target`` (µm) does: the ray from outside, through the
    point, towards the centre, meets the surface there; the seam layer gets the hit."""
    from napari_tissue_cartography.viewer import pick_on_surface

    target = np.asarray(target, float)
    d = -target / np.linalg.norm(target)
    p = pick_on_surface(surf, position=target - 100 * d, view_direction=d)
    assert p is not None
    lay.add(lay.world_to_data(p))
    return p


def _shot(viewer, qtbot, out, name):
    from napari._qt.dialogs.qt_notification import NapariQtNotification

    for toast in viewer.window._qt_window.findChildren(NapariQtNotification):
        toast.close()
    qtbot.wait(300)
    shot = viewer.screenshot(canvas_only=False, flash=False)
    from skimage.io import imsave

    imsave(out / name, shot, check_contrast=False)
    assert shot[..., :3].std() > 5
    return shot


@pytest.fixture
def fingers_viewer(make_napari_viewer):
    from napari_tissue_cartography.viewer._layers import mesh_to_surface_tuple
    from napari_tissue_cartography.viewer._uv_widget import UVWidget

    viewer = make_napari_viewer(show=True)
    mesh, tips = three_fingers()
    from napari_tissue_cartography.mesh import signed_volume

    assert signed_volume(mesh.vertices, mesh.faces) > 0  # outward: the seam paths are lifted to the outside
    data, kw, _ = mesh_to_surface_tuple(mesh, "fingers")
    surf = viewer.add_surface(data, **kw)
    w = UVWidget(viewer)
    viewer.window.add_dock_widget(w, name="4 UV map", area="right")
    viewer.window._qt_window.resize(1500, 950)
    w.surface.value = surf
    w.method.value = "seam from points"
    return viewer, w, surf, tips


def test_uv_widget_several_seams_checker_and_map(fingers_viewer, wait_widget, errors, qtbot, tmp_path):
    viewer, w, surf, tips = fingers_viewer
    out = DOCS_IMAGES if os.environ.get("NTC_DOCS_SCREENSHOTS") == "1" else tmp_path
    out.mkdir(parents=True, exist_ok=True)
    assert w.solver.visible and w.boundary.visible and w.seams.visible
    assert w.solver.value == "lscm" and w.boundary.value == "free"

    # seam 1 through the tips of fingers 0 and 1, over the top of the body
    s1 = w.add_seam()
    assert viewer.dims.ndisplay == 3 and w.points.value is s1 and s1.metadata["ntc_seam_id"] == 0
    for t in (tips[0], [20.0, 0.0, 0.0], tips[1]):
        _click(s1, surf, t)
    # seam 2 from the tip of finger 2 towards the top: joined onto seam 1
    s2 = w.add_seam()
    assert s2.metadata["ntc_seam_id"] == 1 and s2.name == "fingers seam 2"
    for t in (tips[2], [16.0, -6.0, -6.0]):
        _click(s2, surf, t)
    assert w.chosen_seams() == [s1, s2]
    paths = viewer.layers["fingers seam paths"]
    assert paths.metadata["ntc_seam_paths"] == 2 and len(paths.data) > 20
    # the live paths run on the surface (lifted by 0.5 % of the diagonal along the normals)
    from napari_tissue_cartography.viewer._layers import surface_to_mesh
    from scipy.spatial import cKDTree

    mesh = surface_to_mesh(surf)
    ext = np.linalg.norm(np.ptp(mesh.vertices, axis=0))
    d, _ = cKDTree(mesh.vertices).query(paths.data[:, 0])
    assert np.allclose(d, 0.005 * ext, rtol=1e-3)
    # the two seams in their colours
    cols = np.unique(np.round(paths.edge_color, 3), axis=0)
    assert len(cols) == 2
    assert "2 seam paths shown (joined into one cut)" in w._status.value

    w.compute()
    wait_widget(w)
    assert not errors(), errors()
    q = surf.metadata["ntc_uv_quality"]
    assert q["n_flipped"] == 0 and q["conformal_p95"] <= 1.2 and q["n_uv_boundary_loops"] == 1
    assert surf.metadata["ntc_uv_seams"] == 2 and surf.metadata["ntc_uv_solver"] == "lscm"
    assert surf.metadata["ntc_uv_boundary"] == "free"
    assert "2 seams, LSCM, free boundary" in w.quality.value
    assert "flipped triangles: 0 of 5120" in w.quality.value and "good: no folds" in w.quality.value
    # the map beside the surface: the UV triangles, to the right (+X) of the surface, same quality numbers
    uvmap = viewer.layers["fingers UV map"]
    assert uvmap.metadata["ntc_uv_quality"]["n_flipped"] == 0
    assert uvmap.metadata["ntc_uv_quality"]["conformal_p95"] == pytest.approx(q["conformal_p95"])
    assert uvmap.data[0][:, 2].min() > mesh.vertices[:, 2].max()
    assert len(uvmap.data[1]) == 5120
    uvseams = viewer.layers["fingers UV seams"]
    n_edges = len(viewer.layers["fingers seam paths"].data)
    assert uvseams.metadata["ntc_seam_paths"] == 2 and len(uvseams.data) == 4 * n_edges  # 2 sides x 2 faces of the plane
    # the seams on the map lie on its boundary: each segment end is a UV boundary vertex
    from napari_tissue_cartography.mesh import boundary_loops

    out_mesh = surf.metadata["ntc_mesh"]
    bnd = np.unique(np.concatenate(boundary_loops(out_mesh.uv_faces)))
    bverts = uvmap.data[0][bnd]
    d, _ = cKDTree(bverts[:, 1:]).query(uvseams.data[:, 0, 1:])
    assert d.max() < 1e-3
    # the whole scene (surface and map) is in view
    lo = np.minimum(mesh.vertices.min(0), uvmap.data[0].min(0))
    hi = np.maximum(mesh.vertices.max(0), uvmap.data[0].max(0))
    assert np.allclose(viewer.camera.center, (lo + hi) / 2, atol=0.05 * np.linalg.norm(hi - lo))
    _shot(viewer, qtbot, out, "uv_seams.png")

    # checker preview on the surface and on the map
    w.checker.value = True
    assert surf.texture is not None and surf.texture.shape == (512, 512, 3)
    assert surf.metadata["ntc_uv_checker"] is True and uvmap.texture is not None
    assert surf.metadata["ntc_mesh"].has_uv and surf.metadata["ntc_uv_quality"]["n_flipped"] == 0
    # the checker layer still gives the same mesh back (split at the seams for the texture)
    back = surface_to_mesh(surf)
    assert np.array_equal(back.faces, out_mesh.faces) and np.array_equal(back.uv_faces, out_mesh.uv_faces)
    _shot(viewer, qtbot, out, "uv_checker.png")
    w.checker.value = False
    assert surf.texture is None and uvmap.texture is None

    # editing a seam's points updates its path: seam 2 cut back to one point drops out of the preview
    kept = np.array(s2.data)
    s2.data = kept[:1]
    assert viewer.layers["fingers seam paths"].metadata["ntc_seam_paths"] == 1
    s2.data = kept
    assert viewer.layers["fingers seam paths"].metadata["ntc_seam_paths"] == 2

    # remove seam 2: one seam left in the preview
    w.points.value = s2
    w.remove_seam()
    assert s2 not in viewer.layers and w.chosen_seams() == [s1]
    assert viewer.layers["fingers seam paths"].metadata["ntc_seam_paths"] == 1


def test_uv_widget_bad_choices_are_notifications(fingers_viewer, wait_widget, errors):
    viewer, w, surf, tips = fingers_viewer
    # no seam yet
    assert w.compute() is None
    assert any("add a seam" in e for e in errors())
    s1 = w.add_seam()
    for t in (tips[0], tips[1]):
        _click(s1, surf, t)
    s2 = w.add_seam()
    for t in (tips[2], [20.0, 0.0, 0.0]):
        _click(s2, surf, t)
    # harmonic needs a fixed boundary
    w.solver.value, w.boundary.value = "harmonic", "free"
    w.compute()
    wait_widget(w)
    assert any("fixed boundary" in e for e in errors())
    assert "ntc_uv_method" not in surf.metadata and "fingers UV map" not in viewer.layers
    # seams left apart: an annulus, not a disk, said in words
    w.solver.value, w.boundary.value = "slim", "square"
    w.join.value = False
    w.compute()
    wait_widget(w)
    assert any("does not give a disk" in e and "2 separate group" in e for e in errors())
    assert "ntc_uv_method" not in surf.metadata
    # joined, SLIM on a square: done, flip-free
    w.join.value = True
    w.compute()
    wait_widget(w)
    q = surf.metadata["ntc_uv_quality"]
    assert q["n_flipped"] == 0 and surf.metadata["ntc_uv_boundary"] == "square"
    assert "SLIM, square boundary" in w.quality.value
    assert viewer.layers["fingers UV seams"].visible and viewer.layers["fingers seam paths"].visible
    # a method without a disk solver hides the choices and ignores them; the earlier cut's layers are hidden
    w.method.value = "sphere"
    assert not w.solver.visible and not w.seams.visible
    w.compute()
    wait_widget(w)
    assert surf.metadata["ntc_uv_method"] == "sphere" and surf.metadata["ntc_uv_seams"] == 0
    assert "ntc_uv_solver" not in surf.metadata and "ntc_uv_boundary" not in surf.metadata
    assert not viewer.layers["fingers UV seams"].visible and not viewer.layers["fingers seam paths"].visible
    assert viewer.layers["fingers UV map"].visible  # the sphere map, beside
    assert viewer.layers["fingers UV map"].metadata["ntc_uv_quality"]["n_faces"] == 5120
    # back to the seams: their layers show again
    w.method.value = "seam from points"
    w.compute()
    wait_widget(w)
    assert viewer.layers["fingers UV seams"].visible and viewer.layers["fingers seam paths"].visible
    assert surf.metadata["ntc_uv_seams"] == 2
