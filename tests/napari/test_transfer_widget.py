"""The Align and transfer widget: mesh-only transfer between Surface layers with landmark Points
layers (one-to-all and chain), QC in words and in the layer metadata, cancel (napari, Xvfb).

The reference is a 60 µm ellipsoid (symmetric: only the landmarks tell which way round the
target is); the target is it stretched by diag(1.3, 1, 0.85), rotated, shifted and re-meshed.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography.datasets import ellipsoid_mesh
from napari_tissue_cartography.transfer._rigid import _rotvec

trimesh = pytest.importorskip("trimesh")

AXES = np.array([30.0, 20.0, 15.0])
# turned by 2.6 rad about (nearly) the long axis: without landmarks the rigid step prefers the
# symmetric copy turned by π less (nearer the identity)
A = _rotvec([2.6, 0.2, 0.1]) @ np.diag([1.3, 1.0, 0.85])
SHIFT = np.array([40.0, -6.0, 4.0])
LM_IDX = [0, 120, 400, 700, 1000]
IMAGES = os.path.join(os.path.dirname(__file__), "..", "..", "docs", "images")


def affine(v):
    return v @ A.T + SHIFT


@pytest.fixture
def scene(make_napari_viewer):
    from napari_tissue_cartography.viewer._layers import mesh_to_surface_tuple
    from napari_tissue_cartography.viewer._transfer_widget import TransferWidget

    ref = ellipsoid_mesh((0, 0, 0), tuple(AXES), 24, 48)
    ico = trimesh.creation.icosphere(3)
    tgt = ntc.Mesh(affine(np.asarray(ico.vertices) * AXES), np.asarray(ico.faces))
    viewer = make_napari_viewer(show=True)
    for m, name in ((ref, "atlas"), (tgt, "embryo")):
        data, kw, _ = mesh_to_surface_tuple(m, name)
        viewer.add_surface(data, **kw)
    lm = ref.vertices[LM_IDX]
    viewer.add_points(lm, name="atlas landmarks", size=3, face_color="yellow")
    viewer.add_points(affine(lm), name="embryo landmarks", size=3, face_color="yellow")
    w = TransferWidget(viewer)
    viewer.window.add_dock_widget(w, name="Align and transfer")
    w.reference.value = viewer.layers["atlas"]
    w.targets.value = [viewer.layers["embryo"]]
    return viewer, w, ref, tgt


def test_one_to_all_with_landmarks(scene, wait_widget, errors, tmp_path):
    viewer, w, ref, tgt = scene
    # the docs' pictures are refreshed only on request (NTC_DOCS_SCREENSHOTS=1): a test run leaves the tree clean
    pictures = IMAGES if os.environ.get("NTC_DOCS_SCREENSHOTS") == "1" else str(tmp_path)
    assert w.method.value == "affine" and w.mode.value == "one-to-all" and not w.key_frame.visible
    assert w.run() is not None
    wait_widget(w, 180_000)
    assert not errors(), errors()
    lay = viewer.layers["embryo (UV)"]
    assert lay.visible
    row = lay.metadata["ntc_qc_row"]
    assert row["ok"], row["reason"]
    assert row["inverted"] == 0 and row["mean_distance"] < 0.1 * row["edge_length"]
    assert row["sliding_mean"] < 0.5 and row["landmark_error_mean"] < 1.0
    out = lay.metadata["ntc_mesh"]
    np.testing.assert_array_equal(out.uv, ref.uv)
    assert np.linalg.norm(out.vertices - affine(ref.vertices), axis=1).mean() <= 3.0
    assert w.qc_words[0].startswith("embryo: OK") and "0 flipped" in w.qc_words[0]
    assert w.qc_label.value == "1 surface, 0 failed QC"
    assert w.qc_text.value.startswith("embryo: OK\n  on the target") and "0 flipped" in w.qc_text.value
    assert list(w.qc_table["target"]) == ["embryo"]
    assert any("transfer 1/1: embryo (ok)" in m for m in w.messages), w.messages
    from qtpy.QtWidgets import QApplication

    # the atlas with the same checker beside the result: the map is carried, stretched and turned
    from napari_tissue_cartography.viewer._layers import mesh_to_surface_tuple
    from napari_tissue_cartography.viewer._transfer_widget import uv_checker

    assert lay.texture is not None  # results show their map
    data, kw, _ = mesh_to_surface_tuple(ref, "atlas checker", texture=uv_checker())
    viewer.add_surface(data, translate=(0, 0, -80), **kw)
    for name in ("atlas", "embryo", "atlas landmarks"):
        viewer.layers[name].visible = False
    QApplication.processEvents()
    img = w.native.grab().toImage()
    img.save(os.path.join(pictures, "transfer_widget.png"))
    assert img.width() > 100 and img.height() > 300
    # the canvas alone, wide: the dock is closed for the picture
    viewer.window.remove_dock_widget("all")
    viewer.window._qt_window.resize(1100, 650)
    viewer.dims.ndisplay = 3
    getattr(viewer, "scene", viewer).camera.angles = (0, 20, 90)
    viewer.reset_view()
    QApplication.processEvents()
    viewer.screenshot(os.path.join(pictures, "transfer_widget_result.png"), canvas_only=True)


def test_without_landmarks_the_symmetric_copy_is_flagged_by_nothing_but_the_truth(scene, wait_widget):
    viewer, w, ref, _ = scene
    w.use_landmarks.value = False
    w.run()
    wait_widget(w, 180_000)
    out = viewer.layers["embryo (UV)"].metadata["ntc_mesh"]
    # the ellipsoid's symmetry: without landmarks the map is carried the wrong way round
    assert np.linalg.norm(out.vertices - affine(ref.vertices), axis=1).mean() > 20.0


def test_chain_similarity_slides_and_fails_qc(scene, wait_widget):
    viewer, w, ref, _ = scene
    w.mode.value = "chain"
    assert w.key_frame.visible
    w.targets.value = [viewer.layers["atlas"], viewer.layers["embryo"]]
    w.method.value = "shrinkwrap"
    w.key_frame.value = 0
    w.run()
    wait_widget(w, 180_000)
    row = viewer.layers["embryo (UV)"].metadata["ntc_qc_row"]
    assert "atlas (UV)" not in viewer.layers  # the key frame's map is the reference itself
    assert not row["ok"] and "sliding" in row["reason"]
    assert row["mean_distance"] < 0.1 * row["edge_length"]  # on the surface: only sliding fails it
    assert "SLIDING" in w.qc_words[1] and "failed QC" in w.qc_label.value
    assert list(w.qc_table["ok"]) == [True, False]


def test_bad_input_and_cancel(scene, wait_widget, errors):
    viewer, w, ref, tgt = scene
    w.targets.value = []
    assert w.run() is None and any("targets" in e for e in errors())
    # landmark layers: the missing ones are added, the existing ones kept
    w.targets.value = [viewer.layers["embryo"]]
    viewer.layers.remove("embryo landmarks")
    added = w.add_landmark_layers()
    assert [a.name for a in added] == ["embryo landmarks"]
    viewer.layers["embryo landmarks"].data = affine(ref.vertices[LM_IDX[:2]])  # 2 points: too few
    w.run()
    wait_widget(w, 180_000)
    assert "embryo (UV)" not in viewer.layers
    assert any("landmarks" in e and "5 reference points but 2 target points" in e for e in errors()), errors()
    # cancel at once: nothing is added
    viewer.layers["embryo landmarks"].data = affine(ref.vertices[LM_IDX])
    for name in [lay.name for lay in viewer.layers if lay.name.endswith("(UV)")]:
        viewer.layers.remove(name)
    w.run()
    w.cancel()
    wait_widget(w, 180_000)
    assert not any(lay.name.endswith("(UV)") for lay in viewer.layers)


def test_chain_over_a_t_stack_surface(scene, wait_widget, errors):
    """One Surface layer with 4D vertices (T, Z, Y, X) is a movie of surfaces: chain backward
    from the last frame."""
    from napari_tissue_cartography.viewer._transfer_widget import split_time_surface

    viewer, w, ref, _ = scene
    frames = [ntc.Mesh(ref.vertices * (1 + 0.04 * t) + [1.5 * t, 0, 0], ref.faces) for t in range(3)]
    verts = np.concatenate([np.c_[np.full(len(m.vertices), t), m.vertices] for t, m in enumerate(frames)])
    faces = np.concatenate([m.faces + t * len(ref.vertices) for t, m in enumerate(frames)])
    parts = split_time_surface(verts, faces)
    assert len(parts) == 3 and all(np.array_equal(f, ref.faces) for _, f in parts)
    np.testing.assert_allclose(parts[2][0], frames[2].vertices)
    viewer.add_surface((verts, faces), name="stack")
    # the reference lies on the last frame
    from napari_tissue_cartography.viewer._layers import mesh_to_surface_tuple

    data, kw, _ = mesh_to_surface_tuple(ref.copy(vertices=frames[2].vertices), "key")
    viewer.add_surface(data, **kw)
    w.reference.value = viewer.layers["key"]
    w.targets.value = [viewer.layers["stack"]]
    w.mode.value = "chain"
    w.key_frame.value = 2
    w.direction.value = "backward"
    w.method.value = "shrinkwrap"
    w.run()
    wait_widget(w, 180_000)
    assert not errors(), errors()
    assert list(w.qc_table["target"]) == ["stack t=0", "stack t=1", "stack t=2"]
    assert bool(w.qc_table["ok"].all()), w.qc_table["reason"].tolist()
    for t in (0, 1):
        out = viewer.layers[f"stack t={t} (UV)"].metadata["ntc_mesh"]
        assert np.abs(out.vertices - frames[t].vertices).max() < 0.5
    assert "stack t=2 (UV)" not in viewer.layers


def test_transfer_surfaces_for_scripts(scene):
    """The viewer API function behind the widget: same layers, same QC."""
    from napari_tissue_cartography import viewer as ntv

    viewer, _, ref, _ = scene
    layers, table = ntv.transfer_surfaces(viewer, viewer.layers["atlas"], [viewer.layers["embryo"]])
    assert [lay.name for lay in layers] == ["embryo (UV)"] and layers[0].visible
    assert bool(table["ok"].all()) and table.loc[0, "landmark_error_mean"] < 1.0
    out = layers[0].metadata["ntc_mesh"]
    assert np.linalg.norm(out.vertices - affine(ref.vertices), axis=1).mean() <= 3.0
