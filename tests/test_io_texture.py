"""PNG textures for Blender: orientation (checked with trimesh's OBJ texture lookup), scaling, files."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from PIL import Image

import napari_tissue_cartography as ntc
from napari_tissue_cartography import OutputExistsError, Projection


def _uv_projection(h=32, w=48, grid="btc", layers=2):
    """A projection whose channel 0 is f = u + 2 v at each pixel's UV (channel 1: 3 - f), NaN in
    the top-left corner block (outside the layout)."""
    i, j = np.mgrid[0:h, 0:w]
    if grid == "btc":
        u, v = j / (w - 1), 1 - i / (h - 1)
    else:
        u, v = (j + 0.5) / w, 1 - (i + 0.5) / h
    f = (u + 2 * v).astype(np.float32)
    data = np.stack([np.stack([f + la for la in range(layers)]), np.stack([3 - f] * layers)])
    data[:, :, :4, :4] = np.nan
    pos = np.zeros((3, h, w), np.float32)
    return Projection(data=data, positions=pos, normals=pos + 1, offsets=np.arange(layers, dtype=float), grid=grid,
                      channel_names=["mem brane", "nuclei"]), u, v


def test_png_pixels_are_the_projection_at_blender_uv(tmp_path):
    proj, u, v = _uv_projection()
    paths = ntc.write_projection(proj, tmp_path / "p.tif", png=True, png_limits=(0.0, 4.0))
    names = [p.name for p in paths["png"]]
    assert names == ["p_mem_brane_l0.png", "p_mem_brane_l1.png", "p_nuclei_l0.png", "p_nuclei_l1.png"]
    img = Image.open(paths["png"][0])
    assert img.mode == "L" and img.size == (48, 32)
    # trimesh samples an OBJ texture as Blender does (image top at v = 1): at the UV of pixel
    # (i, j) of the btc grid it must read exactly that pixel's value
    rng = np.random.default_rng(0)
    ii, jj = rng.integers(4, 32, 200), rng.integers(4, 48, 200)
    uv = np.column_stack([u[ii, jj], v[ii, jj]])
    got = trimesh.visual.color.uv_to_color(uv, img)[:, 0].astype(int)
    want = np.rint((u[ii, jj] + 2 * v[ii, jj]) / 4 * 255).astype(int)
    assert np.array_equal(got, want)
    flipped = trimesh.visual.color.uv_to_color(uv, Image.fromarray(np.flipud(np.asarray(img))))[:, 0]
    assert np.abs(flipped.astype(int) - want).mean() > 20  # the other orientation is far off
    a = np.asarray(img)
    assert a[0, -1] == np.rint(3 / 4 * 255) and a[-1, 0] == 0 and np.all(a[:4, :4] == 0)  # v = 1 on top; NaN -> 0
    layer1 = np.asarray(Image.open(paths["png"][1]))
    assert np.array_equal(layer1[5:, 5:].astype(int), np.rint((proj.data[0, 1, 5:, 5:] / 4) * 255).astype(int))


def test_png_scaling_percentiles_sidecar_and_16_bit(tmp_path):
    proj, _, _ = _uv_projection(grid="center", layers=1)
    paths = ntc.write_projection(proj, tmp_path / "q", png=True, png_bits=16, png_percentiles=(2, 98))
    assert [p.name for p in paths["png"]] == ["q_mem_brane.png", "q_nuclei.png"]
    side = json.loads(paths["sidecar"].read_text())["png_textures"]
    assert "row 0 is v = 1" in side["scaling"]
    for k, entry in enumerate(side["files"]):
        fin = proj.data[k][np.isfinite(proj.data[k])]
        lo, hi = np.percentile(fin, (2, 98))
        assert entry["file"] == paths["png"][k].name and entry["bits"] == 16 and entry["offset_um"] == 0.0
        assert np.isclose(entry["vmin"], lo) and np.isclose(entry["vmax"], hi)
        a = np.asarray(Image.open(paths["png"][k])).astype(np.int64)
        assert a.max() == 65535 and a.shape == (32, 48)
        want = np.rint(np.clip((proj.data[k, 0].astype(np.float64) - lo) / (hi - lo), 0, 1) * 65535)
        inside = np.isfinite(proj.data[k, 0])
        assert np.array_equal(a[inside], want[inside].astype(np.int64)) and np.all(a[~inside] == 0)
    # the projection still reads back (the PNGs are extra files)
    assert np.allclose(ntc.read_projection(tmp_path / "q").data, proj.data, equal_nan=True)


def test_png_texture_on_a_projected_sphere(tmp_path):
    """End to end: the PNG sampled at each vertex's UV (Blender's lookup) shows the intensity
    of the volume at that vertex."""
    spacing = 1.0
    z, y, x = np.mgrid[0:61, 0:61, 0:61].astype(np.float32)
    vol = ntc.Volume((y + 0.5 * z)[None], (spacing,) * 3)  # varies along v (Y, the poles) and u (Z)
    mesh = ntc.datasets.ellipsoid_mesh((30, 30, 30), (20, 20, 20), 24, 48)
    proj = ntc.project(vol, mesh, 256, grid="btc")
    paths = ntc.write_projection(proj, tmp_path / "s.tif", png=True, png_limits=(10.0, 80.0))
    img = Image.open(paths["png"][0])
    corners = mesh.uv_faces.reshape(-1)
    verts = mesh.faces.reshape(-1)
    p = mesh.vertices[verts]
    keep = (np.abs(p[:, 1] - 30) < 19)  # away from the poles (one vertex, many UVs)
    uv = mesh.uv[corners[keep]]
    want = (p[keep, 1] + 0.5 * p[keep, 0] - 10) / 70 * 255
    got = trimesh.visual.color.uv_to_color(uv, img)[:, 0].astype(float)
    err = np.abs(got - want)
    assert np.median(err) < 1.5 and np.percentile(err, 95) < 3.0
    bad = trimesh.visual.color.uv_to_color(uv, Image.fromarray(np.flipud(np.asarray(img))))[:, 0]
    assert np.median(np.abs(bad - want)) > 20


def test_png_refuses_to_overwrite_and_bad_options(tmp_path):
    proj, _, _ = _uv_projection(layers=1)
    (tmp_path / "r_nuclei.png").write_bytes(b"mine")
    with pytest.raises(OutputExistsError, match=r"r_nuclei\.png: file exists"):
        ntc.write_projection(proj, tmp_path / "r.tif", png=True)
    assert sorted(q.name for q in tmp_path.iterdir()) == ["r_nuclei.png"]  # nothing else written
    paths = ntc.write_projection(proj, tmp_path / "r.tif", png=True, overwrite=True)
    assert np.asarray(Image.open(paths["png"][1])).shape == (32, 48)
    with pytest.raises(ntc.InputError, match=r"png_bits: expected 8 or 16, got 12"):
        ntc.write_projection(proj, tmp_path / "x.tif", png=True, png_bits=12)
    with pytest.raises(ntc.InputError, match=r"png_limits: expected vmin < vmax"):
        ntc.write_projection(proj, tmp_path / "x.tif", png=True, png_limits=(5, 1))
    with pytest.raises(ntc.InputError, match=r"png_percentiles: expected 0 <= lo < hi <= 100"):
        ntc.write_projection(proj, tmp_path / "x.tif", png=True, png_percentiles=(50, 10))
    assert not (tmp_path / "x.tif").exists()


def test_save_step_and_cli_write_pngs(tmp_path):
    import tifffile

    from napari_tissue_cartography.cli import main
    from napari_tissue_cartography.viewer._steps import save_step
    from napari_tissue_cartography.viewer._worker import drain

    proj, _, _ = _uv_projection(layers=1)
    written = drain(save_step(tmp_path, basename="t", projection=proj, png=True, png_bits=16))
    pngs = sorted(p for p in written if p.endswith(".png"))
    assert [p.rsplit("/", 1)[1] for p in pngs] == ["t_projection_mem_brane.png", "t_projection_nuclei.png"]
    assert np.asarray(Image.open(pngs[0])).dtype == np.uint16
    # the CLI: a PLY mesh with UV (read_mesh), --png
    mesh = ntc.datasets.ellipsoid_mesh((10, 10, 10), (6, 6, 6), 8, 16)
    from napari_tissue_cartography import split_seams

    flat, _, _ = split_seams(mesh)
    import igl

    igl.writePLY(str(tmp_path / "m.ply"), flat.vertices, flat.faces, UV=flat.uv)
    tifffile.imwrite(tmp_path / "v.tif", np.mgrid[0:21, 0:21, 0:21][1].astype(np.float32))
    rc = main(["project", str(tmp_path / "v.tif"), str(tmp_path / "m.ply"), "--size", "16", "--out",
               str(tmp_path / "c.tif"), "--png", "--spacing", "1", "1", "1"])
    a = np.asarray(Image.open(tmp_path / "c_channel_0.png"))
    assert rc == 0 and a.shape == (16, 16) and a.max() == 255
