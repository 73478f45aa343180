"""GUI tests under Xvfb: the whole pipeline through the dock widgets, and bad input.

Run with ``python -m pytest tests/napari -q`` (pytest-xvfb starts a virtual display; do not
set QT_QPA_PLATFORM=offscreen: it has no OpenGL).
"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.gui

from napari_tissue_cartography import datasets  # noqa: E402
from napari_tissue_cartography.io import read_obj  # noqa: E402
from napari_tissue_cartography._project import project_vertices  # noqa: E402
from napari_tissue_cartography.viewer._dock import step_widgets  # noqa: E402


def _widgets():
    """The step widgets, one module each (viewer/_<stage>_widget.py)."""
    return step_widgets()


def _names(viewer):
    return [lay.name for lay in viewer.layers]


def _plugin_dock(viewer, name):
    """The widget as a user opens it (Plugins menu): its viewer is napari's PublicOnlyProxy."""
    return viewer.window.add_plugin_dock_widget("napari-tissue-cartography", name)[1]


def test_pipeline_through_widgets(make_napari_viewer, wait_widget, errors, tmp_path):
    """load → segment/mesh → UV → project (+ texture) → shading → save, all through the widgets
    opened from the Plugins menu."""
    viewer = make_napari_viewer(show=True)

    load = _plugin_dock(viewer, "1 Load volume")
    load.open_sample()
    wait_widget(load)
    assert _names(viewer) == ["membrane", "nuclei"]
    for lay in viewer.layers:
        assert lay.data.shape == datasets.EMBRYO_SHAPE
        assert tuple(lay.scale) == datasets.EMBRYO_SPACING

    mesh_w = _plugin_dock(viewer, "3 Segment and mesh")
    mesh_w.layer.value = viewer.layers["membrane"]
    mesh_w.otsu.value = False
    mesh_w.threshold.value = 300.0  # the sheet's baseline (700) is above, the background (100) below
    mesh_w.surface_kind.value = "solid"
    mesh_w.preview()
    wait_widget(mesh_w)
    seg = viewer.layers["membrane segmentation"]
    assert type(seg).__name__ == "Labels" and seg.data.shape == datasets.EMBRYO_SHAPE
    assert tuple(seg.scale) == datasets.EMBRYO_SPACING
    # filled: the ellipsoid (4/3 π abc) plus the outer half of the ~5 µm thick sheet
    vox = np.prod(datasets.EMBRYO_SPACING)
    expected = 4 / 3 * np.pi * np.prod(datasets.EMBRYO_SEMI_AXES) / vox
    assert 1.0 < seg.data.astype(bool).sum() / expected < 1.35
    # the shell: the sheet itself, meshed in its middle
    mesh_w.surface_kind.value = "shell middle"
    mesh_w.edge_length.value = 3.0

    mesh_w.make_mesh()
    wait_widget(mesh_w)
    surf = viewer.layers["membrane surface"]
    verts = np.asarray(surf.data[0])
    r = np.sqrt((((verts - datasets.EMBRYO_CENTER) / datasets.EMBRYO_SEMI_AXES) ** 2).sum(1))
    # on the ellipsoid within about 1 µm (µm coordinates: the Surface overlays the Image layers)
    assert np.abs(r - 1).max() < 0.03
    q = surf.metadata["ntc_quality"]
    assert q["closed"] and q["genus"] == 0 and q["n_components"] == 1
    assert tuple(surf.scale) == (1.0, 1.0, 1.0)

    uv_w = _plugin_dock(viewer, "4 UV map")
    uv_w.surface.value = surf
    uv_w.method.value = "sphere"
    uv_w.axis.value = "Y (1)"
    uv_w.compute()
    wait_widget(uv_w)
    # updated in place: the same layer, still the widget's choice (not removed and re-added)
    assert viewer.layers["membrane surface"] is surf and uv_w.surface.value is surf
    mesh = surf.metadata["ntc_mesh"]
    assert mesh.has_uv
    dist = np.asarray(surf.vertex_values)
    assert dist.shape == (len(surf.data[0]),) and np.isfinite(dist).all()
    assert "flipped triangles: 0 of" in uv_w.quality.value  # in words (was the key n_flipped)

    proj_w = _plugin_dock(viewer, "5 Project")
    proj_w.channels.value = [viewer.layers["membrane"], viewer.layers["nuclei"]]
    proj_w.surface.value = surf
    proj_w.size.value = 128
    proj_w.offsets.value = "-2, 0, 2"
    proj_w.project()
    wait_widget(proj_w)
    assert errors() == []
    for ch in ("membrane", "nuclei"):
        lay = viewer.layers[f"projection {ch}"]
        assert lay.data.shape == (3, 1, 128, 128)  # (offset, one Z plane over the volume, H, W)
    assert viewer.layers["projection positions"].data.shape == (3, 128, 128)
    assert viewer.layers["projection normals"].data.shape == (3, 128, 128)
    proj = viewer.layers["projection membrane"].metadata["ntc_projection"]
    # the flat map sits beside the surface (µm), the layer axis in µm offsets, slider at 0 µm
    pl = viewer.layers["projection membrane"]
    assert pl.translate[3] > verts[:, 2].max() and tuple(pl.scale)[0] == 2.0 and pl.translate[0] == -2.0
    assert viewer.dims.point[0] == 0.0
    assert proj.data.shape == (2, 3, 128, 128)
    # coverage: the non-NaN fraction of the middle layer is the UV area of the map
    uv3 = np.zeros((len(mesh.uv), 3))
    uv3[:, :2] = mesh.uv
    a, b, c = (uv3[mesh.uv_faces[:, k]] for k in range(3))
    uv_area = 0.5 * np.abs(np.cross(b - a, c - a)[:, 2]).sum()
    finite = np.isfinite(viewer.layers["projection membrane"].data[1]).mean()
    assert abs(finite - uv_area) < 0.03, (finite, uv_area)

    # the texture on the 3D surface: vertices split at seams, one texcoord per vertex
    assert viewer.layers["membrane surface"] is surf  # textured in place
    assert surf.texture is not None and surf.texture.shape == (128, 128, 3)
    tc = np.asarray(surf.texcoords)
    assert tc.shape == (len(surf.data[0]), 2) and tc.min() >= 0 and tc.max() <= 1
    # orientation: the texture read at each vertex's (u, v) (row 0 is v = 1) is the membrane
    # intensity at that vertex (vertex shading needs no UV map)
    rows = np.clip(((1 - tc[:, 1]) * 128).astype(int), 0, 127)
    cols = np.clip((tc[:, 0] * 128).astype(int), 0, 127)
    tex_red = surf.texture[rows, cols, 0]  # magenta = membrane
    vol = datasets.synthetic_embryo()
    shaded = project_vertices(vol, mesh, offsets=(0.0,))[0, 0][surf.metadata["ntc_new_to_old"]]
    ok = np.isfinite(shaded) & (tex_red > 0)
    assert np.corrcoef(tex_red[ok], shaded[ok])[0, 1] > 0.5
    # ... and not with the rows upside down (v = 0 at row 0)
    flipped = surf.texture[np.clip((tc[:, 1] * 128).astype(int), 0, 127), cols, 0]
    assert abs(np.corrcoef(flipped[ok], shaded[ok])[0, 1]) < 0.25

    shade_w = _plugin_dock(viewer, "6 Vertex shading")
    shade_w.image.value = viewer.layers["membrane"]
    shade_w.surface.value = surf
    shade_w.offset.value = 2.0  # live: moving the slider runs the shading
    wait_widget(shade_w)
    sh = viewer.layers["membrane surface shading"]
    expect = project_vertices(vol, mesh, offsets=(2.0,))[0, 0]
    assert np.allclose(np.asarray(sh.vertex_values), np.nan_to_num(expect, nan=sh.contrast_limits[0]), atol=1e-3)
    shade_w.offset.value = -3.0
    wait_widget(shade_w)
    expect = project_vertices(vol, mesh, offsets=(-3.0,))[0, 0]
    assert np.allclose(np.asarray(sh.vertex_values), np.nan_to_num(expect, nan=sh.contrast_limits[0]), atol=1e-3)

    save_w = _plugin_dock(viewer, "7 Save")
    save_w.surface.value = surf
    save_w.projection.value = viewer.layers["projection membrane"]
    save_w.folder.value = tmp_path
    save_w.basename.value = "embryo"
    save_w.save()
    wait_widget(save_w)
    assert (tmp_path / "embryo.obj").exists() and (tmp_path / "embryo_session.json").exists()
    back = read_obj(tmp_path / "embryo.obj")
    assert back.n_faces == mesh.n_faces and back.has_uv
    assert np.allclose(back.uv[back.uv_faces], mesh.uv[mesh.uv_faces], atol=1e-5)
    assert any(p.endswith(".tif") for p in save_w.written)
    assert errors() == []


