"""The pixel classifier on btc's neural-tube organoid (DAPI, beta-catenin): a few scribbles give
one closed surface of genus <= 2 (the epithelium around a lumen open at the stack's top and
bottom) where per-channel thresholds give hundreds of handles."""

from __future__ import annotations

import numpy as np
import pytest

import napari_tissue_cartography as ntc

ORGANOID = "organoid/Neural_tube_organoid_DAPI_betaCat-small.tif"


def organoid_scribbles(volume):
    """Strokes a user might paint: rows every 12 voxels of slices 6, 15 and 24, labelled 2
    (tissue) well inside a rough mask and 1 (background: outside and the lumen) well outside it.
    The rough mask is the largest component of the DAPI channel (nuclei of the epithelium)
    smoothed at 4 µm above Otsu; the strokes stay 2 voxels (7 µm) away from its boundary, where
    the rough mask is unreliable."""
    from scipy import ndimage as ndi
    from skimage.filters import threshold_otsu

    d = ndi.gaussian_filter(volume.data[0].astype(np.float32), 4.0 / volume.spacing)
    lab, _ = ndi.label(d > threshold_otsu(d))
    rough = lab == 1 + np.argmax(np.bincount(lab.ravel())[1:])
    inside = ndi.binary_erosion(rough, iterations=2)
    outside = ~ndi.binary_dilation(rough, iterations=2)
    lines = np.zeros(rough.shape, bool)
    for z in (6, 15, 24):
        lines[z, 10::12, :] = True
    s = np.zeros(rough.shape, np.uint8)
    s[lines & outside] = 1
    s[lines & inside] = 2
    return s


@pytest.mark.slow
def test_organoid_from_scribbles_genus_at_most_2(shared_data):
    v = ntc.read_volume(shared_data / ORGANOID)
    assert v.shape == (2, 31, 114, 114)
    scr = organoid_scribbles(v)
    assert np.mean(scr > 0) < 0.007 and set(np.unique(scr)) == {0, 1, 2}  # 2572 voxels
    clf = ntc.train_pixel_classifier(v, scr, n_estimators=50)  # both channels, 4 scales
    assert clf.n_features == 74
    p = ntc.predict_probabilities(clf, v)
    assert p.shape == (2, 31, 114, 114)
    tissue = p[1] > 0.5
    assert 0.24 < tissue.mean() < 0.30  # 0.269: the epithelium, lumen excluded
    # the tissue probability straight into marching cubes (a 2 µm Gaussian, under a voxel)
    mesh = ntc.marching_cubes(p[1], 0.5, spacing=v.spacing, smooth_sigma=2.0, largest_component=True)
    q = ntc.mesh_quality(mesh)
    assert q["n_components"] == 1 and q["closed"] and q["outward"] and q["edge_manifold"]
    assert q["genus"] <= 2, q["genus"]
    # the threshold route on the same data, for comparison: Otsu per channel, same marching cubes
    from skimage.filters import threshold_otsu

    for c in range(2):
        d = v.data[c].astype(np.float32)
        m = ntc.marching_cubes(d > threshold_otsu(d), spacing=v.spacing, smooth_sigma=2.0, largest_component=True)
        assert ntc.mesh_quality(m)["genus"] > 20
