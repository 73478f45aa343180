"""io.movie: every frame of a movie file, lazily, with one calibration warning."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import tifffile

from napari_tissue_cartography.errors import InputError, InputWarning
from napari_tissue_cartography.io.movie import is_ilastik_export, movie_n_frames, read_frames


def test_tif_hyperstack_frames(tmp_path):
    a = np.arange(3 * 4 * 2 * 5 * 6, dtype=np.uint16).reshape(3, 4, 2, 5, 6)  # T Z C Y X
    p = tmp_path / "t.tif"
    tifffile.imwrite(p, a, imagej=True, metadata={"axes": "TZCYX", "spacing": 2.0, "unit": "um"}, resolution=(2, 2))
    frames = read_frames(p)
    assert len(frames) == 3 == movie_n_frames(p)
    for k, fr in enumerate(frames):
        np.testing.assert_array_equal(fr.data, a[k].transpose(1, 0, 2, 3))
        np.testing.assert_allclose(fr.spacing, (2.0, 0.5, 0.5))
    lazy = read_frames(p, lazy=True)
    assert not all(type(fr.data) is np.ndarray for fr in lazy)
    np.testing.assert_array_equal(np.asarray(lazy[1].data), frames[1].data)


def test_uncalibrated_movie_warns_once(tmp_path):
    p = tmp_path / "plain.tif"
    tifffile.imwrite(p, np.zeros((4, 3, 5, 6), np.uint8), photometric="minisblack")
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        frames = read_frames(p, axes="TZYX")
    assert len(frames) == 4
    assert sum(issubclass(w.category, InputWarning) and "1 µm" in str(w.message) for w in rec) == 1


def test_single_volume_is_one_frame(tmp_path):
    p = tmp_path / "z.tif"
    tifffile.imwrite(p, np.ones((4, 5, 6), np.float32), imagej=True, metadata={"axes": "ZYX", "spacing": 1.0})
    (fr,) = read_frames(p, spacing=(1, 2, 3))
    assert fr.shape == (1, 4, 5, 6) and tuple(fr.spacing) == (1.0, 2.0, 3.0)


def test_ilastik_time_lapse(tmp_path):
    import h5py

    data = np.random.default_rng(0).random((5, 3, 4, 6, 2)).astype(np.float32)  # t z y x c
    p = tmp_path / "probs.h5"
    with h5py.File(p, "w") as f:
        f.create_dataset("exported_data", data=data).attrs["axistags"] = json.dumps({"axes": [{"key": k} for k in "tzyxc"]})
    assert is_ilastik_export(p) and not is_ilastik_export(tmp_path / "nope.h5")
    frames = read_frames(p, spacing=1.0)
    assert len(frames) == 5 and frames[0].n_channels == 2
    np.testing.assert_allclose(frames[3].data, data[3].transpose(3, 0, 1, 2))


def test_bad_kind(tmp_path):
    with pytest.raises(InputError, match="kind"):
        read_frames(tmp_path / "x.tif", kind="movie")
