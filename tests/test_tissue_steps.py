"""The tissue steps behind the widgets (height map preview and mesh, snap to the signal,
reduce, curvature/thickness maps) and the projection files that carry their maps."""

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography.io import read_projection, write_projection
from napari_tissue_cartography.io.projection import projection_paths
from napari_tissue_cartography.viewer import _steps as s
from napari_tissue_cartography.viewer._measure import attach_maps, curvature_step, thickness_step
from napari_tissue_cartography.viewer._worker import drain

SP = (1.0, 0.5, 0.5)
SHAPE = (30, 64, 72)


def wavy_truth(y, x):
    """µm along Z of the synthetic sheet at lateral µm (y, x)."""
    return 14.0 + 4.0 * np.sin(2 * np.pi * x / 24.0) * np.cos(2 * np.pi * y / 40.0)


def wavy_volume(noise=0.05, seed=0, texture=False, flat=False):
    z, y, x = np.meshgrid(*(np.arange(n) * sp for n, sp in zip(SHAPE, SP)), indexing="ij")
    h = 14.0 if flat else wavy_truth(y, x)
    img = np.exp(-((z - h) ** 2) / (2 * 1.2 ** 2))
    if texture:  # cells on the sheet: in-focus texture where the sheet is
        img *= 1.0 + 0.8 * np.random.default_rng(seed + 1).random(SHAPE[1:])[None]
    img += noise * np.random.default_rng(seed).standard_normal(img.shape)
    return ntc.Volume(img.astype(np.float32)[None], spacing=SP, channel_names=["membrane"])


def run(gen):
    return drain(gen)


def test_height_preview_recovers_the_wavy_sheet():
    vol = wavy_volume()
    (data, kw, kind), = run(s.height_preview_step(vol, method="local mean maximum", bin=2, median=3))
    assert kind == "image" and data.shape == (32, 36)
    rows = kw["translate"][0] + kw["scale"][0] * np.arange(data.shape[0])
    cols = kw["translate"][1] + kw["scale"][1] * np.arange(data.shape[1])
    truth = wavy_truth(rows[:, None], cols[None, :])
    rms = float(np.sqrt(np.nanmean((data - truth) ** 2)))
    assert rms < 0.5 * SP[0]  # well within one voxel along Z
    assert kw["metadata"]["ntc_kept_fraction"] == 1.0


def test_height_mesh_step_is_an_open_disk_with_uv():
    vol = wavy_volume()
    (data, kw, kind), = run(s.height_mesh_step(vol, method="local std maximum", bin=2, smoothness=1.0,
                                               name="sheet", inputs=["membrane"]))
    mesh = kw["metadata"]["ntc_mesh"]
    assert mesh.has_uv
    q = kw["metadata"]["ntc_quality"]
    assert not q["closed"] and q["n_boundary_loops"] == 1 and q["n_components"] == 1
    v = mesh.vertices
    assert np.sqrt(np.mean((v[:, 0] - wavy_truth(v[:, 1], v[:, 2])) ** 2)) < 1.0
    assert kw["metadata"]["ntc_history"][-1]["step"] == "height_map"


def test_refine_step_lands_a_flat_sheet_on_the_signal():
    vol = wavy_volume(noise=0.0)
    # a flat sheet at z = 14 µm, snapped onto the wavy one (±4 µm wave, search ±6 µm)
    (_, kw0, _), = run(s.height_mesh_step(vol, bin=4, name="sheet"))
    m0 = kw0["metadata"]["ntc_mesh"]
    start = m0.copy(vertices=np.column_stack([np.full(m0.n_vertices, 14.0), m0.vertices[:, 1:]]))
    (_, kw, _), = run(s.refine_step(start, vol, search_um=6.0, smoothness=0.5, iterations=3, name="snapped"))
    out = kw["metadata"]["ntc_mesh"]
    assert np.array_equal(out.faces, start.faces)
    err0 = start.vertices[:, 0] - wavy_truth(start.vertices[:, 1], start.vertices[:, 2])
    err = out.vertices[:, 0] - wavy_truth(out.vertices[:, 1], out.vertices[:, 2])
    inner = np.all(out.vertices[:, 1:] > 3.0, axis=1) & (out.vertices[:, 1] < 28) & (out.vertices[:, 2] < 32)
    assert np.sqrt(np.mean(err0[inner] ** 2)) > 2.0
    assert np.sqrt(np.mean(err[inner] ** 2)) < 0.6
    assert "moved" in kw["metadata"]["ntc_refine_text"]


def _sheet_mesh(vol):
    (_, kw, _), = run(s.height_mesh_step(vol, method="local mean maximum", bin=2, name="sheet"))
    return kw["metadata"]["ntc_mesh"]


