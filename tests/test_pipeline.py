"""The one meshing recipe: the napari step, ntc batch and the pipeline give the same mesh."""

import json
import threading

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography import batch as B  # noqa: F401
from napari_tissue_cartography.batch._inputs import _mesh_from_recipe
from napari_tissue_cartography.errors import Cancelled, InputError
from napari_tissue_cartography.pipeline import (
    MeshRecipe,
    mesh_from_volume,
    mesh_from_volume_with_quality,
    segment_volume,
)


def blob_volume(shape=(40, 36, 32), spacing=(1.5, 1.0, 1.0)):
    zz, yy, xx = np.meshgrid(*[np.arange(n) * s for n, s in zip(shape, spacing)], indexing="ij")
    r = ((zz - 30.0) / 18) ** 2 + ((yy - 18.0) / 12) ** 2 + ((xx - 16.0) / 10) ** 2
    rng = np.random.default_rng(3)
    data = (r < 1).astype(np.float32) * 100 + 10 + rng.normal(0, 3, shape).astype(np.float32)
    return ntc.Volume(data[None], spacing=spacing)


def _step_mesh(vol, **kw):
    from napari_tissue_cartography.viewer import _steps as s
    from napari_tissue_cartography.viewer._worker import drain

    (data, meta, kind), = drain(s.mesh_step(vol, **kw))
    m = meta["metadata"]["ntc_mesh"]  # the float64 mesh behind the float32 layer data
    return (m.vertices, m.faces), meta["metadata"]


def test_same_mesh_through_viewer_step_batch_and_pipeline():
    vol = blob_volume()
    recipe = MeshRecipe(sigma=2.0, smooth_iterations=5, target_edge_length=2.5)
    direct = mesh_from_volume(vol, recipe)
    # the viewer's step function with the same settings
    data, meta = _step_mesh(vol, method="threshold", threshold=None, sigma=2.0, channel=0, downsample=1, smooth_iterations=5,
                             target_edge_length=2.5)
    verts, faces = data[0], data[1]
    assert np.array_equal(verts, direct.vertices) and np.array_equal(faces, direct.faces)
    assert MeshRecipe.from_dict(meta["ntc_recipe"]) == recipe
    # batch, from the recipe object and from its JSON form
    for r in (recipe, json.loads(json.dumps(recipe.to_dict()))):
        m = _mesh_from_recipe(vol, r)
        assert np.array_equal(m.vertices, direct.vertices) and np.array_equal(m.faces, direct.faces)
    # the widget's defaults are the recipe's defaults
    data0, _ = _step_mesh(vol)
    d0 = mesh_from_volume(vol)
    assert np.array_equal(data0[0], d0.vertices) and np.array_equal(data0[1], d0.faces)
    assert d0.n_faces != direct.n_faces


def test_shell_and_mask_routes_match_the_step():
    vol = blob_volume()
    mask = segment_volume(vol, MeshRecipe(sigma=1.0))
    labels = ntc.Volume(mask.astype(np.uint8)[None], spacing=vol.spacing)
    m = mesh_from_volume(labels, MeshRecipe(method="mask", smooth_iterations=3))
    data, _ = _step_mesh(labels, sigma=2.0, smooth_iterations=3, is_mask=True)
    assert np.array_equal(data[0], m.vertices) and np.array_equal(data[1], m.faces)
    # a thick shell: the sheet between two ellipsoids, meshed through its middle
    zz, yy, xx = np.meshgrid(*[np.arange(n, dtype=float) for n in (40, 40, 40)], indexing="ij")
    rr = np.sqrt((zz - 20) ** 2 + (yy - 20) ** 2 + (xx - 20) ** 2)
    shell = ntc.Volume((((rr > 9) & (rr < 13)) * 100.0 + 5)[None].astype(np.float32), spacing=(1, 1, 1))
    r = MeshRecipe(surface="shell middle", sigma=0.0, smooth_iterations=0)
    ms = mesh_from_volume(shell, r)
    data, _ = _step_mesh(shell, sigma=0.0, smooth_iterations=0, surface="shell middle")
    assert np.array_equal(data[0], ms.vertices) and np.array_equal(data[1], ms.faces)
    assert abs(np.linalg.norm(ms.vertices - 20, axis=1).mean() - 11.0) < 0.5


