"""The pixel classifier's feature table and widget steps: bad volumes, options, mismatches."""

from __future__ import annotations

import numpy as np

from _harness import case

from ._common import InputError, ntc

SLOW = 90  # training (numba, scikit-learn) or importing napari in the child on a loaded machine


def _vol():
    rng = np.random.default_rng(0)
    return ntc.Volume(rng.random((1, 10, 12, 12)).astype(np.float32), (1.0, 1.0, 1.0))


def _scr():
    s = np.zeros((10, 12, 12), np.uint8)
    s[5, 2, :] = 1
    s[5, 9, :] = 2
    return s


def _feats(**kw):
    return ntc.compute_pixel_features(_vol(), sigmas_um=(1.0, 2.0), **kw)


def _clf():
    return ntc.train_pixel_classifier(_feats(), _scr(), n_estimators=3)


@case("segmentation", raises=(InputError, r"volume.*(NaN|finite)"))
def features_of_nan_volume():
    v = _vol().data.copy()
    v[0, 3, 3, 3] = np.nan
    ntc.compute_pixel_features(v)


@case("segmentation", raises=(InputError, r"sigmas_um"))
def features_negative_sigma():
    ntc.compute_pixel_features(_vol(), sigmas_um=(-1.0,))


@case("segmentation", raises=(InputError, r"features"))
def features_unknown_group():
    ntc.compute_pixel_features(_vol(), features=("laplacian",))


@case("segmentation", raises=(InputError, r"progress"))
def features_progress_not_callable():
    ntc.compute_pixel_features(_vol(), progress="yes")


@case("segmentation", raises=(InputError, r"cancel"))
def features_cancel_not_callable():
    ntc.compute_pixel_features(_vol(), cancel=3)


@case("segmentation", raises=(InputError, r"volume: the features of every voxel .* would need"))
def features_table_larger_than_memory():
    # a lazy (broadcast) volume of 4000³ voxels: refused before any allocation
    ntc.compute_pixel_features(np.broadcast_to(np.float32(0), (1, 4000, 4000, 4000)))


@case("segmentation", raises=(InputError, r"sigmas_um / features"), timeout=SLOW)
def train_on_table_with_other_sigmas():
    ntc.train_pixel_classifier(_feats(), _scr(), sigmas_um=(3.0,))


@case("segmentation", raises=(InputError, r"spacing"), timeout=SLOW)
def train_on_table_with_other_spacing():
    ntc.train_pixel_classifier(_feats(), _scr(), spacing=(2.0, 1.0, 1.0))


@case("segmentation", raises=(InputError, r"scribbles: expected shape"), timeout=SLOW)
def train_on_table_scribbles_of_other_shape():
    ntc.train_pixel_classifier(_feats(), np.ones((3, 4, 5), np.uint8))


@case("segmentation", raises=(InputError, r"volume: these features .* not those the classifier reads"), timeout=SLOW)
def predict_table_of_other_features():
    ntc.predict_probabilities(_clf(), ntc.compute_pixel_features(_vol(), sigmas_um=(1.5,)))


@case("segmentation", raises=(InputError, r"region"), timeout=SLOW)
def predict_table_region_out_of_range():
    ntc.predict_probabilities(_clf(), _feats(), region=(50, slice(None), slice(None)))


@case("segmentation", ok=True, timeout=SLOW)
def predict_table_equals_volume():
    clf = _clf()
    assert np.array_equal(ntc.predict_probabilities(clf, _feats()), ntc.predict_probabilities(clf, _vol()))


# -- the widget's steps


def _drain(gen):
    from napari_tissue_cartography.viewer._worker import drain

    return drain(gen)


@case("viewer", raises=(InputError, r"volume: expected a Volume"), timeout=SLOW)
def step_features_of_an_array():
    from napari_tissue_cartography.viewer._classifier_steps import features_step

    _drain(features_step(np.zeros((4, 4, 4))))


@case("viewer", raises=(InputError, r"scribbles: no voxel has label 1"), timeout=SLOW)
def step_train_without_foreground():
    from napari_tissue_cartography.viewer._classifier_steps import train_step

    s = _scr()
    s[s == 1] = 3
    _drain(train_step(_feats(), s))


@case("viewer", raises=(InputError, r"scribbles: expected an integer Labels layer"), timeout=SLOW)
def step_train_float_scribbles():
    from napari_tissue_cartography.viewer._classifier_steps import features_and_train_step

    _drain(features_and_train_step(_vol(), _scr().astype(np.float32)))


@case("viewer", raises=(InputError, r"scribbles: shape"), timeout=SLOW)
def step_train_scribbles_of_other_shape():
    from napari_tissue_cartography.viewer._classifier_steps import features_and_train_step

    _drain(features_and_train_step(_vol(), np.zeros((2, 2, 2), np.uint8)))


@case("viewer", raises=(InputError, r"classifier: expected a PixelClassifier"), timeout=SLOW)
def step_predict_without_classifier():
    from napari_tissue_cartography.viewer._classifier_steps import predict_step

    _drain(predict_step(None, features=_feats()))


@case("viewer", raises=(InputError, r"features: nothing to predict"), timeout=SLOW)
def step_predict_nothing():
    from napari_tissue_cartography.viewer._classifier_steps import predict_step

    _drain(predict_step(_clf()))


# -- found in review (wip-rev-api): a scale far wider than the volume hung for minutes ------------

@case("segmentation", raises=(InputError, r"sigmas_um: 1e\+06 µm is wider than the volume \(20 µm"), timeout=60)
def compute_pixel_features_sigma_wider_than_the_volume():
    vol = np.random.default_rng(0).random((20, 16, 12)).astype(np.float32)
    ntc.compute_pixel_features(vol, spacing=(1, 1, 1), sigmas_um=(1, 1e6))


@case("segmentation", raises=(InputError, r"sigmas_um: 1e\+06 µm is wider than the volume"), timeout=60)
def train_pixel_classifier_sigma_wider_than_the_volume():
    vol = np.random.default_rng(0).random((20, 16, 12)).astype(np.float32)
    lab = np.zeros(vol.shape, np.uint8)
    lab[2:5, 2:5, 2:5], lab[12:16, 8:12, 6:10] = 1, 2
    ntc.train_pixel_classifier(vol, lab, spacing=(1, 1, 1), sigmas_um=1e6)


@case("segmentation", raises=(InputError, r"n_jobs: expected an integer number of threads"))
def compute_pixel_features_n_jobs_text():
    # was ValueError: invalid literal for int() with base 10: 'a'
    ntc.compute_pixel_features(np.zeros((4, 5, 6), np.float32), spacing=(1, 1, 1), n_jobs="a")
