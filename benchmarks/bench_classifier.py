"""Benchmark: train the pixel classifier on scribbles and predict a (190, 509, 188) volume.

The volume is btc's tiny Drosophila stack (48, 128, 47) upsampled to (190, 509, 188), the shape
of btc's tutorial recording, with ``scipy.ndimage.zoom(order=1)`` at 1.05 µm voxels (as in
bench_surface.py). Scribbles are strokes a user might paint: rows every 24 voxels of 5 slices,
labelled 2 well inside the largest Otsu component (holes filled) of the smoothed stack and 1
well outside it. Default features (4 scales: 1.05, 2.1, 4.2, 8.4 µm; 37 features for one
channel) and 100 trees. btc has no classifier (it sends users to ilastik), so there is no
side-by-side number.

Reported, the interactive route (what the Segment widget does): seconds to compute the
features of every voxel once (:func:`compute_pixel_features`), to train on the scribbled rows
of that table, to preview one slice and to predict the whole volume from it (the forest
alone); with ``--blockwise`` also the route without the table (features recomputed block by
block in each call: train, predict, preview). Wall and CPU time, one run each after a warm-up
on a small volume (numba kernels compiled); peak memory of the process; the mesh of the
prediction (components, genus); whether both routes give the same probabilities.

Run::

    python benchmarks/bench_classifier.py [--trees 100] [--blockwise]
"""

from __future__ import annotations

import argparse
import os
import resource
import time
from pathlib import Path

import numpy as np
from _machine import machine

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("NTC_SHARED_DATA", REPO.parent / "shared" / "data")) / "btc"
TINY = SHARED / "drosophila" / "Drosophila_CAAX-mCherry-tiny.tif"
FULL = (190, 509, 188)
SPACING = (1.05, 1.05, 1.05)


def volume():
    import tifffile
    from scipy import ndimage as ndi

    a = tifffile.imread(TINY).astype(np.float32)
    return ndi.zoom(a, np.array(FULL) / np.array(a.shape), order=1)[: FULL[0], : FULL[1], : FULL[2]]


def scribbles(a):
    from scipy import ndimage as ndi
    from skimage.filters import threshold_otsu

    d = ndi.gaussian_filter(a, 2.0)
    lab, _ = ndi.label(d > threshold_otsu(d))
    rough = ndi.binary_fill_holes(lab == 1 + np.argmax(np.bincount(lab.ravel())[1:]))
    inside = ndi.binary_erosion(rough, iterations=6)
    outside = ~ndi.binary_dilation(rough, iterations=6)
    lines = np.zeros(a.shape, bool)
    for z in (40, 70, 95, 120, 150):
        lines[z, 12::24, :] = True
    s = np.zeros(a.shape, np.uint8)
    s[lines & outside] = 1
    s[lines & inside] = 2
    return s, rough


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--trees", type=int, default=100)
    ap.add_argument("--blockwise", action="store_true", help="also time the route without the feature table")
    args = ap.parse_args()
    import napari_tissue_cartography as ntc

    a = volume()
    assert a.shape == FULL, a.shape
    s, rough = scribbles(a)
    v = ntc.Volume(a, SPACING)
    # warm-up: compile / load the numba kernels and sklearn on a small crop
    small = (slice(80, 110), slice(200, 260), slice(60, 120))
    ws = s[small].copy()
    ws[0, 0, 0], ws[-1, -1, -1] = 1, 2
    ntc.predict_probabilities(ntc.train_pixel_classifier(ntc.Volume(a[small], SPACING), ws, n_estimators=5),
                              ntc.Volume(a[small], SPACING))
    print(f"machine: {machine()}; load average {os.getloadavg()[0]:.1f}")
    print(f"volume {a.shape}, scribbled voxels {int((s > 0).sum())} ({100 * np.mean(s > 0):.3f} %), "
          f"per class {np.bincount(s.ravel())[1:].tolist()}")
    rows = []

    def timed(label, f):
        t, c = time.perf_counter(), time.process_time()
        out = f()
        rows.append((label, time.perf_counter() - t, time.process_time() - c))
        return out

    feats = timed("features of every voxel, once", lambda: ntc.compute_pixel_features(v))
    clf = timed(f"train ({args.trees} trees) on the scribbled rows", lambda: ntc.train_pixel_classifier(
        feats, s, n_estimators=args.trees))
    print(f"{clf}; {feats}; out-of-bag accuracy {clf.info['oob_accuracy']:.4f}")
    timed("preview one slice (z = 95)", lambda: ntc.predict_probabilities(clf, feats, region=(95, slice(None), slice(None))))
    p = timed(f"predict {FULL} from the table", lambda: ntc.predict_probabilities(clf, feats))
    if args.blockwise:
        del feats
        clf2 = timed(f"blockwise: train ({args.trees} trees)", lambda: ntc.train_pixel_classifier(
            v, s, n_estimators=args.trees))
        p2 = timed(f"blockwise: predict {FULL}", lambda: ntc.predict_probabilities(clf2, v))
        timed("blockwise: preview one slice", lambda: ntc.predict_probabilities(clf2, v, region=(95, slice(None), slice(None))))
        print(f"same forest: {np.array_equal(clf.threshold, clf2.threshold)}; same probabilities: {np.array_equal(p, p2)}")
        del p2
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    tissue = p[1] > 0.5
    dice = 2 * np.sum(tissue & rough) / (tissue.sum() + rough.sum())
    m = ntc.marching_cubes(p[1], 0.5, spacing=SPACING, smooth_sigma=2.0, largest_component=True)
    q = ntc.mesh_quality(m)
    print(f"load average after the run {os.getloadavg()[0]:.1f}")
    print("| step | wall (s) | CPU (s) |")
    print("|---|---|---|")
    for label, w, c in rows:
        print(f"| {label} | {w:.2f} | {c:.2f} |")
    print(f"peak RSS {peak:.0f} MB; tissue fraction {tissue.mean():.3f}, Dice against the rough Otsu mask {dice:.3f}; "
          f"mesh {m.n_vertices} vertices, components {q['n_components']}, genus {q['genus']}, closed {q['closed']}")


if __name__ == "__main__":
    main()
