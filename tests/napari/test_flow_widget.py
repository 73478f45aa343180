"""GUI test of the Tissue flow widget (Xvfb): a speckled sheet that translates, dilates and turns.

The movie (tests/_flow_movies.py): 3 frames of 128² pixels (0.5 µm), the tissue translating by
(0.4, -0.6) µm, dilating by 1 % and turning by 0.01 rad per frame about the centre; frames
2 min apart. Exact answers per minute: velocity ``((λ R(ω) − I) d + s) / 2``, divergence
``(λ cos ω − 1)`` ≈ 0.00995, curl ``λ sin ω`` ≈ 0.0101, normal velocity 0.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("napari")

from _flow_movies import plane_movie, plane_rates, plane_velocity  # noqa: E402

# The documentation screenshots are refreshed only on request (NTC_DOCS_SCREENSHOTS=1): a test
# run must not rewrite tracked files.
DOCS_IMAGES = Path(__file__).resolve().parents[2] / "docs" / "images"
MOTION = dict(shift=(0.4, -0.6), growth=0.01, spin=0.01)
DT = 2.0  # min between frames
MID = (slice(32, 96), slice(32, 96))


@pytest.fixture(scope="module")
def movie():
    return plane_movie(3, n=128, **MOTION)


def _movie_layer(viewer, frames):
    from napari_tissue_cartography.viewer._api import show_projection_layer
    from napari_tissue_cartography.viewer._layers import add_layer_tuples, movie_to_layer_tuples

    tuples = movie_to_layer_tuples(frames, name="sheet")
    (layer,) = add_layer_tuples(viewer, tuples)
    show_projection_layer(viewer, tuples)
    return layer


def _out(tmp_path):
    out = DOCS_IMAGES if os.environ.get("NTC_DOCS_SCREENSHOTS") == "1" else tmp_path
    out.mkdir(parents=True, exist_ok=True)
    return out


def _check_vectors(viewer, frames, cen):
    """The arrows of both Vectors layers against the exact velocity at their start pixels."""
    v2, v3 = viewer.layers["flow velocity 2D"], viewer.layers["flow velocity 3D"]
    assert v2.data.shape[1:] == (2, 4) and v3.data.shape[1:] == (2, 4)
    np.testing.assert_array_equal(v2.data[:, 0, 0], v3.data[:, 0, 0])  # the same pairs
    assert set(np.unique(v2.data[:, 0, 0])) == {0.0, 1.0}
    for t in (0, 1):
        ex = plane_velocity(frames, cen, t=t, dt=DT, **MOTION)
        sel2 = v2.data[:, 0, 0] == t
        r, c = v2.data[sel2, 0, 2].astype(int), v2.data[sel2, 0, 3].astype(int)
        # 2D: pixels per minute on the map (px = 0.5 µm; rows along Y, columns along X)
        e2 = np.linalg.norm(v2.data[sel2, 1, 2:] - ex[1:, r, c].T / 0.5, axis=1) / np.linalg.norm(ex[1:, r, c], axis=0) * 0.5
        assert np.median(e2) < 0.05
        # 3D: µm per minute at the surface point (Z, Y, X)
        sel3 = v3.data[:, 0, 0] == t
        np.testing.assert_allclose(v3.data[sel3, 0, 1:], frames[t].positions[:, r, c].T, atol=1e-5)
        e3 = np.linalg.norm(v3.data[sel3, 1, 1:] - ex[:, r, c].T, axis=1) / np.linalg.norm(ex[:, r, c], axis=0)
        assert np.median(e3) < 0.05  # measured 1.5 %
        assert np.all(np.abs(v3.data[sel3, 1, 1]) < 1e-9)  # no normal motion of a still sheet
    np.testing.assert_allclose(v3.features["speed"], np.linalg.norm(v3.data[:, 1, 1:], axis=1), rtol=1e-6)


def test_flow_widget_on_a_known_movie(make_napari_viewer, qtbot, wait_widget, errors, tmp_path, movie):
    from napari_tissue_cartography.viewer._flow_widget import FlowWidget

    frames, cen = movie
    viewer = make_napari_viewer(show=True)
    layer = _movie_layer(viewer, frames)
    w = FlowWidget(viewer)
    viewer.window.add_dock_widget(w, name="Tissue flow", area="right")
    assert [c for c in w.movie_box.choices if c is not None] == [layer]
    w.movie_box.value = layer
    w.method.value = "ilk"
    w.dt.value = DT
    w.time_unit.value = "min"
    w.run()
    wait_widget(w, timeout=120_000)
    assert errors() == []
    names = [lay.name for lay in w.layers_made]
    assert names == ["flow divergence (1/min)", "flow curl (1/min)", "flow area rate (1/min)",
                     "flow normal velocity (µm/min)", "flow velocity 2D", "flow velocity 3D"]
    div, curl, area, vn = (viewer.layers[n] for n in names[:4])
    for t in (0, 1):
        d_ex, c_ex = plane_rates(t, MOTION["growth"], MOTION["spin"], DT)
        # measured (ILK): divergence -3 %, curl -2 % (medians over the middle half)
        assert abs(np.nanmedian(div.data[t, 0][MID]) / d_ex - 1) < 0.08
        assert abs(np.nanmedian(curl.data[t, 0][MID]) / c_ex - 1) < 0.08
        assert abs(np.nanmedian(area.data[t, 0][MID]) / d_ex - 1) < 0.08  # flat: H = 0
        assert np.nanmax(np.abs(vn.data[t])) < 1e-9
    # diverging colormap, limits symmetric about 0, placed on the movie's map
    for lay in (div, curl, area, vn):
        assert lay.colormap.name == "PiYG"
        lo, hi = lay.contrast_limits
        assert lo == pytest.approx(-hi) and hi > 0
        np.testing.assert_allclose(lay.scale[-2:], layer.scale[-2:])
        np.testing.assert_allclose(lay.translate[-3:], layer.translate[-3:])
        assert lay.data.shape == (2, 1, 128, 128)
    assert div.visible and not curl.visible and div.colorbar.visible
    assert div.metadata["ntc_flow"]["unit"] == "1/min"
    _check_vectors(viewer, frames, cen)

    # the summary table: one row per pair, units in the headers, numbers from flow_movie
    tab = w.table
    assert list(tab["pair"]) == [0, 1]
    heads = w.table_view.column_headers
    assert "mean speed (µm/min)" in heads and "mean div (1/min)" in heads
    ex = plane_velocity(frames, cen, t=0, dt=DT, **MOTION)
    mean_speed = np.linalg.norm(ex, axis=0)[np.isfinite(div.data[0, 0])].mean()
    assert tab["mean_speed"][0] == pytest.approx(mean_speed, rel=0.05)
    assert tab["mean_divergence"][0] == pytest.approx(plane_rates(0, 0.01, 0.01, DT)[0], rel=0.1)
    assert w.table_view.data[0][0] == "0→1"
    assert "2 frame pairs (0 failed)" in w.summary.value and "µm/min" in w.summary.value
    assert w.run_button.enabled and not w._cancel.enabled

    out = _out(tmp_path)
    from skimage.io import imsave

    camera = viewer.scene.camera if hasattr(viewer, "scene") else viewer.camera  # napari >= 0.9: scene
    viewer.window._qt_window.resize(1500, 950)
    viewer.dims.ndisplay = 2
    viewer.dims.set_point(viewer.dims.ndim - 4, 0)
    # the map: 128 px of 0.5 µm from its translate
    y0, x0 = layer.translate[-2:]
    camera.center = (y0 + 32.0, x0 + 32.0)
    camera.zoom = 0.8 * viewer.window._qt_viewer.canvas.size[1] / 64.0
    qtbot.wait(300)
    shot = viewer.screenshot(canvas_only=False, flash=False)
    imsave(out / "flow_widget_2d.png", shot, check_contrast=False)
    assert shot[..., :3].std() > 5
    # 3D: the arrows on the surface alone (the sheet at Z = 5 µm, 64 µm wide)
    v2 = viewer.layers["flow velocity 2D"]
    for lay in (div, v2, layer):
        lay.visible = False
    viewer.dims.ndisplay = 3
    camera.center = (5.0, 32.0, 32.0)
    camera.angles = (-20, 35, 120)
    camera.zoom = 0.7 * viewer.window._qt_viewer.canvas.size[1] / 64.0
    qtbot.wait(300)
    shot3 = viewer.screenshot(canvas_only=True, flash=False)
    imsave(out / "flow_vectors_3d.png", shot3, check_contrast=False)
    assert shot3[..., :3].std() > 5
    v2.visible = True

    # a movie whose last frame has no intensity: that pair fails with a warning notification,
    # the other is computed; a second run gets its own names (never replaces the first)
    from napari.utils.notifications import notification_manager

    from napari_tissue_cartography.viewer._layers import add_layer_tuples, movie_to_layer_tuples

    import napari_tissue_cartography as ntc

    f2 = frames[2]
    empty = ntc.Projection(data=np.full_like(f2.data, np.nan), positions=f2.positions, normals=f2.normals,
                           offsets=f2.offsets, channel_names=f2.channel_names)
    (broken,) = add_layer_tuples(viewer, movie_to_layer_tuples([frames[0], frames[1], empty], name="broken"))
    start = len(notification_manager.records)
    w.movie_box.value = broken
    w.run()
    wait_widget(w, timeout=120_000)
    assert "flow 2 divergence (1/min)" in viewer.layers and "flow divergence (1/min)" in viewer.layers
    warned = [r.message for r in notification_manager.records[start:]
              if str(getattr(r.severity, "value", r.severity)) == "warning"]
    assert any("frame pair 1→2 failed" in m and "no finite intensity" in m for m in warned), warned
    assert "2 frame pairs (1 failed)" in w.summary.value
    assert "no finite intensity" in str(w.table["error"][1]) and w.table["error"].isna()[0]
    d2 = viewer.layers["flow 2 divergence (1/min)"].data
    assert np.isfinite(d2[0]).any() and np.isnan(d2[1]).all()
    assert set(np.unique(viewer.layers["flow 2 velocity 2D"].data[:, 0, 0])) == {0.0}


def test_flow_widget_store_cancel_and_bad_input(make_napari_viewer, qtbot, wait_widget, errors, tmp_path, movie):
    import napari_tissue_cartography as ntc
    from napari_tissue_cartography.io.zarr import MovieStore
    from napari_tissue_cartography.viewer._flow_widget import FlowWidget

    frames, cen = movie
    viewer = make_napari_viewer(show=True)
    w = FlowWidget(viewer)
    # nothing chosen: a notification, nothing started
    assert w.run() is None
    assert any("movie" in e for e in errors())
    w.store.value = str(tmp_path / "missing.ome.zarr")
    assert w.run() is None
    assert any("no such movie store" in e for e in errors())
    w.margin.value = "wide"
    p = tmp_path / "sheet.ome.zarr"
    st = MovieStore.create(p, (3, 1, 1, 128, 128), parameters={}, offsets=[0.0], grid="center",
                           channel_names=["speckle"])
    for t, f in enumerate(frames):
        st.write_frame(t, f, None, {"frame": t})
    w.store.value = str(p)
    assert w.run() is None
    assert any("margin" in e for e in errors())
    w.margin.value = "auto"

    # cancel at once: nothing added, the widget ready again
    n_before = len(viewer.layers)
    w.method.value = "optical_flow"
    assert w.run() is not None
    w.cancel()
    wait_widget(w, timeout=120_000)
    assert len(viewer.layers) == n_before
    assert "cancel" in w._status.value

    # a store, written into on request
    w.method.value = "ilk"
    w.write.value = True
    w.dt.value = DT
    w.run()
    wait_widget(w, timeout=120_000)
    assert list(ntc.open_movie(p).flow_status()) == [1, 1]
    div = viewer.layers["flow divergence (1/min)"]
    d_ex = plane_rates(0, MOTION["growth"], MOTION["spin"], DT)[0]
    assert abs(float(np.nanmedian(np.asarray(div.data[0, 0])[MID])) / d_ex - 1) < 0.08
    _check_vectors(viewer, frames, cen)
    err_before = len(errors())

    # a layer read from the store: its source is the store
    from napari_tissue_cartography.viewer._flow_steps import flow_inputs
    from napari_tissue_cartography.viewer._layers import add_layer_tuples
    from napari_tissue_cartography.viewer._movie import store_to_layer_tuples

    (store_layer,) = add_layer_tuples(viewer, store_to_layer_tuples(p))
    assert store_layer in w.movie_box.choices
    src, ref, n = flow_inputs(store_layer)
    assert src == str(p) and n == 3 and ref.shape == (128, 128)

    # the viewer API: the same numbers, layers returned
    from napari_tissue_cartography import viewer as ntv

    layers = ntv.compute_flow(viewer, store=p, dt=DT, time_unit="min", method="ilk", name="api")
    assert [lay.name for lay in layers][:2] == ["api divergence (1/min)", "api curl (1/min)"]
    np.testing.assert_allclose(np.asarray(layers[0].data), np.asarray(div.data), equal_nan=True)
    assert len(errors()) == err_before


def test_flow_widget_is_registered():
    import yaml

    from napari_tissue_cartography.viewer._dock import STAGES
    from napari_tissue_cartography.viewer._flow_widget import FlowWidget

    titles = [t for t, _, _ in STAGES]
    assert titles[-1] == "12 Tissue flow"
    assert [int(t.split()[0]) for t in titles] == list(range(1, len(titles) + 1))
    man = yaml.safe_load((Path(__file__).resolve().parents[2] / "napari.yaml").read_text())
    cmd = [c for c in man["contributions"]["commands"] if c["id"].endswith(".flow_widget")]
    assert cmd and cmd[0]["python_name"].endswith("_flow_widget:FlowWidget")
    assert any(w["display_name"] == "12 Tissue flow" for w in man["contributions"]["widgets"])
    assert FlowWidget.what == "tissue flow"


def test_flow_on_a_rotating_sphere_3d(make_napari_viewer, qtbot, tmp_path):
    """The texture of a sphere (R = 20 µm) turning rigidly by ω per frame (tests/test_flow.py):
    the 3D arrows are ω × x on the surface (the issue's check: within 15 %, median)."""
    from scipy.linalg import expm
    from test_flow import C, OMEGA, SIZE, interior, skew, sphere, volume

    import napari_tissue_cartography as ntc
    from napari_tissue_cartography import viewer as ntv
    from napari_tissue_cartography.viewer._layers import mesh_to_surface_tuple

    m = sphere()
    frames = [ntc.project(volume(expm(t * skew(OMEGA))), m, SIZE) for t in range(2)]
    viewer = make_napari_viewer(show=True)
    viewer.window._qt_window.resize(1200, 900)
    layer = _movie_layer(viewer, frames)
    data, kw, _ = mesh_to_surface_tuple(m, "sphere")
    surf = viewer.add_surface(data, **{k: v for k, v in kw.items() if k != "metadata"})
    layers = ntv.compute_flow(viewer, layer, dt=1.0, time_unit="frame", method="ilk", stride=6)
    v3 = next(lay for lay in layers if lay.name == "flow velocity 3D")
    start, vel = v3.data[:, 0, 1:], v3.data[:, 1, 1:]
    exact = np.cross(OMEGA, start - C)
    # the pixels of the arrows (every 6th row and column) inside the interior (seam and poles out)
    rr, cc = np.mgrid[0 : SIZE[0] : 6, 0 : SIZE[1] : 6]
    inside = interior()[rr, cc]
    pos = frames[0].positions[:, rr, cc][:, inside].T
    keep = np.array([np.min(np.linalg.norm(pos - p, axis=1)) < 1e-4 for p in start])
    assert keep.sum() > 0.8 * inside.sum()
    err = np.linalg.norm(vel - exact, axis=1)[keep] / np.linalg.norm(exact, axis=1)[keep]
    assert np.median(err) < 0.15  # measured 3.7 % (ILK, 408 arrows)
    curl = next(lay for lay in layers if lay.name.startswith("flow curl"))
    n = (frames[0].positions.astype(float) - C[:, None, None]) / 20.0
    ratio = np.asarray(curl.data[0, 0]) / (2 * np.einsum("k,khw->hw", OMEGA, n))
    big = interior() & (np.abs(np.einsum("k,khw->hw", OMEGA, n)) > 0.5 * np.linalg.norm(OMEGA))
    assert abs(np.nanmedian(ratio[big]) - 1) < 0.1  # measured -0.3 %

    for lay in viewer.layers:
        lay.visible = lay in (surf, v3)
    viewer.dims.ndisplay = 3
    camera = viewer.scene.camera if hasattr(viewer, "scene") else viewer.camera
    camera.center = tuple(C)
    camera.angles = (0, 20, 80)
    camera.zoom = 0.8 * viewer.window._qt_viewer.canvas.size[1] / 50.0
    qtbot.wait(300)
    shot = viewer.screenshot(canvas_only=True, flash=False)
    from skimage.io import imsave

    imsave(_out(tmp_path) / "flow_sphere_3d.png", shot, check_contrast=False)
    assert shot[..., :3].std() > 5