def test_mesh_widget_defaults_close_the_sample(make_napari_viewer, wait_widget, errors):
    """A new user presses Make mesh on the sample's membrane: Otsu, σ 2 µm, solid -> one closed
    genus-0 surface (σ 1 µm left the sheet's holes open: genus in the hundreds)."""
    from napari_tissue_cartography import viewer as scripting

    w = _widgets()
    viewer = make_napari_viewer()
    scripting.load_sample(viewer)
    mesh_w = w.MeshWidget(viewer)
    mesh_w.layer.value = viewer.layers["membrane"]
    assert mesh_w.otsu.value and mesh_w.sigma.value == 2.0 and mesh_w.surface_kind.value == "solid"
    assert not mesh_w.threshold.enabled  # unused under Otsu: greyed out
    mesh_w.make_mesh()
    wait_widget(mesh_w)
    assert errors() == []
    q = viewer.layers["membrane surface"].metadata["ntc_quality"]
    assert q["closed"] and q["genus"] == 0 and q["n_components"] == 1
    mesh_w.otsu.value = False
    assert mesh_w.threshold.enabled


def test_plugin_widgets_open_from_the_manifest(make_napari_viewer):
    viewer = make_napari_viewer()
    viewer.add_image(np.zeros((4, 5, 6)), name="vol")
    expect = {"1 Load volume": "LoadWidget", "3 Segment and mesh": "MeshWidget", "4 UV map": "UVWidget",
              "5 Project": "ProjectWidget", "6 Vertex shading": "ShadingWidget", "7 Save": "SaveWidget"}
    for name, cls in expect.items():
        dw, widget = viewer.window.add_plugin_dock_widget("napari-tissue-cartography", name)
        assert type(widget).__name__ == cls
        if cls == "MeshWidget":
            mesh_w = widget
    # the layer choices follow the viewer
    assert [lay.name for lay in mesh_w.layer.choices] == ["vol"]
    viewer.add_labels(np.zeros((4, 5, 6), np.uint8), name="mask")
    viewer.add_points(np.zeros((0, 3)), name="pts")
    assert [lay.name for lay in mesh_w.layer.choices] == ["vol", "mask"]


