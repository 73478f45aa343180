"""Movies at scale: OME-Zarr in and out, the movie store, resume after SIGKILL, a LocalCluster.

The movie is a sphere that grows (radius 9 + 1.5 t µm) in an intensity field fixed to the
volume, written as an OME-Zarr image with ome-zarr-py's own writer. Every check compares the
store against single-frame :func:`project` calls on the same frame and mesh.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

zarr = pytest.importorskip("zarr")
pytest.importorskip("ome_zarr")

import napari_tissue_cartography as ntc  # noqa: E402
from napari_tissue_cartography.datasets import ellipsoid_mesh  # noqa: E402
from napari_tissue_cartography.errors import InputError, OutputExistsError  # noqa: E402
from napari_tissue_cartography.io import zarr as Z  # noqa: E402

T = 3
SHAPE = (24, 26, 28)
SPACING = (1.5, 1.2, 1.0)  # µm (Z, Y, X)
CENTER = np.array([18.0, 15.0, 14.0])
SIZE = 24


def radius(t):
    return 9.0 + 1.5 * t


def write_movie(path, ngff="0.5"):
    """(T, C=2, Z, Y, X) float32 OME-Zarr written by ome-zarr-py, µm scale in the metadata."""
    from ome_zarr.format import FormatV04, FormatV05
    from ome_zarr.writer import write_image

    zz, yy, xx = np.meshgrid(*[np.arange(n) * s for n, s in zip(SHAPE, SPACING)], indexing="ij")
    frames = []
    for t in range(T):
        a = (100 + 2 * zz - yy + 0.5 * xx + 3 * t).astype(np.float32)
        frames.append(np.stack([a, 2 * a]))
    data = np.stack(frames)
    fmt = FormatV05() if ngff == "0.5" else FormatV04()
    g = zarr.open_group(str(path), mode="w", zarr_format=3 if ngff == "0.5" else 2)
    write_image(data, g, fmt=fmt, axes="tczyx", scale_factors=[2],
                axes_units={"z": "micrometer", "y": "micrometer", "x": "micrometer"},
                scale={"t": 1.0, "c": 1.0, "z": SPACING[0], "y": SPACING[1], "x": SPACING[2]})
    return data


def sphere(t, uv=True):
    m = ellipsoid_mesh(CENTER, (radius(t),) * 3, 12, 24)
    return m if uv else ntc.Mesh(m.vertices, m.faces)


@pytest.fixture(scope="module")
def movie(tmp_path_factory):
    d = tmp_path_factory.mktemp("movie")
    path = d / "in.ome.zarr"
    data = write_movie(path)
    return path, data, [sphere(t) for t in range(T)]


def _same_store(a, b):
    sa, sb = Z.open_movie(a), Z.open_movie(b)
    assert np.array_equal(sa.status(), sb.status())
    for nm in ("0", "positions", "normals"):
        assert np.array_equal(sa._group[nm][:], sb._group[nm][:], equal_nan=True), nm
    for t in range(sa.n_frames):
        ma, mb = sa.mesh(t), sb.mesh(t)
        assert (ma is None) == (mb is None)
        if ma is not None:
            assert np.array_equal(ma.vertices, mb.vertices) and np.array_equal(ma.uv, mb.uv)
        assert sa._frame_attrs(t) == sb._frame_attrs(t)
    assert sa._ntc == sb._ntc
    assert dict(sa._group.attrs) == dict(sb._group.attrs)


@pytest.mark.parametrize("ngff", ["0.4", "0.5"])
def test_read_ome_zarr_volume(tmp_path, ngff):
    path = tmp_path / "v.ome.zarr"
    data = write_movie(path, ngff)
    assert ntc.n_frames(path) == T
    v = ntc.read_volume(path, t=1)
    assert v.shape == (2,) + SHAPE and np.array_equal(v.data, data[1])
    np.testing.assert_allclose(v.spacing, SPACING)
    lazy = ntc.read_volume(path, t=2, lazy=True)
    assert hasattr(lazy.data, "compute") and np.array_equal(np.asarray(lazy.data), data[2])
    with pytest.raises(InputError, match="t="):
        ntc.read_volume(path)
    assert ntc.read_volume(path, spacing=(2, 2, 2), t=0).spacing.tolist() == [2, 2, 2]


def test_store_equals_single_frame_project(movie, tmp_path):
    path, data, meshes = movie
    ref = meshes[0]
    targets = [sphere(t, uv=False) for t in range(T)]
    out = tmp_path / "m.ome.zarr"
    msgs = []
    res = ntc.batch_project(path, targets, ref, size=SIZE, offsets=(-1.0, 0.0, 1.0), out=out,
                            progress=lambda d, n, m: msgs.append(m))
    assert res.store == out and res.qc["ok"].all(), res.qc["reason"].tolist()
    assert res.data.shape == (T, 2, 3, SIZE, SIZE) and not isinstance(res.data, np.ndarray)  # lazy
    assert any(m.startswith("project 3/3") and "done 3, failed 0, skipped 0" in m for m in msgs), msgs
    for k in range(T):
        p = ntc.read_projection(out, t=k)
        single = ntc.project(ntc.read_volume(path, t=k), res.meshes[k], SIZE, offsets=(-1.0, 0.0, 1.0))
        assert np.array_equal(p.data, single.data, equal_nan=True)
        assert np.array_equal(p.positions, single.positions, equal_nan=True)
        assert np.array_equal(p.normals, single.normals, equal_nan=True)
        assert np.isfinite(p.data).mean() > 0.5
        np.testing.assert_allclose(p.spacing, SPACING)
        assert p.metadata["qc"]["ok"] and p.metadata["frame"] == k
        m = Z.open_movie(out).mesh(k)
        assert np.array_equal(m.vertices, res.meshes[k].vertices) and np.allclose(m.uv, ref.uv)
    # the geometry is per frame: the sphere grows, so do its positions
    r = [np.nanmax(np.linalg.norm(ntc.read_projection(out, t=k).positions - CENTER[:, None, None], axis=0))
         for k in range(T)]
    np.testing.assert_allclose(r, [radius(k) for k in range(T)], rtol=0.02)
    store = Z.open_movie(out)
    assert store.parameters["size"] == [SIZE, SIZE] and store.parameters["method"] == "shrinkwrap"
    assert list(store.qc()["frame"]) == [0, 1, 2]
    with pytest.raises(InputError, match="t="):
        ntc.read_projection(out)


def test_store_read_by_ome_zarr(movie, tmp_path):
    from ome_zarr.io import parse_url
    from ome_zarr.reader import Reader

    path, data, meshes = movie
    for ngff in ("0.4", "0.5"):
        out = tmp_path / f"m{ngff}.ome.zarr"
        ntc.batch_project(path, meshes, size=SIZE, offsets=(0.0, 2.0), out=out, ngff=ngff)
        nodes = list(Reader(parse_url(str(out)))())
        img = nodes[0]
        arr = np.asarray(img.data[0])
        assert arr.shape == (T, 2, 2, SIZE, SIZE)
        assert np.array_equal(arr[1], ntc.read_projection(out, t=1).data, equal_nan=True)
        ms = img.metadata
        assert [a["name"] for a in ms["axes"]] == ["t", "c", "z", "y", "x"]
        scale = ms["coordinateTransformations"][0][0]["scale"]
        assert scale[2] == 2.0 and 0.3 < scale[3] < 3.0  # the layer step; a nominal pixel in µm
        assert ms["name"] == ["channel 0", "channel 1"] or ms.get("channel_names") in (None, ["channel 0", "channel 1"])


def test_resume_lock_and_overwrite(movie, tmp_path):
    path, data, meshes = movie
    out = tmp_path / "m.ome.zarr"
    kw = dict(size=SIZE, out=out)
    ntc.batch_project(path, meshes, **kw)
    msgs = []
    res = ntc.batch_project(path, meshes, progress=lambda d, n, m: msgs.append(m), **kw)  # resume: all skipped
    assert res.metadata["counts"] == {"done": 0, "failed": 0, "skipped": 3}
    assert "skipped 3" in msgs[-1]
    with pytest.raises(OutputExistsError, match="overwrite"):
        ntc.batch_project(path, meshes, resume=False, **kw)
    with pytest.raises(InputError, match="size"):
        ntc.batch_project(path, meshes, size=SIZE + 2, out=out)
    fd = Z.lock_store(out)  # another run holds the store
    try:
        with pytest.raises(Z.StoreBusyError, match="another run"):
            ntc.batch_project(path, meshes, **kw)
    finally:
        os.close(fd)
    res = ntc.batch_project(path, meshes, size=SIZE + 2, out=out, overwrite=True)
    assert res.data.shape[-1] == SIZE + 2 and res.metadata["counts"]["done"] == 3
    with pytest.raises(InputError, match="ome.zarr"):
        ntc.batch_project(path, meshes, size=SIZE, out=tmp_path / "x.tif")


_CHILD = """
import os, signal, sys
import napari_tissue_cartography as ntc
from napari_tissue_cartography.io import zarr as Z
sys.path.insert(0, {tests!r})
from test_movies import sphere, SIZE, T
orig = Z.MovieStore.write_frame
def write_frame(self, t, projection, mesh, qc):
    if t == 1:  # frame 0 is complete; die with frame 1 half written (data, no status)
        self._group["0"][t] = projection.data
        os.kill(os.getpid(), signal.SIGKILL)
    return orig(self, t, projection, mesh, qc)
