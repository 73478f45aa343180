"""Movies in napari: the reader of movie stores, measuring and mapping to 3D frame by frame.

The movie is a sphere that grows (radius 9 + 1.5 t µm) in a linear intensity field, projected
with each frame's own UV map (``batch_project(..., out="m.ome.zarr")``): every frame has its
own geometry, so areas and 3D positions differ between frames by known factors.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("zarr")
pytest.importorskip("ome_zarr")

import napari_tissue_cartography as ntc  # noqa: E402
from napari_tissue_cartography.datasets import ellipsoid_mesh  # noqa: E402

T = 3
SHAPE = (26, 28, 30)
CENTER = np.array([13.0, 14.0, 15.0])
SIZE = 32
PLUGIN = "napari-tissue-cartography"


def radius(t):
    return 7.0 + 1.5 * t


def volumes():
    zz, yy, xx = np.meshgrid(*[np.arange(n, dtype=np.float32) for n in SHAPE], indexing="ij")
    return np.stack([100 + 2 * zz - yy + 0.5 * xx + 3 * t for t in range(T)]).astype(np.float32)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    out = tmp_path_factory.mktemp("movie") / "m.ome.zarr"
    meshes = [ellipsoid_mesh(CENTER, (radius(t),) * 3, 12, 24) for t in range(T)]
    res = ntc.batch_project(volumes(), meshes, size=SIZE, offsets=(-1.0, 0.0, 1.0), spacing=(1, 1, 1), out=out)
    assert res.qc["ok"].all(), res.qc["reason"].tolist()
    return out


def _show_frame(viewer, layer, t):
    step = list(viewer.dims.current_step)
    step[viewer.dims.ndim - 4] = t  # (offset, T, Z, Y, X): time is the 4th axis from the end
    viewer.dims.current_step = tuple(step)


def test_reader_opens_a_movie_store_lazily(make_napari_viewer, store, tmp_path):
    from napari_tissue_cartography.viewer import projection_of
    from napari_tissue_cartography.viewer._reader import get_reader, is_movie_store

    assert is_movie_store(store) and get_reader(str(store)) is not None
    assert get_reader(str(store) + "/") is not None  # a folder path as a file dialog gives it
    assert get_reader(str(tmp_path / "other.zarr")) is None  # not a store of this package
    viewer = make_napari_viewer(show=True)
    layers = viewer.open(str(store), plugin=PLUGIN)
    assert [lay.name for lay in layers] == ["m channel 0"]
    lay = layers[0]
    assert lay.data.shape == (3, T, 1, SIZE, SIZE)  # (offset, time, one Z plane, V, U)
    assert hasattr(lay.data, "compute")  # dask over the store: nothing read but what is shown
    assert viewer.dims.nsteps[viewer.dims.ndim - 4] == T  # the time slider
    assert viewer.dims.nsteps[viewer.dims.ndim - 5] == 3  # the offsets' own slider
    np.testing.assert_allclose(lay.scale[0], 1.0)  # offsets -1, 0, 1 µm
    positions = []
    for t in (0, 2):
        _show_frame(viewer, lay, t)
        p = projection_of(lay)
        assert p is not None and p.metadata["frame"] == t
        ref = ntc.read_projection(store, t=t)
        assert np.array_equal(p.positions, ref.positions, equal_nan=True)
        assert np.array_equal(p.normals, ref.normals, equal_nan=True)
        assert np.array_equal(np.asarray(lay.data[:, t, 0]), ref.data[0], equal_nan=True)
        r = np.nanmax(np.linalg.norm(p.positions - CENTER[:, None, None], axis=0))
        np.testing.assert_allclose(r, radius(t), rtol=0.02)
        positions.append(p.positions)
    assert not np.allclose(positions[0], positions[1], equal_nan=True)  # each frame its own geometry
    shot = viewer.screenshot(canvas_only=True)
    assert shot.shape[-1] in (3, 4) and shot[..., :3].std() > 1  # the map is drawn, not blank


def test_measure_widget_on_a_movie(make_napari_viewer, store, wait_widget, errors):
    from napari_tissue_cartography.viewer._measure_widget import MeasureWidget

    viewer = make_napari_viewer(show=True)
    (lay,) = viewer.open(str(store), plugin=PLUGIN)
    # the same pixel disc in every frame: its true area grows with the sphere, (r_t / r_0)^2
    rr, cc = np.mgrid[:SIZE, :SIZE]
    disc = ((rr - SIZE / 2) ** 2 + (cc - SIZE / 4) ** 2 < 16).astype(np.int32)
    labels = np.stack([disc * (t + 1) for t in range(T)])[:, None]  # (T, 1, H, W): overlays the movie
    lab = viewer.add_labels(labels, name="cells", scale=lay.scale[-4:], translate=lay.translate[-4:])
    w = MeasureWidget(viewer)
    w.labels_box.value = lab
    w.projection_box.value = lay
    assert w.run() is not None
    wait_widget(w)
    assert not errors()
    df = w.results
    assert list(df["frame"]) == [0, 1, 2] and list(df["label"]) == [1, 2, 3]
    a = df["area_um2"].to_numpy()
    np.testing.assert_allclose(a / a[0], [(radius(t) / radius(0)) ** 2 for t in range(T)], rtol=0.03)
    for t in range(T):  # each frame measured with its own geometry: equal to measure_labels per frame
        single = ntc.measure_labels(ntc.read_projection(store, t=t), labels[t, 0])
        np.testing.assert_allclose(df["area_um2"].iloc[t], single["area_um2"].iloc[0], rtol=1e-12)
    assert w.table.native.rowCount() == T  # the Measurements dock: one row per frame and label
    # the library call on the store path gives the same table
    lib = ntc.measure_labels(str(store), labels[:, 0])
    np.testing.assert_allclose(lib["area_um2"], df["area_um2"], rtol=1e-12)


def test_tracks_and_points_map_through_their_frame(make_napari_viewer, store):
    from napari_tissue_cartography.viewer._measure_widget import MeasureWidget, annotations_to_3d

    viewer = make_napari_viewer(show=True)
    (lay,) = viewer.open(str(store), plugin=PLUGIN)
    # one track at the same pixel in every frame: in 3D it moves outward with the sphere
    px = np.asarray(lay.scale[-2:]), np.asarray(lay.translate[-2:])
    rc = np.array([SIZE / 2, SIZE / 4])
    world = rc * px[0] + px[1]
    tracks = viewer.add_tracks(np.array([[1, t, *world] for t in range(T)], float), name="track")
    out = annotations_to_3d(tracks, lay)
    assert out.shape == (T, 5)
    for t in range(T):
        expect = ntc.points_to_3d(ntc.read_projection(store, t=t), rc[None])[0]
        np.testing.assert_allclose(out[t, 2:], expect, atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(out[t, 2:] - CENTER), radius(t), rtol=0.02)
    # Points drawn on the movie layer: (offset, t, z, row, col) world coordinates
    pts = viewer.add_points(np.array([[0.0, t, 0.0, *world] for t in (0, 2)]), name="pts")
    p3 = annotations_to_3d(pts, lay)
    assert p3.shape == (2, 4) and list(p3[:, 0]) == [0, 2]
    np.testing.assert_allclose(p3[:, 1:], out[[0, 2], 2:], atol=1e-9)
    # and through the widget's button
    w = MeasureWidget(viewer)
    w.projection_box.value = lay
    w.annotation_box.value = tracks
    layer = w.map_to_3d()
    assert layer is not None and layer.name == "track 3D"
    np.testing.assert_allclose(np.asarray(layer.data)[:, 2:], out[:, 2:], atol=1e-6)