def test_wrong_layer_kinds(make_napari_viewer, wait_widget, errors):
    w = _widgets()
    viewer = make_napari_viewer()
    viewer.add_image(np.zeros((32, 32)), name="flat")  # a 2D image is not a volume
    n0 = len(viewer.layers)
    mesh_w = w.MeshWidget(viewer)
    mesh_w.layer.value = viewer.layers["flat"]
    assert mesh_w.make_mesh() is None
    assert any("2 dimensions" in e and "'flat'" in e for e in errors())
    # channels of different shapes
    viewer.add_image(np.zeros((4, 5, 6)), name="a")
    viewer.add_image(np.zeros((4, 5, 7)), name="b")
    viewer.add_surface((datasets.embryo_mesh().vertices, datasets.embryo_mesh().faces), name="plain")
    n0 = len(viewer.layers)
    proj_w = w.ProjectWidget(viewer)
    proj_w.channels.value = [viewer.layers["a"], viewer.layers["b"]]
    proj_w.surface.value = viewer.layers["plain"]
    assert proj_w.project() is None
    assert any("same (Z, Y, X) shape" in e for e in errors())
    assert len(viewer.layers) == n0
    # scripted: layers swapped (a Surface where Images go) is an InputError naming the kinds
    from napari_tissue_cartography import viewer as scripting
    from napari_tissue_cartography.types import InputError

    with pytest.raises(InputError, match="is a Surface layer; expected an Image"):
        scripting.project_to_layers(viewer, viewer.layers["plain"], viewer.layers["plain"])
    with pytest.raises(InputError, match="is an Image layer; expected a Surface"):
        scripting.compute_uv(viewer, viewer.layers["a"], method="sphere")
    assert viewer.window._qt_window is not None and len(viewer.layers) == n0
    # a translated image: read as if at 0 µm, the mesh would not overlay it; refused
    viewer.layers["a"].translate = (10.0, 0.0, 0.0)
    mesh_w.reset_choices()
    mesh_w.layer.value = viewer.layers["a"]
    assert mesh_w.make_mesh() is None
    assert any("'a' has translate (10.0, 0.0, 0.0)" in e for e in errors())
    with pytest.raises(InputError, match="translate"):
        scripting.shade_vertices(None, viewer.layers["a"], viewer.layers["plain"])
    # "import OBJ" with the file box left empty (FileEdit gives "."): asks for the file
    uv_w = w.UVWidget(viewer)
    uv_w.surface.value = viewer.layers["plain"]
    uv_w.method.value = "import OBJ"
    assert uv_w.compute() is None
    assert any("OBJ file: choose the OBJ file" in e for e in errors())
    assert len(viewer.layers) == n0


