"""Benchmark: UV maps of btc's real meshes, ours vs btc 0.0.5 where btc has the same step.

Drosophila ``_mesh_uv.obj`` (8,160 vertices, closed) and midgut ``meshes/mesh_01.obj``
(20,212 vertices, closed tube) from ../shared/data. Median of repeats of the call only.
btc runs in $BTC_PYTHON (default /work/btcvenv/bin/python) on the same arrays.

    python benchmarks/bench_uv.py [--repeats 3]

Prints a markdown table; results are recorded in docs/benchmarks/uv.md. The quality columns
are :func:`napari_tissue_cartography.uv.uv_quality` of each map.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("NTC_SHARED_DATA", REPO.parent / "shared" / "data")) / "btc"
BTC_PYTHON = os.environ.get("BTC_PYTHON", "/work/btcvenv/bin/python")
BTC_CODE = r"""
import json, sys, time, numpy as np
from blender_tissue_cartography import harmonic, diffgeo, mesh as tcmesh
d = np.load(sys.argv[1]); R = int(sys.argv[2]); out = {}
def med(fn):
    ts = []
    for _ in range(R):
        t = time.perf_counter(); fn(); ts.append(time.perf_counter() - t)
    return float(np.median(ts))
cut = tcmesh.ObjMesh(d["cut_v"], d["cut_f"].tolist())
out["harmonic_disk"] = med(lambda: harmonic.map_to_disk(cut))
full = tcmesh.ObjMesh(d["v"], d["f"].tolist())
out["axis"] = med(lambda: tcmesh.project_from_axis(full, np.array([0, 0, 1.0]), np.array([0, 1.0, 0])))
def dist():
    diffgeo.compute_per_vertex_area_distortion(d["uv"], d["uvf"], d["v"], d["f"])
    diffgeo.compute_per_vertex_angle_distortion(d["uv"], d["uvf"], d["v"], d["f"])
    tcmesh.get_flipped_uv_triangles(d["uv"], d["uvf"])
out["quality"] = med(dist)
print(json.dumps(out))
"""


def med(fn, r):
    ts, res = [], None
    for _ in range(r):
        t = time.perf_counter(); res = fn(); ts.append(time.perf_counter() - t)
    return float(np.median(ts)), res


def load(path):
    import igl  # geometry and UV only; independent of the OBJ reader under test elsewhere

    v, tc, _, f, ftc, _ = igl.readOBJ(str(path))
    from napari_tissue_cartography.types import Mesh
    return Mesh(v, f, uv=tc, uv_faces=ftc) if len(tc) else Mesh(v, f)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    from napari_tissue_cartography import uv as U
    from napari_tissue_cartography.types import Mesh
    R = a.repeats
    rows = []

    def q(m):
        x = U.uv_quality(m)
        return (f"{x['n_flipped']} | {x['conformal_mean']:.3f} / {x['conformal_p95']:.3f} | "
                f"{x['area_log_abs_mean']:.3f} | {x['n_charts']}")

    for name, path in [("Drosophila", DATA / "drosophila" / "Drosophila_CAAX-mCherry_mesh_uv.obj"),
                       ("midgut 01", DATA / "midgut" / "meshes" / "mesh_01.obj")]:
        mf = load(path)
        m = Mesh(mf.vertices, mf.faces)
        poles = m.vertices[U.principal_poles(m)]
        t_path, path_v = med(lambda: U.geodesic_path(m, U.closest_vertices(m, poles)), R)
        rows.append((name, "closest_vertices + geodesic_path (pole to pole)", t_path, None, f"{len(path_v)} vertices | | | "))
        cut, _ = U.cut_along_path(m, path_v)
        t, _ = med(lambda: U.cut_along_path(m, path_v), R)
        rows.append((name, "cut_along_path", t, None, " | | | "))
        btc = {}
        with tempfile.TemporaryDirectory() as td:
            ref = mf if mf.uv is not None else U.uv_from_seam(m, path_v)
            np.savez(Path(td) / "d.npz", cut_v=cut.vertices, cut_f=cut.faces, v=m.vertices, f=m.faces,
                     uv=ref.uv, uvf=ref.uv_faces)
            if Path(BTC_PYTHON).exists():
                r = subprocess.run([BTC_PYTHON, "-c", BTC_CODE, str(Path(td) / "d.npz"), str(R)],
                                   capture_output=True, text=True)
                if r.returncode == 0:
                    btc = json.loads(r.stdout.strip().splitlines()[-1])
                else:
                    print(r.stderr[-2000:], file=sys.stderr)
        t, out = med(lambda: U.uv_disk(cut, method="harmonic"), R)
        rows.append((name, "uv_disk harmonic of the cut mesh (btc: harmonic.map_to_disk)", t, btc.get("harmonic_disk"), q(out)))
        for meth in ("harmonic", "lscm", "arap", "slim"):
            t, out = med(lambda: U.uv_from_seam(m, path_v, method=meth), R)
            rows.append((name, f"uv_from_seam {meth} (cut + map)", t, None, q(out)))
        for fn, lab in ((U.uv_spherical, "uv_spherical"), (U.uv_cylindrical, "uv_cylindrical"), (U.uv_tube, "uv_tube (caps separate)")):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t, out = med(lambda: fn(m), R)
            rows.append((name, lab, t, None, q(out)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a closed surface folds over: expected
            t, out = med(lambda: U.uv_axis(m, 0), R)
        rows.append((name, "uv_axis", t, btc.get("axis"), "(overlapping) | | | "))
        t, out = med(lambda: U.uv_atlas(m), 1)
        rows.append((name, "uv_atlas (xatlas, 1 run)", t, None, q(out)))
        t, _ = med(lambda: U.uv_quality(ref), R)
        rows.append((name, "uv_quality (btc: area + angle distortion + flips)", t, btc.get("quality"), " | | | "))

    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.processor())
    print(f"machine: {os.cpu_count()} cores (nproc), {cpu}; repeats {R} (median)\n")
    print("| mesh | step | ours (s) | btc 0.0.5 (s) | flipped | conformal mean / p95 | mean abs log area | charts |")
    print("|---|---|---|---|---|---|---|---|")
    for name, step, t, tb, qq in rows:
        print(f"| {name} | {step} | {t:.3f} | {'' if tb is None else f'{tb:.3f}'} | {qq} |")


if __name__ == "__main__":
    main()
