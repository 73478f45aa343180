"""Benchmark: marching cubes (with orientation) and isotropic remeshing, ours vs scikit-image / btc.

* Marching cubes of a (190, 509, 188) volume, the shape of btc's Drosophila tutorial stack:
  the tiny Drosophila stack (48, 128, 47) upsampled with ``scipy.ndimage.zoom(order=1)``,
  (a) as a smooth probability map (its Otsu segmentation, blurred, level 0.5) and (b) as the
  raw membrane intensity (level Otsu, a large noisy surface). Ours
  ``ntc.marching_cubes`` (crop, border padding, outward faces, µm coordinates) against
  ``skimage.measure.marching_cubes`` alone on the same array (its defaults, no padding).
* btc's ``remesh.marching_cubes`` (libigl) of the (95, 254, 94) probability map, the
  subsampled size of btc's tutorial, in ``$BTC_PYTHON`` (a subprocess, same machine), against
  ours on the same array.
* Isotropic remeshing of an ~80k-vertex marching-cubes mesh to ~10k vertices: ours
  ``remesh_isotropic`` (builtin, no optional package) and, when installed, the optional
  backends pymeshlab (``meshing_isotropic_explicit_remeshing``, the filter btc's
  ``remesh_pymeshlab`` calls, 10 iterations like btc's default, featuredeg=180) and
  gpytoolbox (``remesh_botsch``). btc's venv has no pymeshlab; btc's own figure for 81k
  vertices is 6.2 s (shared/data/README.md).

Times are medians of repeats after a warm-up call; marching cubes alternates ours and
scikit-image's call by call and reports the median of the per-pair ratios of wall time and of
CPU time (``time.process_time``, less sensitive to other processes on a shared machine). Remeshing also reports CPU time
(``time.process_time``; the code is single-threaded, so on an idle machine wall ≈ CPU).

Run::

    python benchmarks/bench_surface.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _machine import machine

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("NTC_SHARED_DATA", REPO.parent / "shared" / "data")) / "btc"
TINY = SHARED / "drosophila" / "Drosophila_CAAX-mCherry-tiny.tif"
BTC_PYTHON = os.environ.get("BTC_PYTHON", "/work/btcvenv/bin/python")
FULL = (190, 509, 188)
HALF = (95, 254, 94)

BTC_SCRIPT = r"""
import json, sys, time, warnings
import numpy as np
warnings.filterwarnings("ignore")
from blender_tissue_cartography import remesh
a = np.load(sys.argv[1]); n = int(sys.argv[2])
v, f = remesh.marching_cubes(a, 0.5)
ts = []
for _ in range(n):
    t = time.perf_counter(); v, f = remesh.marching_cubes(a, 0.5); ts.append(time.perf_counter() - t)