def test_mesh_without_uv_sent_to_projection(make_napari_viewer, errors):
    w = _widgets()
    viewer = make_napari_viewer()
    vol = datasets.synthetic_embryo()
    viewer.add_image(vol.data[0], name="membrane", scale=vol.spacing)
    m = datasets.embryo_mesh()
    viewer.add_surface((m.vertices, m.faces), name="no uv")  # plain Surface: no UV map
    n0 = _names(viewer)
    proj_w = w.ProjectWidget(viewer)
    proj_w.channels.value = [viewer.layers["membrane"]]
    proj_w.surface.value = viewer.layers["no uv"]
    assert proj_w.project() is None
    assert any("no UV map" in e for e in errors())
    assert _names(viewer) == n0
    assert viewer.layers["no uv"].texture is None


def test_error_inside_worker_is_a_notification(make_napari_viewer, wait_widget, errors):
    w = _widgets()
    viewer = make_napari_viewer()
    vol = datasets.synthetic_embryo()
    viewer.add_image(vol.data[0], name="membrane", scale=vol.spacing)
    mesh_w = w.MeshWidget(viewer)
    mesh_w.layer.value = viewer.layers["membrane"]
    mesh_w.otsu.value = False
    mesh_w.threshold.value = 1e6  # above every voxel: the segmentation is empty
    worker = mesh_w.make_mesh()
    assert worker is not None
    wait_widget(mesh_w)
    assert any("Segment and mesh failed" in e for e in errors())
    assert _names(viewer) == ["membrane"]
    assert mesh_w.mesh_button.enabled  # usable again


def test_cancel_leaves_nothing(make_napari_viewer, wait_widget, errors, qtbot):
    w = _widgets()
    viewer = make_napari_viewer()
    vol = datasets.synthetic_embryo()
    viewer.add_image(vol.data[0], name="membrane", scale=vol.spacing)
    from napari_tissue_cartography.viewer._layers import mesh_to_surface_tuple

    data, kw, _ = mesh_to_surface_tuple(datasets.embryo_mesh(), "embryo mesh")
    viewer.add_surface(data, **kw)
    proj_w = w.ProjectWidget(viewer)
    proj_w.channels.value = [viewer.layers["membrane"]]
    proj_w.surface.value = viewer.layers["embryo mesh"]
    proj_w.size.value = 512
    proj_w.offsets.value = "-4:4:1"
    worker = proj_w.project()
    aborted = []
    worker.aborted.connect(lambda: aborted.append(True))
    proj_w.cancel()
    wait_widget(proj_w)
    assert aborted == [True]
    assert _names(viewer) == ["membrane", "embryo mesh"]
    assert viewer.layers["embryo mesh"].texture is None
    assert errors() == []
    assert proj_w.project_button.enabled


def test_load_widget_reads_a_file_and_reports_a_bad_one(make_napari_viewer, wait_widget, errors, tmp_path):
    import tifffile

    w = _widgets()
    viewer = make_napari_viewer()
    zcyx = np.arange(5 * 2 * 6 * 7, dtype=np.uint16).reshape(5, 2, 6, 7)
    tifffile.imwrite(tmp_path / "plain.tif", zcyx)
    load = w.LoadWidget(viewer)
    load.path.value = tmp_path / "plain.tif"
    load.channel_axis.value = "1"
    load.use_spacing.value = True
    load.spacing_z.value = 3.0
    load.load()
    wait_widget(load)
    assert len(viewer.layers) == 2
    assert tuple(viewer.layers[0].scale) == (3.0, 1.0, 1.0)
    np.testing.assert_array_equal(viewer.layers[1].data, zcyx[:, 1])
    (tmp_path / "broken.tif").write_bytes(b"II*\x00not a tif")
    load.path.value = tmp_path / "broken.tif"
    load.channel_axis.value = "from file"
    load.load()
    wait_widget(load)
    assert any("Load volume failed" in e for e in errors())
    assert len(viewer.layers) == 2 and load.load_button.enabled


