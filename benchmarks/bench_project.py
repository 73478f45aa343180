"""Benchmark: cartographic projection, ours vs blender-tissue-cartography (btc) 0.0.5.

Drosophila ``_mesh_uv.obj`` (8,160 vertices) from ../shared/data, a (190, 509, 188) uint16
volume (the tiny stack upsampled with ``scipy.ndimage.zoom(order=1)``), 5 normal offsets
-2..2 µm, one channel, 1.05 µm voxels. Each measurement runs in its own subprocess (ours in
this venv, btc in ``$BTC_PYTHON``, default /work/btcvenv/bin/python), so that peak RSS
(``VmHWM`` of /proc/self/status, the process's own high-water mark) is that of one projection. Times are of the projection call only
(wall clock and process CPU time), after one warm-up call (the compiled kernels loaded);
btc and ours run in interleaved rounds so that both see the same load of a shared machine.

Run::

    python benchmarks/bench_project.py [--sizes 512 1024 2048] [--rounds 3] [--repeats 3]

Prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _machine import machine

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("NTC_SHARED_DATA", REPO.parent / "shared" / "data")) / "btc" / "drosophila"
OBJ = DATA / "Drosophila_CAAX-mCherry_mesh_uv.obj"
TINY = DATA / "Drosophila_CAAX-mCherry-tiny.tif"
SHAPE = (190, 509, 188)
SPACING = 1.05
OFFSETS = [-2.0, -1.0, 0.0, 1.0, 2.0]
BTC_PYTHON = os.environ.get("BTC_PYTHON", "/work/btcvenv/bin/python")


def _rss_mb() -> float:
    # current RSS from /proc (Linux); ru_maxrss is the peak (KiB on Linux)
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _peak_mb() -> float:
    # VmHWM is this process's own peak: ru_maxrss would include the parent's RSS at fork/exec
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def make_volume(path: Path) -> None:
    import tifffile
    from scipy import ndimage

    tiny = tifffile.imread(TINY)
    zoom = [s / t for s, t in zip(SHAPE, tiny.shape)]
    vol = ndimage.zoom(tiny.astype(np.float32), zoom, order=1)
    assert vol.shape == SHAPE, vol.shape
    np.save(path, np.clip(np.round(vol), 0, 65535).astype(np.uint16))


def worker(args) -> None:
    vol = np.load(args.volume)
    if args.worker == "ours":
        import napari_tissue_cartography as ntc

        mesh = ntc.read_obj(str(OBJ)) if _has_read_obj(ntc) else _igl_mesh(ntc)

        def run(n):
            return ntc.project(vol, mesh, n, OFFSETS, grid=args.grid, spacing=SPACING).data

    else:
        import warnings

        warnings.simplefilter("ignore")
        from blender_tissue_cartography import interpolation, mesh as tcmesh

        mesh = tcmesh.ObjMesh.read_obj(str(OBJ))
        image = vol[None]

        def run(n):
            return interpolation.create_cartographic_projections(
                image, mesh, np.full(3, SPACING), normal_offsets=np.array(OFFSETS), uv_grid_steps=n
            )[0]

    t = time.perf_counter()
    run(64)  # warm-up (numba cache load / first-call overheads)
    warm = time.perf_counter() - t
    before = _rss_mb()
    times, cpu = [], []
    for _ in range(args.repeats):
        t, c = time.perf_counter(), time.process_time()
        out = run(args.size)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
        if args.save:
            np.save(args.save, np.asarray(out, np.float32))
        del out
    print(json.dumps({"times": times, "cpu": cpu, "warmup_s": warm, "rss_before_mb": before, "peak_mb": _peak_mb()}))


def _has_read_obj(ntc) -> bool:
    try:
        import inspect

        return "NotImplementedError" not in inspect.getsource(ntc.read_obj)
    except (OSError, TypeError):
        return True


def _igl_mesh(ntc):
    import igl

    from napari_tissue_cartography.mesh import corner_normals_to_vertex_normals

    V, TC, N, F, FTC, FN = igl.readOBJ(str(OBJ))
    return ntc.Mesh(V, F, uv=TC, uv_faces=FTC, normals=corner_normals_to_vertex_normals(len(V), F, N, FN))


def _spawn(python, which, size, grid, repeats, volume, save=None) -> dict:
    cmd = [python, __file__, "--worker", which, "--size", str(size), "--grid", grid,
           "--repeats", str(repeats), "--volume", str(volume)]
    if save:
        cmd += ["--save", str(save)]
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if r.returncode:
        raise RuntimeError(f"{which} worker failed:\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[512, 1024, 2048])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--worker", choices=["ours", "btc"])
    ap.add_argument("--size", type=int)
    ap.add_argument("--grid", default="btc")
    ap.add_argument("--volume")
    ap.add_argument("--save")
    args = ap.parse_args()
    if args.worker:
        return worker(args)

    import napari_tissue_cartography as ntc

    with tempfile.TemporaryDirectory() as tmp:
        vol_path = Path(tmp) / "volume.npy"
        make_volume(vol_path)
        vol_mb = vol_path.stat().st_size / 2**20
        rows = []
        for n in args.sizes:
            # interleaved rounds (btc, ours btc grid, ours centre grid) so that all three see
            # the same machine load; medians over all rounds
            res = {"btc": [], "ours-btc": [], "ours-center": []}
            agree = ""
            for rnd in range(args.rounds):
                b_save = Path(tmp) / f"btc_{n}.npy" if rnd == 0 else None
                res["btc"].append(_spawn(BTC_PYTHON, "btc", n, "btc", 1, vol_path, save=b_save))
                for grid in ("btc", "center"):
                    o_save = Path(tmp) / f"ours_{n}.npy" if (rnd == 0 and grid == "btc") else None
                    res[f"ours-{grid}"].append(_spawn(sys.executable, "ours", n, grid, args.repeats, vol_path, save=o_save))
                if rnd == 0:
                    a, b = np.load(Path(tmp) / f"ours_{n}.npy"), np.load(b_save)
                    same_nan = bool(np.array_equal(np.isnan(a), np.isnan(b)))
                    ok = ~np.isnan(a)
                    rel = float(np.max(np.abs(a[ok] - b[ok])) / max(np.max(np.abs(b[ok])), 1e-30))
                    agree = f"NaN masks {'identical' if same_nan else 'DIFFER'}, max rel diff {rel:.1e}"

            def med(key, field="times"):
                return float(np.median([t for r in res[key] for t in r[field]]))

            def peak(key):
                return max(r["peak_mb"] for r in res[key])

            tb, cb = med("btc"), med("btc", "cpu")
            for grid in ("btc", "center"):
                key = f"ours-{grid}"
                to, co = med(key), med(key, "cpu")
                rows.append((n, grid, tb, to, tb / to, cb, co, peak("btc"), peak(key),
                             max(r["rss_before_mb"] for r in res[key]), agree if grid == "btc" else ""))
        load = os.getloadavg()
        print(f"Machine: {machine()}; load average at the end {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (1/5/15 min)\n")
        print(f"Volume {SHAPE} uint16 ({vol_mb:.0f} MB), {len(OFFSETS)} layers, 1 channel, {SPACING} µm voxels; "
              f"ntc {ntc.__version__}, btc 0.0.5. {args.rounds} interleaved rounds; per round btc 1 call, ours "
              f"{args.repeats} calls per grid; medians over all calls. CPU = process time (all threads).\n")
        print("| size | our grid | btc (s) | ours (s) | speed-up | btc CPU (s) | our CPU (s) | btc peak RSS (MB) | "
              "our peak RSS (MB) | our RSS before the call (MB) | output vs btc |")
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        for n, grid, tb, to, x, cb, co, pb, po, rb, agree in rows:
            print(f"| {n}² | {grid} | {tb:.2f} | {to:.3f} | {x:.0f}x | {cb:.2f} | {co:.3f} | {pb:.0f} | {po:.0f} | "
                  f"{rb:.0f} | {agree} |")

if __name__ == "__main__":
    main()
