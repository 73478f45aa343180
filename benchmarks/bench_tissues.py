"""Benchmark: the tissue steps (height map, refinement, onion reduction, curvature, thickness).

Synthetic inputs: a wavy sheet in a (40, 256, 256) volume; a Gaussian shell of radius 20 µm
in a (56, 70, 70) volume and an icosphere (2562 vertices) displaced inside it; a 512² projection
of an ellipsoid with 11 offsets; icospheres of 10242 vertices. Median wall time of repeats
after a warm-up call (numba compile excluded).

Run::

    python benchmarks/bench_tissues.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import trimesh

import napari_tissue_cartography as ntc


def timeit(f, repeats):
    f()
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    r = ap.parse_args().repeats
    rng = np.random.default_rng(0)
    z, y, x = np.mgrid[:40, :256, :256].astype(np.float32)
    sheet = (100 * np.exp(-(z - 15 - 4 * np.sin(x / 6.4)) ** 2 / 4.5) + rng.normal(0, 10, z.shape)).astype(np.float32)
    del z, y, x
    res = {}
    res["height_map max_mean (40,256,256)"] = timeit(lambda: ntc.height_map(sheet), r)
    res["height_map max_std bin=2 smoothness=1"] = timeit(lambda: ntc.height_map(sheet, method="max_std", bin=2, smoothness=1.0), r)
    sp = np.array([1.0, 0.8, 0.8])
    zz, yy, xx = np.meshgrid(*[np.arange(n) * s for n, s in zip((56, 70, 70), sp)], indexing="ij")
    c = np.array([27.0, 28.0, 28.5])
    rad = np.sqrt((zz - c[0]) ** 2 + (yy - c[1]) ** 2 + (xx - c[2]) ** 2)
    shell = (100 * np.exp(-(rad - 20) ** 2 / 4.5)).astype(np.float32)
    t = trimesh.creation.icosphere(subdivisions=4, radius=17.0)
    m = ntc.Mesh(np.asarray(t.vertices) + c + [1.5, -1, 0.5], np.asarray(t.faces))
    res["refine_to_signal 2562 vertices ±6 µm, 2 rounds"] = timeit(lambda: ntc.refine_to_signal(m, shell, spacing=sp, search_um=6.0), r)
    e = ntc.datasets.ellipsoid_mesh(semi_axes=(25.0, 30.0, 28.0), center=(28.0, 28.0, 28.0), n_lat=64, n_lon=128)
    vol = ntc.Volume(shell[None], spacing=sp)
    offs = np.linspace(-5, 5, 11)
    base = timeit(lambda: ntc.project(vol, e, 512, offsets=offs), r)
    res["project 512², 11 offsets, reduce=None"] = base
    for how in ("max", "mean", "best_focus"):
        res[f"project 512², 11 offsets, reduce={how}"] = timeit(lambda: ntc.project(vol, e, 512, offsets=offs, reduce=how), r)
    big = trimesh.creation.icosphere(subdivisions=5, radius=10.0)
    s = ntc.Mesh(np.asarray(big.vertices), np.asarray(big.faces))
    s2 = ntc.Mesh(np.asarray(big.vertices) * 1.3, np.asarray(big.faces))
    res["curvature 10242 vertices"] = timeit(lambda: ntc.curvature(s), r)
    res["thickness 10242 → 20480 faces"] = timeit(lambda: ntc.thickness(s, s2), r)
    res["vertex_field_to_uv 512²"] = timeit(lambda: ntc.vertex_field_to_uv(e, e.vertices[:, 0], 512), r)
    for k, v in res.items():
        print(f"| {k} | {v * 1000:.0f} ms |")


if __name__ == "__main__":
    main()