def test_load_widget_opens_a_time_lapse_tif(make_napari_viewer, wait_widget, errors, tmp_path):
    """A (T, Z, C, Y, X) hyperstack: a (T, Z, Y, X) layer per channel with a time slider, no error."""
    import tifffile

    w = _widgets()
    viewer = make_napari_viewer()
    tzcyx = np.arange(3 * 4 * 2 * 5 * 6, dtype=np.uint16).reshape(3, 4, 2, 5, 6)
    tifffile.imwrite(tmp_path / "movie.tif", tzcyx, imagej=True, resolution=(1, 1),
                     metadata={"axes": "TZCYX", "spacing": 2.0, "unit": "um"})
    load = w.LoadWidget(viewer)
    load.path.value = tmp_path / "movie.tif"
    load.load()
    wait_widget(load)
    assert errors() == [] and load._status.value == "Load volume: done"
    assert [lay.data.shape for lay in viewer.layers] == [(3, 4, 5, 6)] * 2
    assert tuple(viewer.layers[0].scale)[:2] == (1.0, 2.0)
    np.testing.assert_array_equal(np.asarray(viewer.layers[1].data), tzcyx[:, :, 1])
    assert viewer.dims.nsteps[0] == 3  # the time slider


def test_final_status_is_the_last_one_shown(make_napari_viewer, wait_widget, errors, qtbot, tmp_path):
    """A progress message that reaches the GUI thread after the step ended ("done", cancelled,
    failed) neither replaces the final status nor reaches on_message."""
    import time

    import tifffile

    from napari_tissue_cartography.viewer._worker import start_step
    from napari_tissue_cartography.types import InputError

    w = _widgets()
    viewer = make_napari_viewer()
    tifffile.imwrite(tmp_path / "plain.tif", np.zeros((5, 6, 7), np.uint16))
    load = w.LoadWidget(viewer)
    load.path.value = tmp_path / "plain.tif"
    worker = load.load()
    wait_widget(load)
    # the file has no calibration: "done", then the warning (also a notification)
    final = load._status.value
    assert final.splitlines()[0] == "Load volume: done" and "assuming 1 µm" in final.splitlines()[1]
    worker.yielded.emit("making layers")  # as delivered late by the worker thread
    assert load._status.value == final

    def slow():
        for k in range(200):
            time.sleep(0.01)
            yield f"frame {k + 1}/200"
        return []

    worker = load._run(slow, on_done=load._add, total=200)
    qtbot.waitUntil(lambda: "frame" in load._status.value, timeout=10_000)
    load.cancel()
    wait_widget(load)
    assert load._status.value == "Load volume: cancelled; nothing was added"
    worker.yielded.emit("frame 2/200")
    assert load._status.value == "Load volume: cancelled; nothing was added"

    def bad():
        yield "frame 1/3"
        raise InputError("frame 2: broken")

    worker = load._run(bad, on_done=load._add, total=3)
    wait_widget(load)
    assert load._status.value == "Load volume failed: frame 2: broken"
    worker.yielded.emit("frame 3/3")
    assert load._status.value == "Load volume failed: frame 2: broken"
    assert any("frame 2: broken" in e for e in errors())
    # the plumbing itself: no on_message after the step returned
    seen = []

    def quick():
        yield "frame 1/1"
        return 1

    worker = start_step(quick, on_done=lambda r: seen.append(("done", r)), what="quick", total=1,
                        on_message=lambda m: seen.append(m))
    qtbot.waitUntil(lambda: ("done", 1) in seen, timeout=10_000)
    worker.yielded.emit("frame 1/1")
    assert seen == ["frame 1/1", ("done", 1)]


