"""A session started from the synthetic sample (the path of docs/scripting.md) replays headless."""

import numpy as np

import napari_tissue_cartography as ntc
from napari_tissue_cartography.io.session import read_session, write_session
from napari_tissue_cartography.pipeline import replay_session
from napari_tissue_cartography.viewer._sample import embryo_mesh_sample, embryo_sample
from napari_tissue_cartography.viewer._steps import HISTORY_KEY, merge_histories


def test_sample_layers_carry_a_replayable_record(tmp_path):
    tuples = embryo_sample() + embryo_mesh_sample()
    history = merge_histories(*[t[1]["metadata"][HISTORY_KEY] for t in tuples])
    assert [h["step"] for h in history] == ["load_sample", "load_sample"]
    steps = history + [dict(step="project", images=["membrane", "nuclei"], surface="embryo mesh", name="projection",
                            size=[48, 64], offsets=[-2.0, 0.0], grid="center")]
    path = write_session({"steps": steps}, tmp_path / "s_session.json")
    objects = replay_session(read_session(path), base_dir=tmp_path)

    vol, mesh = ntc.datasets.synthetic_embryo(), ntc.datasets.embryo_mesh()
    membrane = objects["membrane"]
    assert isinstance(membrane, ntc.Volume) and list(membrane.channel_names) == ["membrane"]
    np.testing.assert_array_equal(np.asarray(membrane.data[0]), np.asarray(vol.data[0]))
    np.testing.assert_array_equal(objects["embryo mesh"].vertices, mesh.vertices)
    expected = ntc.project(vol, mesh, (48, 64), offsets=(-2.0, 0.0))
    assert objects["projection"].data.shape == (2, 2, 48, 64)
    np.testing.assert_allclose(objects["projection"].data, expected.data, equal_nan=True)
    assert np.isfinite(expected.data).mean() > 0.3


def test_unknown_sample_dataset_is_an_input_error(tmp_path):
    import pytest

    with pytest.raises(ntc.InputError, match=r"steps\[0\] \(load_sample\): dataset 'nope'"):
        replay_session({"steps": [{"step": "load_sample", "dataset": "nope", "names": ["a"]}]}, base_dir=tmp_path)
    with pytest.raises(ntc.InputError, match="1 layer names for 2 channels"):
        replay_session({"steps": [{"step": "load_sample", "dataset": "synthetic_embryo", "names": ["a"]}]},
                       base_dir=tmp_path)
