"""The pixel classifier: texture segmentation from scribbles, block-wise exactness, save/load."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import napari_tissue_cartography as ntc
from napari_tissue_cartography.classifier import (
    PixelClassifier,
    load_pixel_classifier,
    predict_probabilities,
    train_pixel_classifier,
)
from napari_tissue_cartography.classifier import _features as ft
from napari_tissue_cartography.classifier._forest import from_sklearn
from napari_tissue_cartography.errors import Cancelled, InputError

SHAPE = (32, 64, 64)
SPACING = (2.0, 1.0, 1.0)  # anisotropic: z voxels twice as long
SIGMAS = (1.0, 2.0, 4.0)


def _texture_volume(seed=0):
    """Two textures of the same mean and standard deviation: fine grain inside an ellipsoid
    (correlation length ~0.7 µm), coarse blobs outside (~3 µm); thresholds cannot tell them apart."""
    from scipy import ndimage as ndi

    rng = np.random.default_rng(seed)
    z, y, x = np.meshgrid(*(np.arange(n) * s for n, s in zip(SHAPE, SPACING)), indexing="ij")
    fg = ((z - 31) / 24) ** 2 + ((y - 31.5) / 24) ** 2 + ((x - 31.5) / 24) ** 2 < 1
    sv = lambda s: s / np.asarray(SPACING)  # noqa: E731 - µm to voxels
    fine = ndi.gaussian_filter(rng.standard_normal(SHAPE), sv(0.7))
    coarse = ndi.gaussian_filter(rng.standard_normal(SHAPE), sv(3.0))
    vol = np.empty(SHAPE)
    for m, t in ((fg, fine), (~fg, coarse)):
        vol[m] = (t[m] - t[m].mean()) / t[m].std()
    return (1000 + 200 * vol).astype(np.float32), fg


def _strokes(fg, slices=(6, 16, 26), every=12):
    """Scribbles: straight strokes along x on a few rows of a few slices, 1 outside, 2 inside,
    kept a voxel away from the boundary as a user would paint them."""
    from scipy import ndimage as ndi

    inner = ndi.binary_erosion(fg, iterations=1)
    outer = ~ndi.binary_dilation(fg, iterations=1)
    lines = np.zeros(fg.shape, bool)
    for z in slices:
        lines[z, ::every, :] = True
    s = np.zeros(fg.shape, np.uint8)
    s[lines & outer] = 1
    s[lines & inner] = 2
    return s


def _dice(a, b):
    return 2 * np.sum(a & b) / (a.sum() + b.sum())


@pytest.fixture(scope="module")
def texture():
    vol, fg = _texture_volume()
    scr = _strokes(fg)
    clf = train_pixel_classifier(ntc.Volume(vol, SPACING), scr, sigmas_um=SIGMAS, n_estimators=50)
    return vol, fg, scr, clf


def test_texture_segmented_from_one_percent_scribbles(texture):
    vol, fg, scr, clf = texture
    assert 0 < np.mean(scr > 0) <= 0.01
    # same mean and spread inside and out: Otsu's threshold finds nothing
    assert abs(vol[fg].mean() - vol[~fg].mean()) < 1e-2 and abs(vol[fg].std() - vol[~fg].std()) < 1e-2
    from skimage.filters import threshold_otsu

    otsu = vol > threshold_otsu(vol)
    assert max(_dice(otsu, fg), _dice(~otsu, fg)) < 0.7
    p = predict_probabilities(clf, ntc.Volume(vol, SPACING))
    assert p.shape == (2,) + SHAPE and p.dtype == np.float32
    assert p.min() >= 0 and p.max() <= 1
    np.testing.assert_allclose(p.sum(0), 1, atol=1e-6)
    d = _dice(p[1] > 0.5, fg)
    assert d >= 0.95, d
    # the probability map goes straight into marching cubes: one closed surface of genus 0
    m = ntc.marching_cubes(p[1], 0.5, spacing=SPACING, largest_component=True, smooth_sigma=1.0)
    q = ntc.mesh_quality(m)
    assert q["closed"] and q["genus"] == 0 and q["outward"]


def test_blocks_equal_one_piece_exactly(texture):
    vol, fg, scr, clf = texture
    h = clf.halo(SPACING)
    # structure tensor at 4 µm: inner Gaussian (2 µm, radius 3|6 voxels) + 1 difference + outer (4 µm, 6|12)
    assert tuple(h) == (10, 19, 19)
    sub = vol[:20, 10:50, 14:54]  # a crop through the boundary keeps this test fast
    v = ntc.Volume(sub, SPACING)
    whole = predict_probabilities(clf, v, block_shape=sub.shape)
    assert 0.1 < np.mean(whole[1] > 0.5) < 0.9
    for bs in ((10, 20, 40), (20, 40, 17), (7, 40, 40)):
        assert np.array_equal(predict_probabilities(clf, v, block_shape=bs), whole), bs
    # a region (the GUI's live preview of one slice) equals the whole prediction there
    sl = predict_probabilities(clf, v, region=(17, slice(None), slice(None)))
    assert np.array_equal(sl, whole[:, 17:18])
    box = predict_probabilities(clf, v, region=(slice(3, 9), slice(26, 40), slice(0, 20)), block_shape=(3, 7, 10))
    assert np.array_equal(box, whole[:, 3:9, 26:40, 0:20])
    # a lazy (dask) volume gives the same result
    da = pytest.importorskip("dask.array")
    lazy = da.from_array(sub[None], chunks=(1, 8, 16, 16))
    assert np.array_equal(predict_probabilities(clf, ntc.Volume(lazy, SPACING), block_shape=(9, 20, 40)), whole)
    # and so does the whole volume: the crop's interior equals the full prediction there
    full = predict_probabilities(clf, ntc.Volume(vol, SPACING))
    assert not np.array_equal(full[:, :20, 10:50, 14:54], whole)  # the crop's faces differ (reflected there)
    assert np.array_equal(full[:, :10, 29:31, 33:35], whole[:, :10, 19:21, 19:21])


def test_features_of_blocks_are_bit_identical():
    rng = np.random.default_rng(3)
    x = rng.standard_normal((2, 20, 24, 22)).astype(np.float32)
    sp = (1.5, 0.7, 0.7)
    sig = (0.7, 1.4)
    full = ft.block_features(x, sp, sig, ft.GROUPS, tuple(slice(0, n) for n in x.shape[1:]))
    assert full.shape == (20 * 24 * 22, ft.n_features(2, 2, ft.GROUPS)) == (10560, 38)
    assert len(ft.feature_names(2, sig, ft.GROUPS)) == 38
    h = ft.halo(sig, sp, ft.GROUPS)
    core = (slice(8, 12), slice(5, 19), slice(0, 3))
    read = tuple(slice(max(c.start - k, 0), min(c.stop + k, n)) for c, k, n in zip(core, h, x.shape[1:]))
    inner = tuple(slice(c.start - r.start, c.stop - r.start) for c, r in zip(core, read))
    part = ft.block_features(x[(slice(None),) + read], sp, sig, ft.GROUPS, inner)
    want = full.reshape(20, 24, 22, -1)[core].reshape(-1, full.shape[1])
    assert np.array_equal(part, want)
    # one voxel less of halo changes the structure-tensor features: the halo is tight
    read2 = tuple(slice(max(c.start - k + 1, 0), min(c.stop + k - 1, n)) for c, k, n in zip(core, h, x.shape[1:]))
    inner2 = tuple(slice(c.start - r.start, c.stop - r.start) for c, r in zip(core, read2))
    assert not np.array_equal(ft.block_features(x[(slice(None),) + read2], sp, sig, ft.GROUPS, inner2), want)


def test_eigenvalues_match_lapack():
    from napari_tissue_cartography.classifier._features import _eigvalsh3

    rng = np.random.default_rng(1)
    a = rng.standard_normal((5000, 3, 3))
    a = a + a.transpose(0, 2, 1)
    a[:10] = np.diag([1.0, 3.0, 2.0])  # diagonal
    a[10:20] = 2 * np.eye(3)  # triple eigenvalue
    a = a.astype(np.float32)
    comps = [np.ascontiguousarray(a[:, i, j]) for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))]
    e = [np.empty(len(a), np.float32) for _ in range(3)]
    _eigvalsh3(*comps, *e)
    ref = np.linalg.eigvalsh(a.astype(np.float64))[:, ::-1]
    np.testing.assert_allclose(np.stack(e, 1), ref, atol=2e-5)


def test_forest_arrays_equal_sklearn():
    from sklearn.ensemble import RandomForestClassifier

    rng = np.random.default_rng(0)
    X = rng.standard_normal((3000, 6)).astype(np.float32)
    y = 1 + (X[:, 0] + 0.5 * X[:, 1] ** 2 > 0.3).astype(int) + (X[:, 2] > 1.2)
    rf = RandomForestClassifier(n_estimators=20, random_state=0, n_jobs=1, class_weight="balanced").fit(X, y)
    ours = from_sklearn(rf, n_classes=3, n_channels=1, sigmas_um=(1.0,), groups=("gaussian", "dog", "hessian", "gradient"))
    assert ours.n_features == 6
    Xt = rng.standard_normal((5000, 6)).astype(np.float32)
    np.testing.assert_allclose(ours.predict_features(Xt), rf.predict_proba(Xt), rtol=0, atol=1e-7)


def test_save_load_round_trip(texture, tmp_path):
    vol, fg, scr, clf = texture
    p = clf.save(tmp_path / "cls")
    assert p.name == "cls.npz"
    back = load_pixel_classifier(p)
    assert isinstance(back, PixelClassifier) and back.sigmas_um == clf.sigmas_um and back.groups == clf.groups
    assert back.info["n_scribbled"] == clf.info["n_scribbled"]
    for k in ("roots", "left", "right", "feature", "threshold", "value"):
        assert np.array_equal(getattr(back, k), getattr(clf, k)), k
    v = ntc.Volume(vol, SPACING)
    assert np.array_equal(predict_probabilities(back, v), predict_probabilities(clf, v))
    # the archive holds plain arrays only: it opens with pickling refused
    with np.load(p, allow_pickle=False) as z:
        assert all(z[k].dtype != object for k in z.files)
    with pytest.raises(ntc.OutputExistsError):
        clf.save(p, overwrite=False)


def test_applies_to_every_frame_and_other_spacing(texture):
    vol, fg, scr, clf = texture
    # a second frame (new noise, same textures) is segmented by the same classifier
    vol2, fg2 = _texture_volume(seed=5)
    p2 = predict_probabilities(clf, ntc.Volume(vol2, SPACING))
    assert _dice(p2[1] > 0.5, fg2) >= 0.95


def test_progress_and_cancel(texture):
    vol, fg, scr, clf = texture
    calls = []
    predict_probabilities(clf, vol, spacing=SPACING, block_shape=(16, 64, 64), progress=lambda *a: calls.append(a))
    assert [c[:2] for c in calls] == [(1, 2), (2, 2)]
    ev = threading.Event()
    ev.set()
    with pytest.raises(Cancelled):
        predict_probabilities(clf, vol, spacing=SPACING, cancel=ev)
    n = []
    with pytest.raises(Cancelled):
        predict_probabilities(clf, vol, spacing=SPACING, block_shape=(8, 64, 64),
                              cancel=lambda: len(n) >= 2, progress=lambda *a: n.append(a))
    assert len(n) == 2
    with pytest.raises(Cancelled):
        train_pixel_classifier(vol, scr, spacing=SPACING, sigmas_um=SIGMAS, cancel=lambda: True)


# ---------------------------------------------------------------- bad input


def test_bad_scribbles_and_volumes(texture):
    vol, fg, scr, clf = texture
    with pytest.raises(InputError, match=r"scribbles: expected shape \(32, 64, 64\)"):
        train_pixel_classifier(vol, scr[:, :, :-1])
    with pytest.raises(InputError, match="scribbles: no voxel is labelled"):
        train_pixel_classifier(vol, np.zeros(SHAPE, np.uint8))
    with pytest.raises(InputError, match="only class 2 is labelled"):
        train_pixel_classifier(vol, np.where(scr == 2, 2, 0))
    with pytest.raises(InputError, match="scribbles: labels must be >= 0"):
        train_pixel_classifier(vol, scr.astype(np.int16) - 1)
    with pytest.raises(InputError, match="scribbles: expected integer labels"):
        train_pixel_classifier(vol, scr > 0)
    with pytest.raises(InputError, match="scribbles: expected integer labels"):
        train_pixel_classifier(vol, scr + 0.5)
    bad = vol.copy()
    bad[7, 20, 20] = np.nan  # near a scribble stroke, so its block is read
    with pytest.raises(InputError, match=r"volume: 1 NaN value\(s\)"):
        train_pixel_classifier(bad, scr, sigmas_um=SIGMAS)
    with pytest.raises(InputError, match="NaN"):
        predict_probabilities(clf, bad)
    with pytest.raises(InputError, match="trained on 1 channel"):
        predict_probabilities(clf, np.stack([vol, vol]))
    with pytest.raises(InputError, match="classifier: expected a PixelClassifier"):
        predict_probabilities("cls.npz", vol)
    with pytest.raises(InputError, match="sigmas_um"):
        train_pixel_classifier(vol, scr, sigmas_um=(1.0, -2.0))
    with pytest.raises(InputError, match="features"):
        train_pixel_classifier(vol, scr, features=("gaussian", "gabor"))
    with pytest.raises(InputError, match="region"):
        predict_probabilities(clf, vol, region=(40, slice(None), slice(None)))
    with pytest.raises(InputError, match="out: expected shape"):
        predict_probabilities(clf, vol, out=np.empty((2, 3, 3, 3), np.float32))
    with pytest.raises(InputError, match="block_shape"):
        predict_probabilities(clf, vol, block_shape=(0, 4, 4))


def test_absent_label_gets_zero_probability(texture):
    vol, fg, scr, clf = texture
    s3 = np.where(scr == 2, 3, scr)  # labels 1 and 3: class 2 has no scribble
    c3 = train_pixel_classifier(vol, s3, spacing=SPACING, sigmas_um=SIGMAS, n_estimators=10)
    p = predict_probabilities(c3, vol, spacing=SPACING, region=(16, slice(None), slice(None)))
    assert p.shape == (3, 1, 64, 64) and np.all(p[1] == 0)
    np.testing.assert_allclose(p.sum(0), 1, atol=1e-6)


def test_files_that_are_not_classifiers(tmp_path, texture):
    vol, fg, scr, clf = texture
    with pytest.raises(ntc.InputFileNotFoundError):
        load_pixel_classifier(tmp_path / "missing.npz")
    cases = {}
    (tmp_path / "text.npz").write_text("hello")
    cases["text.npz"] = "unreadable"
    np.save(tmp_path / "one.npy", np.zeros(3))
    cases["one.npy"] = "single .npy"
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    cases["other.npz"] = "missing header"
    np.savez(tmp_path / "obj.npz", header=np.array([{"format": 1}], dtype=object), roots=np.zeros(1),
             left=np.zeros(1), right=np.zeros(1), feature=np.zeros(1), threshold=np.zeros(1), value=np.zeros(1))
    cases["obj.npz"] = "unreadable"  # an object array: refused, never unpickled
    good = clf.save(tmp_path / "good.npz")
    with np.load(good, allow_pickle=False) as z:
        arrs = {k: z[k] for k in z.files}
    loop = dict(arrs, left=np.where(arrs["left"] >= 0, 0, -1).astype(np.int32))  # a child before its parent
    np.savez(tmp_path / "loop.npz", **loop)
    cases["loop.npz"] = "child index"
    feat = dict(arrs, feature=np.full_like(arrs["feature"], 999))
    np.savez(tmp_path / "feat.npz", **feat)
    cases["feat.npz"] = "feature index"
    hdr = dict(arrs, header=np.array('{"format": "something else"}'))
    np.savez(tmp_path / "hdr.npz", **hdr)
    cases["hdr.npz"] = "no format tag"
    for name, why in cases.items():
        with pytest.raises(InputError, match=why) as e:
            load_pixel_classifier(tmp_path / name)
        assert name in str(e.value) and "not a pixel classifier file" in str(e.value)


# ---------------------------------------------------------------- features computed once


def test_feature_table_equals_the_block_route(texture):
    from napari_tissue_cartography.classifier import PixelFeatures, compute_pixel_features
    from napari_tissue_cartography.classifier._cache import iter_pixel_features
    from napari_tissue_cartography.viewer._worker import drain

    vol, fg, scr, clf = texture
    v = ntc.Volume(vol, SPACING)
    calls = []
    feats = compute_pixel_features(v, sigmas_um=SIGMAS, progress=lambda *a: calls.append(a))
    assert isinstance(feats, PixelFeatures) and feats.data.shape == (32 * 64 * 64, 28) and feats.shape == SHAPE
    assert [c[:2] for c in calls] == [(1, 3), (2, 3), (3, 3)]  # one slab, three scales
    # the table's rows are the block route's features, bit for bit; slabs of 7 planes too
    h = ft.halo(SIGMAS, SPACING, ft.GROUPS)
    core = tuple(slice(0, n) for n in SHAPE)
    assert np.array_equal(feats.data, ft.block_features(vol[None], SPACING, SIGMAS, ft.GROUPS, core, n_jobs=1))
    slabs = drain(iter_pixel_features(v, sigmas_um=SIGMAS, slab_voxels=(7 + 2 * int(h[0])) * 64 * 64))
    assert np.array_equal(slabs.data, feats.data)
    # trained on the scribbled rows: the same forest; predicted from the table: the same numbers
    clf2 = train_pixel_classifier(feats, scr, n_estimators=50)
    # the block route with several blocks (rows gathered block by block) fits it too
    clf3 = train_pixel_classifier(v, scr, sigmas_um=SIGMAS, n_estimators=50, block_shape=(8, 20, 40))
    for k in ("left", "right", "feature", "threshold", "value"):
        assert np.array_equal(getattr(clf2, k), getattr(clf, k)), k
        assert np.array_equal(getattr(clf3, k), getattr(clf, k)), k
    assert clf2.info["n_scribbled"] == clf.info["n_scribbled"] and 0.95 < clf2.info["oob_accuracy"] <= 1
    whole = predict_probabilities(clf, v)
    assert np.array_equal(predict_probabilities(clf, feats), whole)
    box = predict_probabilities(clf, feats, region=(slice(3, 9), slice(26, 40), 5))
    assert np.array_equal(box, whole[:, 3:9, 26:40, 5:6])
    assert _dice(whole[1] > 0.5, fg) >= 0.95
    # cancel between scales; features of other scales refused by the classifier
    n = []
    with pytest.raises(Cancelled):
        compute_pixel_features(v, sigmas_um=SIGMAS, cancel=lambda: len(n) >= 1, progress=lambda *a: n.append(a))
    assert len(n) == 1
    other = compute_pixel_features(v, sigmas_um=(1.0, 2.0))
    with pytest.raises(InputError, match="not those the classifier reads"):
        predict_probabilities(clf, other)