def test_live_shading_notifies_an_error_once(make_napari_viewer, wait_widget, errors, monkeypatch):
    """Bad input while the offset slider moves: one notification per distinct problem, until the
    inputs change (or Shade is pressed), not one per slider step."""
    from napari_tissue_cartography import viewer as scripting
    from napari_tissue_cartography.viewer._layers import mesh_to_surface_tuple
    from napari_tissue_cartography.types import InputError

    w = _widgets()
    viewer = make_napari_viewer()
    viewer.add_image(np.zeros((8, 9), np.float32), name="flat")  # 2D: not a volume
    viewer.add_image(np.zeros((7, 9), np.float32), name="flat2")
    data, kw, _ = mesh_to_surface_tuple(datasets.embryo_mesh(), "embryo mesh")
    viewer.add_surface(data, **kw)
    shade_w = w.ShadingWidget(viewer)
    shade_w.surface.value = viewer.layers["embryo mesh"]
    shade_w.image.value = viewer.layers["flat"]
    for k in range(1, 6):  # five slider steps
        shade_w.offset.value = 0.5 * k
        wait_widget(shade_w)
    assert len(errors()) == 1 and "'flat' has 2 dimensions" in errors()[0]
    assert "has 2 dimensions" in shade_w._status.value
    shade_w.image.value = viewer.layers["flat2"]  # the inputs changed: the new problem is shown
    shade_w.offset.value = 3.5
    shade_w.offset.value = 4.0
    assert len(errors()) == 2 and "'flat2'" in errors()[1]
    shade_w.shade()  # pressing Shade reports the problem again
    assert len(errors()) == 3
    # an error inside the worker: the same rule
    vol = datasets.synthetic_embryo()
    viewer.add_image(vol.data[0], name="membrane", scale=vol.spacing)
    shade_w.image.value = viewer.layers["membrane"]

    def broken(*args, **kwargs):
        yield "sampling"
        raise InputError("sampling: broken")

    from napari_tissue_cartography.viewer import _steps

    monkeypatch.setattr(_steps, "shade_step", broken)
    for k in range(4):
        shade_w.offset.value = -1.0 - k
        wait_widget(shade_w)
    assert len(errors()) == 4 and "sampling: broken" in errors()[3]
    assert shade_w._status.value == "Vertex shading failed: sampling: broken"
    assert "embryo mesh shading" not in [lay.name for lay in viewer.layers]


def test_pick_on_surface_and_seam_from_points(make_napari_viewer, wait_widget, errors):
    """Clicking in 3D: the viewing ray meets the surface where the analytic ellipsoid says."""
    from napari_tissue_cartography import viewer as scripting
    from napari_tissue_cartography.viewer._layers import mesh_to_surface_tuple

    w = _widgets()
    viewer = make_napari_viewer()
    data, kw, _ = mesh_to_surface_tuple(datasets.embryo_mesh(), "embryo mesh")
    surf = viewer.add_surface(data, **kw)
    c, a = np.asarray(datasets.EMBRYO_CENTER), np.asarray(datasets.EMBRYO_SEMI_AXES)
    # looking down -X through the centre: the first hit is the +X side, x = c + a (mesh chords: ~0.1 %)
    p = scripting.pick_on_surface(surf, position=c, view_direction=(0.0, 0.0, -1.0))
    assert np.allclose(p[:2], c[:2]) and abs(p[2] - (c[2] + a[2])) < 0.1
    p = scripting.pick_on_surface(surf, position=c + [0, 0, 500], view_direction=(0.0, 0.0, 1.0))
    assert abs(p[2] - (c[2] - a[2])) < 0.1  # from the other side
    assert scripting.pick_on_surface(surf, position=c + [0, 500, 0], view_direction=(0.0, 0.0, 1.0)) is None

    uv_w = w.UVWidget(viewer)
    uv_w.surface.value = surf
    uv_w.method.value = "seam from points"
    pts = uv_w.add_points()
    assert viewer.dims.ndisplay == 3 and uv_w.points.value is pts
    pts.data = np.array([c - [0, a[1], 0], c + [0, 0, a[2]]])[:1]  # one point: too few
    assert uv_w.compute() is not None
    wait_widget(uv_w)
    assert any("at least 2 points" in e for e in errors())
    assert "ntc_uv_method" not in surf.metadata  # the failed attempt left the surface as it was
    assert "embryo mesh seam" not in viewer.layers
    pts.data = np.array([c - [0, a[1], 0], c + [0, 0, a[2]], c + [0, a[1], 0]])
    uv_w.compute()
    wait_widget(uv_w)
    seam = viewer.layers["embryo mesh seam"]
    # the seam runs pole to pole over the +X side: on the surface, through the middle point
    assert len(seam.data) > 10 and np.abs(seam.data[:, 0] - c[0]).max() < 2.0
    assert surf.metadata["ntc_uv_method"] == "seam from points" and surf.metadata["ntc_mesh"].has_uv
    assert surf.metadata["ntc_uv_quality"]["n_flipped"] == 0


