"""Review: Project's "combine layers" and Distortion's curvature, rerun, on an anisotropic ball."""

from __future__ import annotations

import numpy as np

from napari_tissue_cartography.viewer._measure_widget import DistortionWidget
from napari_tissue_cartography.viewer._mesh_widget import MeshWidget
from napari_tissue_cartography.viewer._project_widget import ProjectWidget
from napari_tissue_cartography.viewer._uv_widget import UVWidget

SP = (2.0, 1.0, 1.0)


def _ball():
    shape = (20, 40, 40)
    z, y, x = np.meshgrid(*(np.arange(n) * s for n, s in zip(shape, SP)), indexing="ij")
    return (np.sqrt((z - 20) ** 2 + (y - 20) ** 2 + (x - 20) ** 2) < 10).astype(np.float32)


def test_combine_layers_and_curvature_rerun(make_napari_viewer, wait_widget, errors, qtbot):
    viewer = make_napari_viewer(show=True)
    img = viewer.add_image(_ball(), name="ball", scale=SP)
    m = MeshWidget(viewer)
    m.layer.value = img
    m.make_mesh()
    wait_widget(m)
    surf = viewer.layers["ball surface"]
    u = UVWidget(viewer)
    u.surface.value = surf
    u.method.value = "sphere"
    u.compute()
    wait_widget(u)
    assert errors() == []
    p = ProjectWidget(viewer)
    viewer.window.add_dock_widget(p)
    p.channels.value = [img]
    p.surface.value = viewer.layers["ball surface"]
    p.size.value = 64
    p.offsets.value = "-2, 0, 2"
    p.reduce.value = "max"
    p.project()
    wait_widget(p)
    print("project:", errors(), [(lay.name, getattr(lay.data, "shape", None)) for lay in viewer.layers])
    assert errors() == []
    before = [lay.name for lay in viewer.layers]
    p.project()
    wait_widget(p)
    after = [lay.name for lay in viewer.layers]
    print("rerun added:", [n for n in after if n not in before])
    assert len(after) > len(before)
    d = DistortionWidget(viewer)
    viewer.window.add_dock_widget(d)
    d.surface_box.value = viewer.layers["ball surface"]
    d.show_curvature()
    wait_widget(d)
    names1 = [lay.name for lay in viewer.layers]
    d.radius.value = 5
    d.show_curvature()
    wait_widget(d)
    names2 = [lay.name for lay in viewer.layers]
    print("curvature:", errors(), d.result.value, "added 1st:", [n for n in names1 if n not in after],
          "added 2nd:", [n for n in names2 if n not in names1])
    assert errors() == []
    curv_text = d.result.value
    # the rerun (other fit rings) is a new layer: the first run's stays (no silent replacement)
    assert "ball surface 2 mean curvature" in names2 and "ball surface mean curvature" in names2
    d.outer_box.value = viewer.layers["ball surface"]
    d.show_thickness()
    wait_widget(d)
    d.show_thickness()
    wait_widget(d)
    assert {"ball surface thickness", "ball surface 2 thickness"} <= {lay.name for lay in viewer.layers}
    d.projection_box.value = viewer.layers["projection ball"]
    d.run()
    wait_widget(d)
    d.run()
    wait_widget(d)
    names3 = {lay.name for lay in viewer.layers}
    print([n for n in names3 if "area" in n])
    assert {"projection area factor (µm²/px)", "projection 2 area factor (µm²/px)"} <= names3
    assert errors() == []
    # a ball of radius 10 µm: mean curvature 0.1 1/µm
    assert "median 0.1" in curv_text or "median 0.09" in curv_text
