"""What makes the GUI side fast, asserted as behaviour (the timings are in benchmarks/bench_gui.py):
live shading updates the same layer in place, with the values of a fresh computation; layers
are updated, not re-added; contrast limits from a subsample; fast texture padding.
"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.gui

from napari_tissue_cartography import Mesh, Projection, Volume, datasets  # noqa: E402
from napari_tissue_cartography._project import project_vertices  # noqa: E402


def _sheet(n=40):
    t = np.linspace(0.0, 1.0, n)
    vv, uu = np.meshgrid(t, t, indexing="ij")
    verts = np.stack([10 + 2 * np.sin(5 * uu), 2 + vv * 40, 2 + uu * 40], axis=-1).reshape(-1, 3)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, d], 1)])
    return Mesh(verts, faces, uv=np.stack([uu.ravel(), vv.ravel()], 1), uv_faces=faces.copy(), name="sheet")


def _volume():
    z, y, x = np.mgrid[0:20, 0:48, 0:48].astype(np.float32)
    return Volume((np.sin(z / 2) + np.cos(y / 5) * np.sin(x / 3))[None].astype(np.float32), (1.0, 1.0, 1.0),
                  channel_names=["membrane"])


@pytest.fixture
def shading(make_napari_viewer, wait_widget):
    from napari_tissue_cartography.viewer._layers import add_layer_tuples, mesh_to_surface_tuple, volume_to_layer_tuples
    from napari_tissue_cartography.viewer._shading_widget import ShadingWidget

    viewer = make_napari_viewer()
    vol, mesh = _volume(), _sheet()
    add_layer_tuples(viewer, volume_to_layer_tuples(vol))
    (surf,) = add_layer_tuples(viewer, [mesh_to_surface_tuple(mesh, "sheet")])
    w = ShadingWidget(viewer)
    w.image.value = viewer.layers["membrane"]
    w.surface.value = surf
    w.offset.value = 0.5  # the first step makes the layer (in a worker)
    wait_widget(w)
    return viewer, w, vol, mesh


def test_live_shading_updates_the_same_layer_in_place(shading):
    from napari_tissue_cartography.viewer import _steps
    from napari_tissue_cartography.viewer._worker import drain

    viewer, w, vol, mesh = shading
    viewer.dims.ndisplay = 3  # the whole surface is displayed (in 2D only a slice of it)
    lay = viewer.layers["sheet shading"]
    names = [x.name for x in viewer.layers]
    limits = tuple(lay.contrast_limits)
    verts, faces = lay.vertices, lay.faces
    for off in (1.5, -2.0, 3.0):
        w.offset.value = off
        # done on the GUI thread, no worker: the slider step has updated the layer already
        assert w.worker is None
        assert viewer.layers["sheet shading"] is lay and [x.name for x in viewer.layers] == names
        assert lay.vertices is verts and lay.faces is faces  # geometry not rebuilt
        assert tuple(lay.contrast_limits) == limits  # stable while the slider moves
        assert lay.metadata["ntc_offset"] == off
        # the values of a fresh computation (the step the Shade button runs)
        fresh = np.asarray(project_vertices(vol, mesh, offsets=(off,)))[0, 0]
        got = np.asarray(lay.vertex_values)
        fin = np.isfinite(fresh)
        assert fin.mean() > 0.9
        assert np.allclose(got[fin], fresh[fin], atol=1e-6)
        assert np.all(got[~fin] == np.float32(limits[0]))
        (data, kw, _), = drain(_steps.shade_step(vol, mesh, offset=off, name="x"))
        assert np.allclose(got[fin], np.asarray(data[2])[fin], atol=1e-6)
    # what the viewer draws is the new values too (the displayed slice was refreshed)
    assert np.array_equal(np.asarray(lay._view_vertex_values), np.asarray(lay.vertex_values))


def test_live_shading_remakes_the_layer_when_the_inputs_change(shading, wait_widget):
    viewer, w, vol, mesh = shading
    lay = viewer.layers["sheet shading"]
    assert w.shade_in_place(1.0)
    # another image chosen: no shortcut (the cached volume is another one)
    viewer.add_image(vol.data[0] * 2, name="double")
    w.image.value = viewer.layers["double"]
    assert not w.shade_in_place(1.0)
    w.offset.value = 2.0
    wait_widget(w)
    fresh = 2 * np.asarray(project_vertices(vol, mesh, offsets=(2.0,)))[0, 0]
    fin = np.isfinite(fresh)
    assert viewer.layers["sheet shading"] is lay  # the same layer, updated by the step
    assert np.allclose(np.asarray(lay.vertex_values)[fin], fresh[fin], atol=1e-5)
    # then the slider steps are in place again, from the new image
    w.offset.value = -1.0
    assert w.worker is None
    fresh = 2 * np.asarray(project_vertices(vol, mesh, offsets=(-1.0,)))[0, 0]
    fin = np.isfinite(fresh)
    assert np.allclose(np.asarray(lay.vertex_values)[fin], fresh[fin], atol=1e-5)
    # the shading layer removed by the user: the next step makes it again
    viewer.layers.remove(lay)
    assert not w.shade_in_place(0.0)
    w.offset.value = 0.0
    wait_widget(w)
    assert "sheet shading" in viewer.layers and viewer.layers["sheet shading"] is not lay


def test_live_shading_outside_the_volume_warns_once(shading, qtbot):
    from napari.utils.notifications import notification_manager

    viewer, w, vol, mesh = shading
    start = len(notification_manager.records)
    for off in (18.0, 19.0, 20.0):  # outside the 20 µm deep volume: every sample NaN
        w.offset.value = off
    warned = [r.message for r in notification_manager.records[start:]
              if str(getattr(r.severity, "value", r.severity)) == "warning"]
    assert len(warned) == 1
    assert "warning" in w._status.value


def _disc_projection(size, channels=1):
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32) / size
    inside = (yy - 0.5) ** 2 + (xx - 0.5) ** 2 < 0.2
    data = np.empty((channels, 1, size, size), np.float32)
    for c in range(channels):
        data[c, 0] = 1 + np.sin(20 * xx + c) * np.cos(13 * yy)
    data[:, :, ~inside] = np.nan
    pos = np.stack([5 + xx, 40 * (1 - yy), 40 * xx]).astype(np.float32)
    nrm = np.zeros((3, size, size), np.float32)
    nrm[0] = 1
    pos[:, ~inside] = np.nan
    nrm[:, ~inside] = np.nan
    return Projection(data, pos, nrm, offsets=[0.0], channel_names=[f"c{c}" for c in range(channels)]), inside


def test_large_texture_padding_copies_a_layout_neighbour():
    """Above the exact (distance transform) size the ring around the layout still copies a
    pixel of the layout next to it, and every pixel is filled."""
    from scipy import ndimage

    from napari_tissue_cartography.viewer import _layers

    size = 1600  # 2.56 M pixels: above _EXACT_PAD_PIXELS
    assert size * size > _layers._EXACT_PAD_PIXELS
    proj, inside = _disc_projection(size)
    tex = _layers.projection_texture(proj)
    assert tex.shape == (size, size, 3) and tex.dtype == np.float32 and np.isfinite(tex).all()
    g = tex[..., 0]
    ring = ndimage.binary_dilation(inside, structure=np.ones((3, 3))) & ~inside
    best = np.full(g.shape, np.inf, np.float32)
    for dy, dx in [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)]:
        nb_in = np.roll(inside, (dy, dx), axis=(0, 1))
        diff = np.abs(g - np.roll(g, (dy, dx), axis=(0, 1)))
        best = np.where(nb_in, np.minimum(best, diff), best)
    assert np.all(best[ring] < 1e-6)
    # inside the layout: the exact scaled values (same as the small-image path)
    lo, hi = _layers._finite_limits(proj.data[0, 0])
    want = np.clip((proj.data[0, 0] - lo) / (hi - lo), 0, 1)
    assert np.allclose(g[inside], want[inside], atol=1e-6)
    # far outside: a nearby layout value (coarse nearest), not black
    assert 0 <= g[0, 0] <= 1 and g[~inside].mean() > 0.05


def test_small_texture_padding_is_unchanged():
    """Up to _EXACT_PAD_PIXELS each empty pixel copies its nearest layout pixel (as before)."""
    from scipy import ndimage

    from napari_tissue_cartography.viewer import _layers

    proj, inside = _disc_projection(96, channels=2)
    tex = _layers.projection_texture(proj)
    idx = ndimage.distance_transform_edt(~inside, return_distances=False, return_indices=True)
    for c, k in ((0, 0), (1, 1)):  # magenta (R, B) and green (G)
        img = proj.data[c, 0][tuple(idx)]
        lo, hi = _layers._finite_limits(proj.data[c, 0])
        assert np.allclose(tex[..., k], np.clip((img - lo) / (hi - lo), 0, 1), atol=1e-6)


def test_finite_limits_from_a_subsample():
    from napari_tissue_cartography.viewer._layers import _finite_limits

    rng = np.random.default_rng(0)
    a = rng.normal(10, 2, (3, 1024, 1024)).astype(np.float32)
    a[:, :100] = np.nan
    full = np.percentile(a[np.isfinite(a)], [0.5, 99.8])
    assert np.allclose(_finite_limits(a), full, rtol=0.01)
    # a small finite region the stride would miss is still found
    b = np.full((2048, 2048), np.nan, np.float32)
    b[1000:1003, 7:9] = 5.0
    b[1000, 7] = 1.0
    lo, hi = _finite_limits(b)
    assert 1.0 <= lo < 2.0 and hi == 5.0
    assert _finite_limits(np.full((4, 4), np.nan)) == (0.0, 1.0)


def test_rerun_updates_the_same_layer_objects(make_napari_viewer):
    """add_layer_tuples with the names of existing layers updates those layers (data,
    contrast limits, placement) in place: the same objects, no removal and re-adding."""
    from napari_tissue_cartography.viewer._layers import add_layer_tuples, projection_to_layer_tuples

    viewer = make_napari_viewer()
    p1, _ = _disc_projection(64)
    first = add_layer_tuples(viewer, projection_to_layer_tuples(p1, name="p"))
    removed = []
    viewer.layers.events.removed.connect(lambda e: removed.append(e.value))
    p2, _ = _disc_projection(64)
    p2.data *= 3
    tuples = projection_to_layer_tuples(p2, name="p")
    second = add_layer_tuples(viewer, tuples)
    assert all(a is b for a, b in zip(first, second)) and removed == []
    assert second[0].metadata["ntc_projection"] is p2
    assert np.array_equal(np.asarray(second[0].data), p2.data[0][:, None], equal_nan=True)
    assert tuple(second[0].contrast_limits) == pytest.approx(tuples[0][1]["contrast_limits"])


def test_sample_embryo_shading_equals_the_step(make_napari_viewer, wait_widget):
    """On the sample embryo (a closed surface with a UV-less mesh): the in-place values equal
    the step's, NaN shown as the lowest colour."""
    from napari_tissue_cartography.viewer._layers import mesh_to_surface_tuple, volume_to_layer_tuples, add_layer_tuples
    from napari_tissue_cartography.viewer._shading_widget import ShadingWidget

    viewer = make_napari_viewer()
    vol = datasets.synthetic_embryo()
    add_layer_tuples(viewer, volume_to_layer_tuples(vol))
    mesh = datasets.embryo_mesh()
    (surf,) = add_layer_tuples(viewer, [mesh_to_surface_tuple(mesh, "embryo")])
    w = ShadingWidget(viewer)
    w.image.value = viewer.layers["membrane"]
    w.surface.value = surf
    w.shade()
    wait_widget(w)
    lay = viewer.layers["embryo shading"]
    assert surf.visible is False  # the shaded surface is hidden the first time
    w.offset.value = -1.5
    assert w.worker is None and viewer.layers["embryo shading"] is lay
    want = np.asarray(project_vertices(vol, mesh, offsets=(-1.5,)))[0, 0]
    assert np.allclose(np.asarray(lay.vertex_values), np.nan_to_num(want, nan=lay.contrast_limits[0]), atol=1e-5)