np.save(sys.argv[3], np.asarray(v, dtype=float)); np.save(sys.argv[4], np.asarray(f, dtype=np.int64))
print(json.dumps({"t": float(np.median(ts)), "nv": int(len(v))}))
"""


CPU = {}


def med(fn, repeats):
    """Median wall time of ``repeats`` calls after a warm-up; the median CPU time goes to CPU[fn]."""
    r = fn()
    ts, cs = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        r = fn()
        ts.append(time.perf_counter() - t)
        cs.append(time.process_time() - c)
    CPU["last"] = float(np.median(cs))
    return float(np.median(ts)), r


def volumes():
    import tifffile
    from scipy import ndimage as ndi

    from napari_tissue_cartography.segmentation import segment

    tiny = tifffile.imread(TINY).astype(np.float32)
    factor = np.array(FULL) / np.array(tiny.shape)
    sp_tiny = factor * 1.05
    mask = segment(tiny, spacing=sp_tiny).astype(np.float32)
    prob_tiny = ndi.gaussian_filter(mask, 1.0)
    prob_full = np.clip(ndi.zoom(prob_tiny, factor, order=1), 0, 1).astype(np.float32)
    raw_full = ndi.zoom(tiny, factor, order=1).astype(np.float32)
    prob_half = np.clip(ndi.zoom(prob_tiny, np.array(HALF) / np.array(tiny.shape), order=1), 0, 1).astype(np.float32)
    assert prob_full.shape == FULL and prob_half.shape == HALF
    return prob_full, raw_full, prob_half


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    from skimage.filters import threshold_otsu
    from skimage.measure import marching_cubes as sk_mc

    import napari_tissue_cartography as ntc
    from napari_tissue_cartography import surface as S

    if not TINY.exists():
        print(f"reference data not found at {SHARED}; set NTC_SHARED_DATA")
        return 1
    print(f"machine: {machine()}\n")
    prob_full, raw_full, prob_half = volumes()
    rows = []
    sp = (1.05, 1.05, 1.05)
    for name, vol, level in (
        ("probability map (190, 509, 188), level 0.5", prob_full, 0.5),
        ("raw intensity (190, 509, 188), level Otsu", raw_full, float(threshold_otsu(raw_full))),
        ("probability map (95, 254, 94), level 0.5", prob_half, 0.5),
    ):
        # interleave the two so that load from other processes hits both alike
        t_sk, t_ours, c_sk, c_ours = [], [], [], []
        for _ in range(args.repeats):
            t, (v, f, _, _) = med(lambda: sk_mc(vol, level), 1)
            t_sk.append(t)
            c_sk.append(CPU["last"])
            t, m = med(lambda: ntc.marching_cubes(vol, level, spacing=sp), 1)
            t_ours.append(t)
            c_ours.append(CPU["last"])
        q = S.mesh_quality(m)
        rows.append(
            (name, float(np.median(t_sk)), len(v), float(np.median(t_ours)), m.n_vertices, q["closed"], q["outward"],
             float(np.median(np.array(t_ours) / np.array(t_sk))),
             float(np.median(np.array(c_ours) / np.array(c_sk))))
        )
    btc = None
    if Path(BTC_PYTHON).exists():
        with tempfile.TemporaryDirectory() as tmp:
            p = Path(tmp) / "prob_half.npy"
            np.save(p, prob_half)
            pv, pf = Path(tmp) / "v.npy", Path(tmp) / "f.npy"
            r = subprocess.run(
                [BTC_PYTHON, "-c", BTC_SCRIPT, str(p), str(args.repeats), str(pv), str(pf)],
                capture_output=True,
                text=True,
            )
            if r.returncode == 0:
                btc = json.loads(r.stdout.strip().splitlines()[-1])
                btc["q"] = S.mesh_quality(ntc.Mesh(np.load(pv), np.load(pf)))
            else:
                print("btc failed:", r.stderr[-2000:])

    print("### Marching cubes\n")
    print(
        "| volume | scikit-image alone | vertices | ntc.marching_cubes (+ crop, pad, outward, µm) | vertices "
        "| ratio, wall | ratio, CPU | closed | outward |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name, t_sk, nv_sk, t_o, nv_o, closed, out, ratio, cratio in rows:
        print(
            f"| {name} | {t_sk:.3f} s | {nv_sk:,} | {t_o:.3f} s | {nv_o:,} | {ratio:.2f}x | {cratio:.2f}x "
            f"| {closed} | {out} |"
        )
    if btc:
        t_o = rows[2][3]
        q = btc["q"]
        print(
            f"\nbtc `remesh.marching_cubes` (libigl) of the (95, 254, 94) map: {btc['t']:.3f} s "
            f"({btc['nv']:,} vertices; closed: {q['closed']}, {q['n_boundary_loops']} boundary loops, "
            f"components: {q['n_components']}, outward: {q['outward']}, degenerate faces: "
            f"{q['n_degenerate_faces']}); ours {t_o:.3f} s (closed, outward): {btc['t'] / t_o:.1f}x faster."
        )

    # remeshing: an ~80k-vertex marching-cubes mesh of the (95, 254, 94) map at 2.1 µm voxels
    m = ntc.marching_cubes(prob_half, 0.5, spacing=(2.1, 2.1, 2.1))
    area = S.mesh_quality(m)["area"]
    L = float(np.sqrt(area / (2 * 10000 * np.sqrt(3) / 4)))  # ~10k vertices ~ 20k faces
    q0 = S.mesh_quality(m)
    print(f"\n### Remeshing {m.n_vertices:,} vertices to about 10,000 (target edge {L:.3f} µm)\n")
    print("| method | wall time | CPU time | vertices | quality min | quality mean | < 0.5 | edge mean ± std (µm) | closed, genus 0 |")
    print("|---|---|---|---|---|---|---|---|---|")
    print(
        f"| input (marching cubes) | | | {m.n_vertices:,} | {q0['quality_min']:.3f} | {q0['quality_mean']:.3f} | "
        f"{100 * q0['frac_quality_below_0_5']:.1f} % | {q0['edge_mean']:.2f} ± {q0['edge_std']:.2f} | "
        f"{q0['closed'] and q0['genus'] == 0} |"
    )
    cases = [("builtin (default)", dict(method="builtin"), args.repeats)]
    for mod, kw in (("pymeshlab", dict(method="pymeshlab", iterations=10)), ("gpytoolbox", dict(method="gpytoolbox"))):
        try:
            __import__(mod)
            cases.append((mod + " (optional)", kw, 1))
        except ImportError:
            pass
    for name, kw, rep in cases:
        t, r = med(lambda: S.remesh_isotropic(m, L, **kw), rep)
        q = S.mesh_quality(r)
        print(
            f"| {name} | {t:.2f} s | {CPU['last']:.2f} s | {r.n_vertices:,} | {q['quality_min']:.3f} | {q['quality_mean']:.3f} | "
            f"{100 * q['frac_quality_below_0_5']:.2f} % | {q['edge_mean']:.2f} ± {q['edge_std']:.2f} | "
            f"{q['closed'] and q['genus'] == 0} |"
        )
    print("\nbtc 0.0.5 `remesh_pymeshlab` of 81k vertices: 6.2 s (shared/data/README.md; not rerun here).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