# -- GUI words, channel names from the file, new names instead of overwriting ------------------


def _literals(path):
    """The string literals of a module (f-strings with "X" for their fields), docstrings left out."""
    import ast

    tree = ast.parse(path.read_text(encoding="utf-8"))
    docs = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Module)):
            doc = ast.get_docstring(node, clean=False)
            if doc:
                docs.add(doc)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.JoinedStr):
            out.append("".join(v.value if isinstance(v, ast.Constant) else "X" for v in node.values))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value not in docs:
            out.append(node.value)
    return out


def _library_hints():
    """Every string literal of the library that gives a "pass x=" hint."""
    import re
    from pathlib import Path

    import napari_tissue_cartography as ntc

    root = Path(ntc.__file__).parent
    return [(path.name, text) for path in sorted(root.rglob("*.py")) if path.name != "_worker.py"
            for text in _literals(path) if re.search(r"\bpass \w+=", text)]


def test_gui_words_cover_every_library_hint():
    """No message a widget shows tells the user to "pass x=" (Python): every hint of the library
    is reworded by gui_words (the messages are often split over several string literals, so the
    check is on each literal and on the hints joined with the literal after them)."""
    import re

    from napari_tissue_cartography.viewer._worker import error_message, gui_words

    hints = _library_hints()
    assert len(hints) >= 15  # spacing, overwrite, axes, t, dataset, split_labels, resume, ...
    for where, text in hints:
        out = gui_words(text)
        assert not re.search(r"\bpass \w+=", out), (where, text, out)
        assert "=True" not in out and "=None" not in out and "=False" not in out, (where, text, out)
    # the whole messages as they reach a widget
    from napari_tissue_cartography.errors import OutputExistsError

    for msg, want in [
        ("a.tif: file exists; pass overwrite=True to replace it", "tick 'overwrite' to replace it"),
        ("x.tif: no spacing in the file (pass spacing=(z, y, x) in µm to set it)", "tick 'override spacing'"),
        ("x.tif: 4D image of shape (2, 3, 4, 5) has no axis metadata (axes 'QQYX'), so its channel / z / time "
         "axes are ambiguous; pass axes= (a string such as 'ZCYX' or 'TZCYX', one letter per axis)",
         "ambiguous; choose the channel axis in Load volume"),
        ("out: o exists; pass resume=True to go on with it or overwrite=True", "tick 'overwrite'"),
    ]:
        shown = error_message(OutputExistsError(msg), "Save")
        assert want in shown and "pass " not in shown and "()" not in shown, shown
        assert shown.count("(") == shown.count(")"), shown
    # advice naming library functions becomes advice a napari user can follow
    from napari_tissue_cartography import InputError, Mesh
    from napari_tissue_cartography.pipeline import uv_map

    tet = Mesh(np.eye(4)[:, :3] * 10.0, np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]))
    try:
        uv_map(tet, "disk", solver="lscm")
    except InputError as exc:
        shown = error_message(exc, "UV map")
    else:  # pragma: no cover - the tetrahedron's winding is inconsistent
        raise AssertionError("inconsistent winding accepted")
    assert "winding is inconsistent" in shown and "ntc." not in shown and "Re-Orient" in shown, shown


def test_gui_messages_print_no_python():
    """The widgets' own messages (notifications, status lines) use GUI words: no "pass x=",
    no "overwrite=True", no code to type."""
    import re
    from pathlib import Path

    from napari_tissue_cartography import viewer as v

    here = Path(v.__file__).parent
    files = sorted(here.glob("_*widget.py")) + [here / n for n in ("_base.py", "_steps.py", "_api.py")]
    assert len(files) >= 10, files
    for path in files:
        name = path.name
        for text in _literals(path):
            assert not re.search(r"\bpass \w+=|\b\w+=(True|False|None)\b|viewer\.add_", text), (name, text)