def test_project_step_reduce_and_best_focus_files(tmp_path):
    vol = wavy_volume()
    mesh = _sheet_mesh(vol)
    full = run(s.project_step(vol, mesh, size=48, offsets="-2:2:1", texture=False, name="p"))
    pfull = full[0][1]["metadata"]["ntc_projection"]
    mx = run(s.project_step(vol, mesh, size=48, offsets="-2:2:1", texture=False, name="m", reduce="max"))
    pmax = mx[0][1]["metadata"]["ntc_projection"]
    assert pmax.data.shape == (1, 1, 48, 48)
    np.testing.assert_array_equal(pmax.data[:, 0], np.nanmax(pfull.data, axis=1))
    assert pmax.metadata["ntc_history"][-1]["reduce"] == "max"
    # best focus: a flat textured sheet (cells in focus on it), seen through its height map
    tex = wavy_volume(texture=True, flat=True)
    bf = run(s.project_step(tex, _sheet_mesh(tex), size=48, offsets="-2:2:1", texture=False, name="b", reduce="best_focus"))
    names = [t[1]["name"] for t in bf]
    assert names == ["b membrane", "b positions", "b normals", "b best focus"]
    focus = bf[-1][0]
    pb = bf[0][1]["metadata"]["ntc_projection"]
    idx = pb.metadata["best_focus_layer"][0]
    np.testing.assert_array_equal(np.isnan(focus), idx < 0)
    np.testing.assert_array_equal(focus[idx >= 0], np.arange(-2.0, 3.0)[idx[idx >= 0]])
    # the sheet lies on the signal: offset 0 is the sharpest layer on most pixels
    assert np.mean(focus[idx >= 0] == 0.0) > 0.5
    # saved: the map is its own tif beside the projection, not in the JSON sidecar
    paths = write_projection(pb, tmp_path / "bf.tif")
    assert paths["best_focus_layer"].name == "bf_best_focus_layer.tif"
    side = paths["sidecar"].read_text()
    assert "best_focus_layer" in side and len(side) < 20_000
    back = read_projection(tmp_path / "bf.tif")
    np.testing.assert_array_equal(back.metadata["best_focus_layer"], pb.metadata["best_focus_layer"])
    assert back.metadata["best_focus_layer"].shape == (1, 48, 48)
    with pytest.raises(ntc.OutputExistsError):
        write_projection(pb, tmp_path / "bf.tif")


def test_curvature_and_thickness_maps_saved_with_the_projection(tmp_path):
    vol = wavy_volume()
    mesh = _sheet_mesh(vol)
    proj = ntc.project(vol, mesh, 40)
    tuples = run(curvature_step(mesh, radius=2, projection=proj, name="sheet"))
    assert [t[2] for t in tuples] == ["surface"] + ["image"] * 4
    k = tuples[0][1]["metadata"]["ntc_curvature"]
    assert np.all(np.isfinite(k["mean"])) and np.allclose(k["gaussian"], k["k1"] * k["k2"], atol=1e-9)
    imgs = {t[1]["metadata"]["ntc_map"]: t[0] for t in tuples[1:]}
    ref = ntc.vertex_field_to_uv(mesh, k["mean"], 40)
    np.testing.assert_allclose(imgs["curvature_mean"], ref, rtol=1e-5, atol=1e-7)
    # thickness between the sheet and its parallel sheet 1.5 µm along the normals
    upper = mesh.copy(vertices=mesh.vertices + 1.5 * np.asarray(mesh.normals))
    tt = run(thickness_step(mesh, upper, projection=proj, name="sheet", outer_name="upper"))
    d = tt[0][1]["metadata"]["ntc_thickness"]
    assert np.median(d) == pytest.approx(1.5, abs=0.05) and d.max() <= 1.5 + 1e-6
    names = attach_maps(proj, tuples) + attach_maps(proj, tt)
    assert names == ["curvature_mean", "curvature_gaussian", "curvature_k1", "curvature_k2", "thickness"]
    paths = projection_paths(tmp_path / "p.tif", proj)
    assert {p.name for p in paths.values()} >= {"p_thickness.tif", "p_curvature_mean.tif"}
    written = run(s.save_step(tmp_path, basename="t", projection=proj))
    assert any(p.endswith("t_projection_thickness.tif") for p in written)
    back = read_projection(tmp_path / "t_projection.tif")
    np.testing.assert_allclose(back.metadata["maps"]["thickness"], imgs_t := tt[1][0], equal_nan=True)
    assert imgs_t.shape == (40, 40)
    with pytest.raises(ntc.InputError, match="save:.*exists"):
        run(s.save_step(tmp_path, basename="t", projection=proj))


def test_session_replays_height_map_and_refine(tmp_path):
    from napari_tissue_cartography.pipeline import replay_session

    vol = wavy_volume()
    import tifffile

    tifffile.imwrite(tmp_path / "w.tif", vol.data[0], imagej=True, resolution=(2.0, 2.0),
                     metadata={"spacing": 1.0, "unit": "micron", "axes": "ZYX"})
    steps = [dict(step="load_volume", path=str(tmp_path / "w.tif"), names=["membrane"]),
             dict(step="height_map", input=["membrane"], name="sheet", axis=0, method="max_mean", bin=2),
             dict(step="refine_to_signal", input="sheet", images=["membrane"], name="snapped", search_um=2.0)]
    objs = replay_session({"steps": steps}, base_dir=tmp_path)
    assert isinstance(objs["snapped"], ntc.Mesh) and objs["snapped"].has_uv
