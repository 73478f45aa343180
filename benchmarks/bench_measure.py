"""Benchmark: distortion maps and surface calculus, ours vs blender-tissue-cartography (btc) 0.0.5.

* Distortion map of the Drosophila ``_mesh_uv.obj`` (8,160 vertices) on btc's N×N UV grid:
  ours ``area_factor`` (finite differences of the positions map, and the per-face Jacobian
  with ``mesh=``; the positions map is baked once by ``uv_to_3d`` and timed separately) vs
  btc ``diffgeo.get_area_distortion_in_UV(mesh, uv_grid_steps=N)`` (per-vertex area ratio
  interpolated onto the grid). Agreement: median |ours / btc - 1| over the pixels where both
  are finite, ours converted to µm² per UV unit² (÷ pixel UV area 1/(N-1)²).
* Divergence + curl of a rigid rotation ω × x on the 20k-vertex midgut ``mesh_01.obj``
  (time) and on an icosphere of radius 10 µm with 2,562 vertices (max error against the
  analytic 0 and 2 ω·n̂): ours ``surface_divergence`` + ``surface_curl`` vs btc
  ``diffgeo.get_div`` + ``diffgeo.get_rot``.
* ``measure_labels`` of 2,000 Voronoi cells on a 1024² sphere projection (no btc counterpart).

btc runs in ``$BTC_PYTHON`` (default /work/btcvenv/bin/python), a subprocess, same machine.
Times are medians of repeats after a warm-up call.

Run::

    python benchmarks/bench_measure.py [--sizes 512 1024] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from _machine import cpu_model as _cpu

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("NTC_SHARED_DATA", REPO.parent / "shared" / "data")) / "btc"
OBJ = SHARED / "drosophila" / "Drosophila_CAAX-mCherry_mesh_uv.obj"
MIDGUT = SHARED / "midgut" / "meshes" / "mesh_01.obj"
BTC_PYTHON = os.environ.get("BTC_PYTHON", "/work/btcvenv/bin/python")
OMEGA = [0.3, -0.5, 0.8]

BTC_SCRIPT = r"""
import json, sys, time, warnings
import numpy as np
warnings.filterwarnings("ignore")
from blender_tissue_cartography import mesh as tcmesh, diffgeo
args = json.loads(sys.argv[1])
out = {}
def med(f, n):
    f()
    ts = []
    for _ in range(n):
        t = time.perf_counter(); r = f(); ts.append(time.perf_counter() - t)
    return float(np.median(ts)), r
m = tcmesh.ObjMesh.read_obj(args["obj"])
for n in args["sizes"]:
    t, d = med(lambda: diffgeo.get_area_distortion_in_UV(m, uv_grid_steps=n), args["repeats"])
    np.save(args["tmp"] + f"/btc_distortion_{n}.npy", d)
    out[f"distortion_{n}"] = t