def _write_channel_tifs(tmp_path):
    import tifffile

    rng = np.random.default_rng(0)
    zcyx = rng.integers(0, 1000, (5, 2, 16, 18)).astype(np.uint16)
    ij = tmp_path / "labels.tif"
    # ImageJ: one label per plane (channels fastest), the same names on every Z plane
    tifffile.imwrite(ij, zcyx, imagej=True, metadata={"axes": "ZCYX", "Labels": ["DAPI", "actin"] * 5,
                                                       "spacing": 2.0, "unit": "um"},
                     resolution=(2.0, 2.0))
    ome = tmp_path / "named.ome.tif"
    tifffile.imwrite(ome, zcyx, ome=True, metadata={"axes": "ZCYX", "Channel": {"Name": ["nuclei", "membrane"]},
                                                     "PhysicalSizeX": 0.5, "PhysicalSizeY": 0.5,
                                                     "PhysicalSizeZ": 2.0})
    slices = tmp_path / "slices.tif"  # per-plane labels that differ between planes: not channel names
    tifffile.imwrite(slices, zcyx, imagej=True, metadata={"axes": "ZCYX",
                                                           "Labels": [f"plane {k}" for k in range(10)]})
    return zcyx, ij, ome, slices


def test_channel_names_from_the_file(tmp_path):
    from napari_tissue_cartography.io import read_volume

    zcyx, ij, ome, slices = _write_channel_tifs(tmp_path)
    vol = read_volume(ij)
    assert vol.channel_names == ["DAPI", "actin"] and vol.shape == (2, 5, 16, 18)
    assert np.array_equal(vol.data[1], zcyx[:, 1])
    vol = read_volume(ome)
    assert vol.channel_names == ["nuclei", "membrane"]
    assert np.allclose(vol.spacing, (2.0, 0.5, 0.5))
    assert read_volume(slices).channel_names == ["channel 0", "channel 1"]


def test_load_widget_names_layers_after_the_file_channels(make_napari_viewer, wait_widget, errors, tmp_path):
    zcyx, ij, ome, slices = _write_channel_tifs(tmp_path)
    viewer = make_napari_viewer()
    load = _widgets().LoadWidget(viewer)
    for path in (ij, ome):
        load.path.value = path
        load.load()
        wait_widget(load)
    assert errors() == []
    assert _names(viewer) == ["DAPI", "actin", "nuclei", "membrane"]
    assert np.array_equal(viewer.layers["membrane"].data, zcyx[:, 1])
    assert viewer.layers["nuclei"].metadata["ntc_channel_name"] == "nuclei"


def test_project_and_segment_make_new_names_unless_in_place(make_napari_viewer, wait_widget, errors):
    """A second run does not replace the first run's layers: "projection 2 …", "… segmentation 2";
    with "replace the earlier result" ticked the layers are updated in place."""
    from napari_tissue_cartography.viewer._layers import add_layer_tuples, mesh_to_surface_tuple, volume_to_layer_tuples

    w = _widgets()
    viewer = make_napari_viewer()
    vol = datasets.synthetic_embryo()
    add_layer_tuples(viewer, volume_to_layer_tuples(vol))
    mesh = datasets.embryo_mesh()
    from napari_tissue_cartography.pipeline import uv_map

    mesh, _ = uv_map(mesh, "sphere", axis=1)
    add_layer_tuples(viewer, [mesh_to_surface_tuple(mesh, "embryo")])

    proj_w = w.ProjectWidget(viewer)
    proj_w.channels.value = [viewer.layers["membrane"]]
    proj_w.surface.value = viewer.layers["embryo"]
    proj_w.size.value = 32
    proj_w.texture.value = False
    proj_w.project()
    wait_widget(proj_w)
    first = viewer.layers["projection membrane"]
    proj_w.project()
    wait_widget(proj_w)
    assert viewer.layers["projection membrane"] is first
    for nm in ("projection 2 membrane", "projection 2 positions", "projection 2 normals"):
        assert nm in viewer.layers
    proj_w.in_place.value = True
    n = len(viewer.layers)
    proj_w.project()
    wait_widget(proj_w)
    assert len(viewer.layers) == n and viewer.layers["projection membrane"] is first

    mesh_w = w.MeshWidget(viewer)
    mesh_w.layer.value = viewer.layers["membrane"]
    mesh_w.otsu.value = False
    mesh_w.threshold.value = 300.0
    mesh_w.downsample.value = 2
    mesh_w.preview()
    wait_widget(mesh_w)
    seg = viewer.layers["membrane segmentation"]
    mesh_w.preview()
    wait_widget(mesh_w)
    assert viewer.layers["membrane segmentation"] is seg and "membrane segmentation 2" in viewer.layers
    mesh_w.in_place.value = True
    n = len(viewer.layers)
    mesh_w.preview()
    wait_widget(mesh_w)
    assert len(viewer.layers) == n and viewer.layers["membrane segmentation"] is seg
    assert errors() == []
