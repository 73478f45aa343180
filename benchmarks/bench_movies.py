"""Benchmark: movies into the OME-Zarr movie store: bounded memory, workers, chunked reads.

A synthetic movie (a sphere of radius 40 µm in a (1, Z, Y, X) uint16 volume per frame, 1 µm
voxels), written as OME-Zarr with ome-zarr-py, each frame with its own UV sphere mesh, is
projected into ``out="movie.ome.zarr"`` (``--size`` px, 3 offsets). Every run is a fresh
subprocess so that peak RSS (``VmHWM``) is that run's own.

1. Peak RSS for T = 10 and T = 100 frames (``out=``, the default ``stack=False``), and for
   contrast T = 100 with ``stack=True`` (the whole movie in memory).
2. Wall time for ``--scale-frames`` frames with ``scheduler=None``, ``1`` and ``2`` (a
   LocalCluster of one-thread worker processes; its start-up time included and also given
   apart), against a single ``project`` call on one frame.
3. Reading the T = 100 store: one frame (``read_projection(store, t)``) and one pixel's time
   course (``store.data()[:, 0, 1, y, x]``).

Run::

    python benchmarks/bench_movies.py [--shape 64 128 128] [--size 256] [--scale-frames 20]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import machine

REPO = Path(__file__).resolve().parents[1]

_CHILD = r"""
import json, sys, time
import numpy as np
sys.path.insert(0, {src!r})
import napari_tissue_cartography as ntc
from napari_tissue_cartography.datasets import ellipsoid_mesh
a = json.loads({args!r})
shape = a["shape"]
c = np.array(shape) / 2
meshes = [ellipsoid_mesh(c, (0.3 * min(shape),) * 3, 24, 48) for _ in range(a["T"])]
import napari_tissue_cartography.batch as B
vols = __import__("napari_tissue_cartography.batch._inputs", fromlist=["x"])._movie_frames(__import__("pathlib").Path(a["movie"]))[: a["T"]]
t0 = time.perf_counter()
if a.get("single"):
    v = ntc.read_volume(a["movie"], t=0)
    ntc.project(v, meshes[0], a["size"], offsets=(-1, 0, 1))  # warm-up (numba cache)
    t0 = time.perf_counter()
    for t in range(3):
        ntc.project(ntc.read_volume(a["movie"], t=t), meshes[t], a["size"], offsets=(-1, 0, 1))
    sec = (time.perf_counter() - t0) / 3
else:
    t_start = time.perf_counter()
    client_s = 0.0
    sched = a["scheduler"]
    if sched:
        from dask.distributed import Client, LocalCluster
        cl = LocalCluster(n_workers=sched, threads_per_worker=1, processes=True, dashboard_address=None)
        sched = Client(cl)
        client_s = time.perf_counter() - t_start
    t0 = time.perf_counter()
    res = ntc.batch_project(vols, meshes, size=a["size"], offsets=(-1, 0, 1), out=a.get("out"),
                            stack=a.get("stack"), scheduler=sched)
    sec = time.perf_counter() - t0
    a["client_s"] = client_s
rss = [int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM")][0] / 1024
print(json.dumps({{"seconds": sec, "rss_mb": rss, "client_s": a.get("client_s", 0.0)}}))
"""


def make_movie(path: Path, T: int, shape) -> None:
    import numpy as np
    import zarr
    from ome_zarr.format import FormatV05
    from ome_zarr.writer import write_image

    g = zarr.open_group(str(path), mode="w", zarr_format=3)
    zz, yy, xx = np.meshgrid(*[np.arange(n, dtype=np.float32) for n in shape], indexing="ij")
    base = (1000 + 5 * zz + 3 * yy + xx).astype(np.uint16)
    import dask.array as da

    data = da.stack([da.from_array(base + t)[None] for t in range(T)])  # (T, 1, Z, Y, X), lazily
    write_image(data, g, fmt=FormatV05(), axes="tczyx", scale_factors=[],
                axes_units={"z": "micrometer", "y": "micrometer", "x": "micrometer"},
                scale={"t": 1.0, "c": 1.0, "z": 1.0, "y": 1.0, "x": 1.0},
                storage_options={"chunks": (1, 1) + tuple(shape)})


def run(args: dict) -> dict:
    code = _CHILD.format(src=str(REPO / "src"), args=json.dumps(args))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO / "benchmarks")
    if out.returncode:
        raise RuntimeError(out.stderr[-3000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shape", type=int, nargs=3, default=[64, 128, 128])
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--scale-frames", type=int, default=20)
    a = ap.parse_args()
    print(machine())
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        movie = d / "in.ome.zarr"
        make_movie(movie, 100, a.shape)
        common = dict(movie=str(movie), shape=a.shape, size=a.size, T_file=100, scheduler=None)
        print(f"\nframes {a.shape} uint16, projection {a.size}x{a.size}, 3 layers, 1 channel\n")
        print("| run | T | peak RSS MB | seconds | s/frame |\n|---|---|---|---|---|")
        for T, stack in ((10, None), (100, None), (100, True)):
            out = None if stack else str(d / f"m{T}.ome.zarr")
            r = run(dict(common, T=T, out=out, stack=stack))
            name = "stack=True (no store)" if stack else "out= store"
            print(f"| {name} | {T} | {r['rss_mb']:.0f} | {r['seconds']:.1f} | {r['seconds'] / T:.3f} |")
        single = run(dict(common, T=3, single=True))
        print(f"\nsingle project call (read frame + project), mean of 3: {single['seconds']:.3f} s\n")
        n = a.scale_frames
        print(f"| scheduler | T | seconds | s/frame | cluster start s | peak RSS MB (client) |\n|---|---|---|---|---|---|")
        for sched in (None, 1, 2):
            r = run(dict(common, T=n, out=str(d / f"s{sched}.ome.zarr"), scheduler=sched))
            print(f"| {sched} | {n} | {r['seconds']:.1f} | {r['seconds'] / n:.3f} | {r['client_s']:.1f} | {r['rss_mb']:.0f} |")
        # chunked reads of the T = 100 store
        sys.path.insert(0, str(REPO / "src"))
        import numpy as np

        import napari_tissue_cartography as ntc

        store = ntc.open_movie(d / "m100.ome.zarr")
        y = x = a.size // 2
        ts = []
        for t in (10, 50, 90):
            t0 = time.perf_counter()
            ntc.read_projection(store.path, t=t)
            ts.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        tc = np.asarray(store._group["0"][:, 0, 1, y, x])
        tc_s = time.perf_counter() - t0
        assert tc.shape == (100,)
        print(f"\nT=100 store: one frame (data + positions + normals) {1000 * np.median(ts):.1f} ms; "
              f"one pixel's time course (100 values) {1000 * tc_s:.1f} ms; chunks {store._group['0'].chunks}")


if __name__ == "__main__":
    main()
