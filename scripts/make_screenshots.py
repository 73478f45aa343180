"""Make the documentation screenshots: run every widget on the sample and save the window.

Needs a display with OpenGL; on a headless machine use Xvfb::

    xvfb-run -a python scripts/make_screenshots.py

(QT_QPA_PLATFORM=offscreen has no OpenGL: the canvas would be black.) Writes one PNG per
widget result into ``docs/images/`` (or the folder given as the first argument).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

OUT = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "docs" / "images"
SIZE = (1260, 860)  # fits the default xvfb-run screen (1280x1024)


def main() -> None:
    import napari
    from qtpy.QtWidgets import QApplication

    from napari_tissue_cartography import datasets
    from napari_tissue_cartography.viewer._dock import step_widgets
    from napari_tissue_cartography import viewer as scripting

    w = step_widgets()
    OUT.mkdir(parents=True, exist_ok=True)

    def settle(n: int = 30):
        for _ in range(n):
            app.processEvents()
            time.sleep(0.01)

    def wait(widget, timeout: float = 120.0):
        t0 = time.time()
        while widget.worker is not None:
            app.processEvents()
            time.sleep(0.02)
            if time.time() - t0 > timeout:
                raise RuntimeError(f"{type(widget).__name__}: step did not finish in {timeout} s")
        settle()

    viewer = napari.Viewer(show=True, title="napari-tissue-cartography")
    app = QApplication.instance()
    viewer.window._qt_window.resize(*SIZE)
    from napari_tissue_cartography.viewer._dock import TissueCartographyWidget

    # the one "Tissue cartography" dock; each screenshot shows the stage's page open
    main_dock = TissueCartographyWidget(viewer)
    docks = [viewer.window.add_dock_widget(main_dock, name="Tissue cartography", area="right")]

    def dock(attr):
        widget = main_dock.show_stage(attr)
        settle()
        return widget

    def shot(name: str):
        settle(40)
        path = OUT / f"{name}.png"
        viewer.screenshot(str(path), canvas_only=False, flash=False)
        print("wrote", path)

    def show_only(*names):
        for lay in viewer.layers:
            lay.visible = lay.name in names
        # the layer controls show the first of them (not a hidden layer selected last)
        viewer.layers.selection.active = viewer.layers[names[0]]

    camera = viewer.scene.camera if hasattr(viewer, "scene") else viewer.camera

    def view3d(angles=(-30.0, 30.0, 0.0), on=()):
        """3D view at ``angles``, framed on the layers ``on`` (default: everything)."""
        viewer.dims.ndisplay = 3
        viewer.reset_view()
        camera.angles = angles
        if on:
            frame(*on)

    def frame(*layers):
        # reset_view fits every layer, hidden ones too; zoom onto these
        ext_all = np.ptp(np.asarray(viewer.layers.extent.world), axis=0)
        lo = np.min([np.asarray(lay.extent.world)[0][-3:] for lay in layers], axis=0)  # (Z, Y, X)
        hi = np.max([np.asarray(lay.extent.world)[1][-3:] for lay in layers], axis=0)
        ext = hi - lo
        center = tuple(lo + ext / 2)
        camera.center = center[-2:] if viewer.dims.ndisplay == 2 else center
        camera.zoom = camera.zoom * 0.9 * float(ext_all[-2:].max() / ext[-2:].max())

    # 1. load ----------------------------------------------------------------------------
    load = dock("load")
    load.open_sample()
    wait(load)
    viewer.dims.ndisplay = 2
    viewer.dims.set_point(0, 55.0)  # the embryo's centre plane, µm
    viewer.reset_view()
    shot("load_widget")

    # 2. segment and mesh ----------------------------------------------------------------
    mesh_w = dock("mesh")
    mesh_w.layer.value = viewer.layers["membrane"]  # Otsu, σ 2 µm: the defaults
    mesh_w.surface_kind.value = "shell middle"
    mesh_w.edge_length.value = 3.0
    mesh_w.preview()
    wait(mesh_w)
    shot("segment_preview")
    mesh_w.make_mesh()
    wait(mesh_w)
    surf = viewer.layers["membrane surface"]
    viewer.layers["membrane segmentation"].visible = False
    viewer.layers["nuclei"].visible = False
    viewer.layers["membrane"].opacity = 0.6
    view3d(on=(surf,))
    shot("mesh_widget")

    # 3. UV map: a seam through points picked at the two poles (long axis Y) ---------------
    uv_w = dock("uv")
    uv_w.surface.value = surf
    uv_w.method.value = "seam from points"
    pts_layer = uv_w.add_points()
    c, a = np.asarray(datasets.EMBRYO_CENTER), np.asarray(datasets.EMBRYO_SEMI_AXES)
    # three points from pole to pole along the side facing the camera
    pts_layer.data = np.array([c - [0, a[1], 0], c + [0, 0, a[2]], c + [0, a[1], 0]])
    pts_layer.mode = "pan_zoom"
    uv_w.compute()
    wait(uv_w)
    show_only("membrane surface", pts_layer.name, "membrane surface seam paths")
    view3d(on=(surf,))
    shot("uv_widget")
    # the tutorial continues with the cylinder map about the long axis (few distortions)
    uv_w.method.value = "cylinder"
    uv_w.axis.value = "Y (1)"
    uv_w.compute()
    wait(uv_w)
    show_only("membrane surface")
    shot("uv_widget_cylinder")

    # 4. project -------------------------------------------------------------------------
    proj_w = dock("project")
    proj_w.channels.value = [viewer.layers["membrane"], viewer.layers["nuclei"]]
    proj_w.surface.value = surf
    proj_w.size.value = 512
    proj_w.offsets.value = "-4:4:2"
    proj_w.project()
    wait(proj_w)
    show_only("membrane surface", "projection membrane", "projection nuclei")
    # looking down Z: the surface and its map side by side
    view3d(angles=(0.0, 0.0, 0.0), on=(surf, viewer.layers["projection membrane"]))
    shot("project_widget")
    # the 2D projection: channels as colours, the layer (offset) as a slider
    show_only("projection membrane", "projection nuclei")
    viewer.dims.ndisplay = 2
    viewer.dims.set_point(0, 0.0)  # the layer axis is in µm offsets: 0 µm
    viewer.reset_view()
    frame(viewer.layers["projection membrane"])
    shot("projection_2d")
    # the map beside the volume in 2D, the volume's Z slider in the middle: both visible
    for name in ("membrane", "projection membrane", "projection nuclei"):
        viewer.layers[name].visible = True
    viewer.dims.set_point(viewer.dims.ndim - 3, 55.0)
    viewer.reset_view()
    shot("projection_with_volume_2d")

    # 5. vertex shading --------------------------------------------------------------------
    shade_w = dock("shading")
    shade_w.image.value = viewer.layers["nuclei"]
    shade_w.surface.value = surf
    shade_w.offset.value = -2.0  # the nuclei sit 2 µm inside the sheet
    wait(shade_w)
    show_only("membrane surface shading")
    view3d(on=(surf,))
    shot("shading_widget")

    # 6. save ------------------------------------------------------------------------------
    import tempfile

    save_w = dock("save")
    save_w.surface.value = surf
    save_w.projection.value = viewer.layers["projection membrane"]
    tmp = tempfile.mkdtemp(prefix="ntc_screens_")
    save_w.folder.value = tmp
    save_w.basename.value = "embryo"
    save_w.save()
    wait(save_w)
    show_only("membrane surface")
    shot("save_widget")

    # the demo view: textured surface beside its flat map --------------------------------
    from napari._qt.dialogs.qt_notification import NapariQtNotification

    for toast in viewer.window._qt_window.findChildren(NapariQtNotification):
        toast.close()  # the "saved" message of the previous step
    proj = viewer.layers["projection membrane"].metadata["ntc_projection"]
    mesh = surf.metadata["ntc_mesh"]
    for d in docks:
        d.hide()
    viewer.layers.clear()
    scripting.show_pipeline(viewer, datasets.synthetic_embryo(), mesh, proj)
    camera.angles = (0.0, 0.0, 0.0)  # looking down Z: the long axis (Y) upright, as in the map
    shot("pipeline")
    viewer.close()


if __name__ == "__main__":
    main()