Z.MovieStore.write_frame = write_frame
ntc.batch_project({path!r}, [sphere(t, uv=False) for t in range(T)], sphere(0), size=SIZE,
                  offsets=(-1.0, 1.0), out={out!r})
"""


def test_resume_after_sigkill_equals_clean_run(movie, tmp_path):
    path, data, meshes = movie
    targets = [sphere(t, uv=False) for t in range(T)]
    kw = dict(size=SIZE, offsets=(-1.0, 1.0))
    clean = tmp_path / "clean.ome.zarr"
    ntc.batch_project(path, targets, meshes[0], out=clean, **kw)
    out = tmp_path / "killed.ome.zarr"
    code = _CHILD.format(tests=os.path.dirname(__file__), path=str(path), out=str(out))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, capture_output=True, timeout=300)
    assert r.returncode == -9, r.stderr.decode()[-2000:]
    st = Z.open_movie(out)
    assert st.status().tolist() == [1, 0, 0]  # frame 1 half written is not complete
    with pytest.raises(InputError, match="not complete"):
        ntc.read_projection(out, t=1)
    res = ntc.batch_project(path, targets, meshes[0], out=out, **kw)
    assert res.metadata["counts"] == {"done": 2, "failed": 0, "skipped": 1}
    _same_store(clean, out)


def test_measure_movie_per_frame_geometry(movie, tmp_path):
    path, data, meshes = movie
    out = tmp_path / "m.ome.zarr"
    ntc.batch_project(path, meshes, size=SIZE, out=out)  # each frame's own UV: the sphere grows
    projs = [ntc.read_projection(out, t=k) for k in range(T)]
    labels = np.zeros((T, SIZE, SIZE), np.int32)
    for k in range(T):
        labels[k][projs[k].mask] = 1
        labels[k, 8:16, 8:16] = 2  # the same pixels every frame: a patch that grows with the sphere
    labels[1] = 0  # a frame without labels adds no rows
    tab = ntc.measure_labels(out, labels)
    assert list(tab["frame"]) == [0, 0, 2, 2] and list(tab["label"]) == [1, 2, 1, 2]
    for k in (0, 2):
        af = ntc.area_factor(projs[k])
        for lab in (1, 2):
            row = tab[(tab["frame"] == k) & (tab["label"] == lab)].iloc[0]
            np.testing.assert_allclose(row["area_um2"], np.nansum(af[labels[k] == lab]), rtol=1e-9)
    a0, a2 = (tab[(tab["frame"] == k) & (tab["label"] == 1)]["area_um2"].item() for k in (0, 2))
    np.testing.assert_allclose(a2 / a0, (radius(2) / radius(0)) ** 2, rtol=0.01)  # 4πr² grows
    # the 24 px grid misses the layout's edge half-pixels and pole rows: 80 % of the mesh's area
    from napari_tissue_cartography._geometry import face_areas

    mesh_area = face_areas(meshes[0].vertices, meshes[0].faces).sum()
    assert 0.75 * mesh_area < a0 < mesh_area
    # a list of per-frame projections gives the same table
    tab2 = ntc.measure_labels(projs, labels)
    np.testing.assert_allclose(tab2["area_um2"], tab["area_um2"])
    with pytest.raises(InputError, match="T = 3"):
        ntc.measure_labels(out, labels[:2])


def test_local_cluster_equals_local_run(movie, tmp_path):
    pytest.importorskip("distributed")
    path, data, meshes = movie
    targets = [sphere(t, uv=False) for t in range(T)]
    kw = dict(size=SIZE, offsets=(0.0, 1.0))
    local = tmp_path / "local.ome.zarr"
    ntc.batch_project(path, targets, meshes[0], out=local, **kw)
    dist = tmp_path / "dist.ome.zarr"
    res = ntc.batch_project(path, targets, meshes[0], out=dist, scheduler=2, **kw)
    assert res.metadata["counts"]["done"] == T
    _same_store(local, dist)