w = np.array(args["omega"])
g = tcmesh.ObjMesh.read_obj(args["midgut"])
V, F = np.asarray(g.vertices, float), np.asarray(g.tris)
fld = np.cross(w, V - V.mean(0))
t, _ = med(lambda: (diffgeo.get_div(fld, V, F), diffgeo.get_rot(fld, V, F)), args["repeats"])
out["calculus_midgut"] = t
V = np.load(args["tmp"] + "/ico_v.npy"); F = np.load(args["tmp"] + "/ico_f.npy")
x = V; n = x / np.linalg.norm(x, axis=1, keepdims=True)
fld = np.cross(w, x)
div = diffgeo.get_div(fld, V, F); rot = diffgeo.get_rot(fld, V, F)
out["ico_div_err"] = float(np.abs(div).max() / (2 * np.linalg.norm(w)))
out["ico_rot_err"] = float(np.abs(rot - 2 * n @ w).max() / (2 * np.linalg.norm(w)))
out["ico_rot_over_wn"] = float(np.median(rot / (n @ w)))
print(json.dumps(out))
"""


def _median(f, n):
    f()
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        r = f()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)), r


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[512, 1024])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)

    import tempfile

    import trimesh

    import napari_tissue_cartography as ntc
    from napari_tissue_cartography import measure as M
    from napari_tissue_cartography.measure._distortion import _cell_weights

    tmp = tempfile.mkdtemp(prefix="bench_measure_")
    ico = trimesh.creation.icosphere(subdivisions=4, radius=10.0)
    np.save(f"{tmp}/ico_v.npy", np.asarray(ico.vertices, float))
    np.save(f"{tmp}/ico_f.npy", np.asarray(ico.faces, np.int64))
    btc = None
    try:
        res = subprocess.run(
            [BTC_PYTHON, "-c", BTC_SCRIPT, json.dumps(dict(obj=str(OBJ), midgut=str(MIDGUT), sizes=args.sizes,
                                                           repeats=args.repeats, omega=OMEGA, tmp=tmp))],
            capture_output=True, text=True, check=True,
        )
        btc = json.loads(res.stdout.strip().splitlines()[-1])
    except (OSError, subprocess.CalledProcessError) as exc:
        print(f"btc run failed: {exc}\n{getattr(exc, 'stderr', '')}", file=sys.stderr)

    mesh = ntc.read_obj(OBJ)
    rows = []
    for n in args.sizes:
        t_bake, (pos, _) = _median(lambda: ntc.uv_to_3d(mesh, n, grid="btc"), args.repeats)
        t_fd, a = _median(lambda: M.area_factor(pos, grid="btc"), args.repeats)
        t_mesh, am = _median(lambda: M.area_factor(pos, grid="btc", mesh=mesh), args.repeats)
        agree = ""
        if btc is not None:
            d = np.load(f"{tmp}/btc_distortion_{n}.npy")
            ours = M.area_factor(pos, grid="btc", mesh=mesh) * (n - 1) ** 2
            # undo the half-cell weights of the square's edge pixels for a like-for-like ratio
            ours /= _cell_weights(n, n, "btc")
            ok = np.isfinite(d) & np.isfinite(ours) & (d > 0)
            agree = f"{np.median(np.abs(ours[ok] / d[ok] - 1)):.3f}"
        area = ntc.surface_area(mesh)
        rows.append(
            f"| distortion map {n}² (btc grid) | {t_fd:.3f} (+ bake {t_bake:.3f}) | {t_mesh:.3f} | "
            f"{btc[f'distortion_{n}']:.3f} | {agree} | sum/mesh area - 1: {np.nansum(a) / area - 1:+.1e} (fd), "
            f"{np.nansum(am) / area - 1:+.1e} (mesh) |"
            if btc
            else f"| distortion map {n}² | {t_fd:.3f} | {t_mesh:.3f} | - | - | |"
        )
    g = ntc.read_obj(MIDGUT)
    w = np.array(OMEGA)
    fld = np.cross(w, g.vertices - g.vertices.mean(0))
    t_calc, _ = _median(
        lambda: (ntc.surface_divergence(g, fld, check_tangent=False), ntc.surface_curl(g, fld, check_tangent=False)),
        args.repeats,
    )
    m = ntc.Mesh(ico.vertices, ico.faces)
    x = m.vertices
    nrm = x / np.linalg.norm(x, axis=1, keepdims=True)
    f = np.cross(w, x)
    e_div = np.abs(ntc.surface_divergence(m, f)).max() / (2 * np.linalg.norm(w))
    e_curl = np.abs(ntc.surface_curl(m, f) - 2 * nrm @ w).max() / (2 * np.linalg.norm(w))
    rows.append(
        f"| div + curl, midgut mesh_01 ({g.n_vertices} vertices) | {t_calc:.3f} | | "
        f"{btc['calculus_midgut']:.3f} | | |" if btc else f"| div + curl midgut | {t_calc:.3f} | | - | | |"
    )
    if btc:
        rows.append(
            f"| rigid rotation on icosphere (2562 v.): max rel. error div / curl | {e_div:.1e} / {e_curl:.1e} | | "
            f"{btc['ico_div_err']:.1e} / {btc['ico_rot_err']:.1e} | | btc's get_rot returns {btc['ico_rot_over_wn']:.2f} ω·n̂ "
            "(half the curl) |"
        )
    # measure_labels: 2000 cells on a 1024² sphere projection
    from skimage.segmentation import watershed

    nn = 1024
    i, j = np.mgrid[0:nn, 0:nn].astype(np.float64)
    u, v = (j + 0.5) / nn, 1 - (i + 0.5) / nn
    phi, th = 2 * np.pi * u, np.pi * (1 - v)
    unit = np.stack([np.cos(th), np.sin(th) * np.cos(phi), np.sin(th) * np.sin(phi)])
    proj = ntc.Projection(data=unit[None, :1], positions=10 * unit, normals=unit, offsets=[0.0])
    rng = np.random.default_rng(0)
    seeds = np.zeros((nn, nn), np.int32)
    pts = rng.integers(0, nn, (2000, 2))
    seeds[pts[:, 0], pts[:, 1]] = np.arange(1, 2001)
    lab = watershed(np.zeros((nn, nn)), seeds)
    t_lab, df = _median(lambda: ntc.measure_labels(proj, lab), max(1, args.repeats // 2))
    rows.append(f"| measure_labels, {len(df)} cells on 1024² | {t_lab:.3f} | | (none) | | all columns, 1 channel |")

    print(f"machine: {os.cpu_count()} cores (nproc), {_cpu()}; python {platform.python_version()}")
    print()
    print("| task | ours (s) | ours, mesh Jacobian (s) | btc 0.0.5 (s) | median rel. diff vs btc | notes |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(r)


if __name__ == "__main__":
    main()
