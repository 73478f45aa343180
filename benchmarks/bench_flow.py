"""Benchmark: tissue flow, seconds per frame pair at N² (default 1024²).

A sphere of radius 60 µm in a 129³ µm volume (1 µm voxels) carrying an analytic texture that
rotates rigidly by 0.01 rad per frame (≈ 0.6 µm at the equator, ≈ 3 px at 1024²), projected
on an N×N latitude-longitude grid (projection not timed). Timed per frame pair:

* ``surface_velocity`` with each image-motion method (TV-L1 optical flow, ILK; PIV when
  OpenPIV is installed): image motion + mapping through both frames' positions;
* the derived maps (``velocity_divergence``, ``velocity_curl``, ``area_rate``: Jacobian,
  metric, finite differences, curvature from the normals);
* ``flow_maps`` (all of the above for one pair, what ``flow_movie`` runs per pair).

The median relative velocity error against ω × x (interior: 20–80 % of the rows, 10–90 % of
the columns) is printed beside each method. btc has no flow step (no btc column).

Run::

    python benchmarks/bench_flow.py [--size 1024] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from _machine import cpu_model as _cpu
from scipy.linalg import expm

import napari_tissue_cartography as ntc

C = np.array([64.0, 64.0, 64.0])
R = 60.0
OMEGA = 0.01 * np.array([0.2, 1.0, 0.3]) / np.linalg.norm([0.2, 1.0, 0.3])
rng = np.random.default_rng(3)
K = rng.normal(size=(12, 3))
K /= np.linalg.norm(K, axis=1, keepdims=True)
FREQ = rng.uniform(30, 48, 12)
PHASE = rng.uniform(0, 2 * np.pi, 12)


def skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def volume(rot, n=129):
    g = np.stack(np.meshgrid(*[np.arange(n, dtype=np.float32)] * 3, indexing="ij"), -1) - C.astype(np.float32)
    d = g / np.maximum(np.linalg.norm(g, axis=-1, keepdims=True), 1e-6)
    d = d @ rot.astype(np.float32)
    return sum(np.cos(FREQ[i] * (d @ K[i].astype(np.float32)) + PHASE[i]) for i in range(len(K))).astype(np.float32)


def med(f, n):
    f()
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        r = f()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)), r


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    n = args.size
    m = ntc.datasets.ellipsoid_mesh(center=C, semi_axes=(R, R, R), n_lat=128, n_lon=256)
    p0 = ntc.project(volume(np.eye(3)), m, n)
    p1 = ntc.project(volume(expm(skew(OMEGA))), m, n)
    x = p0.positions.astype(float) - C[:, None, None]
    exact = np.cross(OMEGA, x, axis=0)
    sel = np.zeros((n, n), bool)
    sel[int(0.2 * n) : int(0.8 * n), int(0.1 * n) : int(0.9 * n)] = True
    rows = []
    methods = ["optical_flow", "ilk"]
    try:
        import openpiv  # noqa: F401

        methods.append("piv")
    except ImportError:
        pass
    v = None
    for meth in methods:
        t, v = med(lambda: ntc.surface_velocity(p0, p1, method=meth), args.repeats)
        ok = sel & np.isfinite(v[0])
        err = np.median(np.linalg.norm(v - exact, axis=0)[ok] / np.linalg.norm(exact, axis=0)[ok])
        rows.append(f"| surface_velocity, method={meth!r} | {t:.2f} | median velocity error {100 * err:.1f} % |")
    t, _ = med(lambda: (ntc.velocity_divergence(p0, v), ntc.velocity_curl(p0, v), ntc.area_rate(p0, v)), args.repeats)
    rows.append(f"| velocity_divergence + velocity_curl + area_rate (each builds the geometry) | {t:.2f} | |")
    for meth in ("optical_flow", "ilk"):
        t, _ = med(lambda: ntc.flow_maps(p0, p1, method=meth), args.repeats)
        rows.append(f"| flow_maps (one frame pair, all maps), method={meth!r} | {t:.2f} | per pair of flow_movie |")
    print(f"machine: {os.cpu_count()} cores (nproc), {_cpu()}; python {platform.python_version()}; "
          f"size {n}², median of {args.repeats} after a warm-up")
    print()
    print("| step | seconds per frame pair | notes |")
    print("|---|---|---|")
    for r in rows:
        print(r)


if __name__ == "__main__":
    main()
