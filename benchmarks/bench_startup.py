"""Benchmark: what a fresh process pays -- the package import, and the first projection.

Each round starts a new Python process (as the CLI and every batch worker do) that imports
the package, loads the *Drosophila* ``_mesh_uv.obj`` and a (190, 509, 188) uint16 volume (as
bench_project), projects at 1024² with 5 offsets once ("first": compiled-kernel loading
included), then three more times ("warm", the minimum). Reported: the import time, which heavy
modules the import loaded, the first and warm projection times, and the ratio
``(import + first) / warm`` (target: at most 5).

The ratio is also taken per round (first and warm from the same process, so they see the
same load) and its median reported. ``--against SRC`` runs, interleaved round by round, the
same child with another checkout's ``src`` first on the path (e.g. the commit before a change,
``git archive <commit> src | tar -x -C /tmp/base``), so that both see the same load of a shared
machine.

Run::

    python benchmarks/bench_startup.py [--rounds 5] [--size 1024] [--against /tmp/base/src]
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

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_project import OBJ, OFFSETS, SPACING, make_volume  # noqa: E402

HEAVY = ("scipy", "skimage", "igl", "numba", "trimesh", "dask", "pandas", "h5py", "tifffile", "qtpy", "napari")


def child(volume: str, mesh: str, size: int) -> None:
    t0 = time.perf_counter()
    import napari_tissue_cartography as ntc

    t_import = time.perf_counter() - t0
    loaded = sorted(k for k in HEAVY if k in sys.modules)
    vol = np.load(volume)
    d = np.load(mesh)
    m = ntc.Mesh(d["v"], d["f"], uv=d["uv"], uv_faces=d["uvf"])
    t = time.perf_counter()
    ntc.project(vol, m, size, OFFSETS, spacing=SPACING)
    first = time.perf_counter() - t
    warm = []
    for _ in range(3):
        t = time.perf_counter()
        ntc.project(vol, m, size, OFFSETS, spacing=SPACING)
        warm.append(time.perf_counter() - t)
    print(json.dumps({"import_s": t_import, "loaded": loaded, "first_s": first, "warm_s": min(warm)}))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--child", nargs=3, default=None)
    ap.add_argument("--against", default=None, help="another checkout's src/, run in interleaved rounds")
    args = ap.parse_args(argv)
    if args.child:
        child(args.child[0], args.child[1], int(args.child[2]))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        vol, mesh = Path(tmp) / "vol.npy", Path(tmp) / "mesh.npz"
        make_volume(vol)
        import napari_tissue_cartography as ntc

        m = ntc.read_obj(OBJ)
        np.savez(mesh, v=m.vertices, f=m.faces, uv=m.uv, uvf=m.uv_faces)
        cmd = [sys.executable, __file__, "--child", str(vol), str(mesh), str(args.size)]
        here = str(Path(ntc.__file__).resolve().parents[1])
        trees = {"this checkout": here} if args.against is None else {"this checkout": here, "against": args.against}
        envs = {k: {**os.environ, "PYTHONPATH": os.pathsep.join([src, os.environ.get("PYTHONPATH", "")])}
                for k, src in trees.items()}
        for env in envs.values():
            # one unmeasured run fills any compiled-kernel cache (a fresh install compiles once)
            subprocess.run(cmd, check=True, capture_output=True, env=env)
        rows = {k: [] for k in trees}
        for _ in range(args.rounds):
            for k, env in envs.items():
                out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout
                rows[k].append(json.loads(out.strip().splitlines()[-1]))
    print(f"machine: {machine()}; {args.rounds} fresh processes per tree, medians"
          + (" (trees in interleaved rounds)" if args.against else "") + "\n")
    print("| tree | import (s) | modules loaded by the import | first projection (s) | warm projection (s) "
          "| (import + first) / warm | per-round ratio (median) |")
    print("|---|---|---|---|---|---|---|")
    for k, rs in rows.items():
        imp = np.median([r["import_s"] for r in rs])
        first = np.median([r["first_s"] for r in rs])
        warm = np.median([r["warm_s"] for r in rs])
        per = np.median([(r["import_s"] + r["first_s"]) / r["warm_s"] for r in rs])
        loaded = ", ".join(rs[0]["loaded"]) or "none of " + "/".join(HEAVY[:9])
        name = k if k == "this checkout" else f"against ({trees[k]})"
        print(f"| {name} | {imp:.3f} | {loaded} | {first:.3f} | {warm:.3f} | {(imp + first) / warm:.1f} | {per:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
