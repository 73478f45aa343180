"""OBJ reading / writing: napari-tissue-cartography vs blender-tissue-cartography 0.0.5.

Run from the repository root::

    python benchmarks/bench_io.py [--repeats 7] [--rounds 3] [--btc-python /work/btcvenv/bin/python]

btc runs in its own virtual environment (it pins an older libigl), in a subprocess; each round
times ours in this process and btc in a fresh subprocess, one after the other, so that both see
the same machine load. Reported: the median over all repeats of all rounds (wall time of the
call alone, and process CPU time, which a loaded machine disturbs less; btc's import and a
first warm-up call excluded, as ours). Prints a markdown table.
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
from _machine import machine as _machine

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

from napari_tissue_cartography.io.obj import read_obj, write_obj  # noqa: E402

DATA = Path(os.environ.get("NTC_SHARED_DATA", REPO.parent / "shared" / "data")) / "btc"
CASES = [
    ("midgut mesh_01.obj (20k v, 40k f, no UV)", "midgut/meshes/mesh_01.obj"),
    ("midgut initial_uv.obj (20k v, UV + vn)", "midgut/initial_uv.obj"),
    ("Drosophila _mesh_uv.obj (8k v, UV + vn)", "drosophila/Drosophila_CAAX-mCherry_mesh_uv.obj"),
]

BTC_SCRIPT = r"""
import json, sys, time, tempfile, os, warnings
warnings.simplefilter("ignore")
from blender_tissue_cartography import mesh
path, repeats = sys.argv[1], int(sys.argv[2])
m = mesh.ObjMesh.read_obj(path)  # warm-up (imports, caches)
read, read_cpu = [], []
for _ in range(repeats):
    t, c = time.perf_counter(), time.process_time()
    m = mesh.ObjMesh.read_obj(path)
    read.append(time.perf_counter() - t); read_cpu.append(time.process_time() - c)
write, write_cpu = [], []
d = tempfile.mkdtemp()
for i in range(repeats):
    out = os.path.join(d, f"w{i}.obj")
    t, c = time.perf_counter(), time.process_time()
    m.write_obj(out)
    write.append(time.perf_counter() - t); write_cpu.append(time.process_time() - c)
print(json.dumps({"read": read, "write": write, "read_cpu": read_cpu, "write_cpu": write_cpu}))
"""


def _ours(path: Path, repeats: int) -> dict:
    m = read_obj(path)  # warm-up
    read, read_cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        m = read_obj(path)
        read.append(time.perf_counter() - t)
        read_cpu.append(time.process_time() - c)
    write, write_cpu = [], []
    with tempfile.TemporaryDirectory() as d:
        for i in range(repeats):
            out = Path(d) / f"w{i}.obj"
            t, c = time.perf_counter(), time.process_time()
            write_obj(m, out)
            write.append(time.perf_counter() - t)
            write_cpu.append(time.process_time() - c)
    return {"read": read, "write": write, "read_cpu": read_cpu, "write_cpu": write_cpu}


def _btc(python: str, path: Path, repeats: int) -> dict | None:
    r = subprocess.run([python, "-c", BTC_SCRIPT, str(path), str(repeats)], capture_output=True, text=True)
    if r.returncode != 0:
        print(f"btc failed on {path.name}: {r.stderr.strip()[-500:]}", file=sys.stderr)
        return None
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--btc-python", default=os.environ.get("BTC_PYTHON", "/work/btcvenv/bin/python"))
    args = ap.parse_args(argv)
    if not DATA.is_dir():
        print(f"reference data not found at {DATA} (set NTC_SHARED_DATA)", file=sys.stderr)
        return 1
    have_btc = Path(args.btc_python).exists()
    rows = []
    for label, rel in CASES:
        path = DATA / rel
        keys = ("read", "write", "read_cpu", "write_cpu")
        ours = {k: [] for k in keys}
        btc = {k: [] for k in keys}
        for _ in range(args.rounds):
            o = _ours(path, args.repeats)
            for k in o:
                ours[k] += o[k]
            if have_btc:
                b = _btc(args.btc_python, path, args.repeats)
                if b:
                    for k in b:
                        btc[k] += b[k]
        for op in ("read", "write"):
            med = {k: float(np.median(v)) if v else float("nan") for k, v in ours.items()}
            mo, mo_c = med[op], med[op + "_cpu"]
            mb = float(np.median(btc[op])) if btc[op] else float("nan")
            mb_c = float(np.median(btc[op + "_cpu"])) if btc[op + "_cpu"] else float("nan")
            rows.append((label, op, mo, mb, mo_c, mb_c))

    print(f"Machine: {_machine()}")
    print(f"Median of {args.rounds} rounds x {args.repeats} repeats; btc 0.0.5 via {args.btc_python}\n")
    print("| file | operation | ntc wall (s) | btc 0.0.5 wall (s) | speed-up (wall) | speed-up (CPU time) |")
    print("|---|---|---|---|---|---|")

    def f(x):
        return f"{x:.4f}" if np.isfinite(x) else "n/a"

    for label, op, mo, mb, mo_c, mb_c in rows:
        sp = f"{mb / mo:.2f}x" if np.isfinite(mb) else "n/a"
        sp_c = f"{mb_c / mo_c:.2f}x" if np.isfinite(mb_c) and mo_c > 0 else "n/a"
        name = "read_obj" if op == "read" else "write_obj"
        print(f"| {label} | {name} | {f(mo)} | {f(mb)} | {sp} | {sp_c} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