def test_old_batch_recipe_form_is_read_with_its_own_defaults():
    vol = blob_volume()
    old = {"segment": {"threshold": 50.0}, "marching_cubes": {}}
    m = _mesh_from_recipe(vol, old)
    ref = ntc.marching_cubes(ntc.segment(vol, threshold=50.0), spacing=vol.spacing, largest_component=True)
    assert np.array_equal(m.vertices, ref.vertices) and np.array_equal(m.faces, ref.faces)
    with pytest.raises(InputError, match="unsupported keys"):
        _mesh_from_recipe(vol, {"segment": {"thresh": 50.0}})


def test_recipe_dict_round_trip_and_bad_fields():
    r = MeshRecipe(threshold=40, downsample=(1, 2, 2), channel="membrane", target_edge_length=3)
    d = r.to_dict()
    assert json.loads(json.dumps(d)) == d and MeshRecipe.from_dict(d) == r
    assert d["threshold"] == 40.0 and d["downsample"] == [1, 2, 2]
    assert MeshRecipe().threshold == "otsu" and MeshRecipe(threshold=None).threshold == "otsu"
    assert MeshRecipe(target_edge_length=0).target_edge_length is None
    with pytest.raises(InputError, match=r"unknown keys \['sigmaa', 'zzz'\]"):
        MeshRecipe.from_dict({"sigmaa": 1.0, "zzz": 2})
    with pytest.raises(InputError, match="surface"):
        MeshRecipe(surface="hollow")
    with pytest.raises(InputError, match="sigma"):
        MeshRecipe(sigma=float("nan"))
    with pytest.raises(InputError, match="smooth_iterations"):
        MeshRecipe(smooth_iterations=2.5)
    with pytest.raises(InputError, match="target_edge_length"):
        MeshRecipe(target_edge_length=-1.0)
    with pytest.raises(InputError, match="method"):
        MeshRecipe(method="magic")
    with pytest.raises(dataclasses_frozen_error()):
        r.sigma = 3.0


def dataclasses_frozen_error():
    import dataclasses

    return dataclasses.FrozenInstanceError


def test_quality_once_progress_and_cancel():
    vol = blob_volume()
    msgs = []
    res = mesh_from_volume_with_quality(vol, MeshRecipe(smooth_iterations=2),
                                        progress=lambda d, t, m: msgs.append(m))
    assert res.quality == ntc.mesh_quality(res.mesh)
    assert res.quality["closed"] and res.quality["outward"] and res.quality["genus"] == 0
    assert msgs[:3] == ["segmenting", "marching cubes", "smoothing"] and "checking quality" in msgs
    ev = threading.Event()
    ev.set()
    with pytest.raises(Cancelled):
        mesh_from_volume(vol, cancel=ev)
    calls = []

    def cancel_after_segmenting():
        calls.append(1)
        return len(calls) > 1

    with pytest.raises(Cancelled):
        mesh_from_volume(vol, cancel=cancel_after_segmenting)
    with pytest.raises(InputError, match="empty"):
        mesh_from_volume(vol, MeshRecipe(method="mask", channel=0), mask=np.zeros(vol.shape[1:], bool))


def test_cleanup_of_small_components():
    vol = blob_volume()
    d = vol.data.copy()
    d[0, 2:5, 2:5, 2:5] = 110.0  # a speck
    v2 = ntc.Volume(d, spacing=vol.spacing)
    base = MeshRecipe(largest_component=False, smooth_iterations=0, sigma=0.0, threshold=50.0)
    assert ntc.mesh_quality(mesh_from_volume(v2, base))["n_components"] == 2
    for r in (base.replace(largest_mesh_component=True), base.replace(min_component_faces=200)):
        assert ntc.mesh_quality(mesh_from_volume(v2, r))["n_components"] == 1
