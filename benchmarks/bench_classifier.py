"""Benchmark: train the pixel classifier on scribbles and predict a (190, 509, 188) volume.

The volume is btc's tiny Drosophila stack (48, 128, 47) upsampled to (190, 509, 188), the shape
of btc's tutorial recording, with ``scipy.ndimage.zoom(order=1)`` at 1.05 µm voxels (as in
bench_surface.py). Scribbles are strokes a user might paint: rows every 24 voxels of 5 slices,
labelled 2 well inside the largest Otsu component (holes filled) of the smoothed stack and 1
well outside it. Default features (4 scales: 1.05, 2.1, 4.2, 8.4 µm; 37 features for one
channel) and 100 trees. btc has no classifier (it sends users to ilastik), so there is no
side-by-side number.

Reported: seconds to train (features of the scribbled blocks + fitting) and to predict (all
blocks), wall and CPU time, one run each after a warm-up on a small volume (numba kernels
compiled); peak memory of the process; the mesh of the prediction (components, genus).

Run::

    python benchmarks/bench_classifier.py [--trees 100]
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
    t, c = time.perf_counter(), time.process_time()
    clf = ntc.train_pixel_classifier(v, s, n_estimators=args.trees)
    tt, ct = time.perf_counter() - t, time.process_time() - c
    print(f"{clf}")
    t, c = time.perf_counter(), time.process_time()
    p = ntc.predict_probabilities(clf, v)
    tp, cp = time.perf_counter() - t, time.process_time() - c
    t = time.perf_counter()
    ntc.predict_probabilities(clf, v, region=(95, slice(None), slice(None)))
    tz = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    tissue = p[1] > 0.5
    dice = 2 * np.sum(tissue & rough) / (tissue.sum() + rough.sum())
    m = ntc.marching_cubes(p[1], 0.5, spacing=SPACING, smooth_sigma=2.0, largest_component=True)
    q = ntc.mesh_quality(m)
    print("| step | wall (s) | CPU (s) |")
    print("|---|---|---|")
    print(f"| train ({args.trees} trees) | {tt:.1f} | {ct:.1f} |")
    print(f"| predict {FULL} | {tp:.1f} | {cp:.1f} |")
    print(f"| predict one slice (preview) | {tz:.1f} | |")
    print(f"peak RSS {peak:.0f} MB; tissue fraction {tissue.mean():.3f}, Dice against the rough Otsu mask {dice:.3f}; "
          f"mesh {m.n_vertices} vertices, components {q['n_components']}, genus {q['genus']}, closed {q['closed']}")


if __name__ == "__main__":
    main()
