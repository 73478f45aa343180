"""Benchmark: per-frame UV transfer through the btc midgut time-lapse, ours vs btc 0.0.5.

    python benchmarks/bench_transfer.py [--repeats 3] [--frames 10] [--btc /work/btcvenv/bin/python]

Both programs carry ``initial_uv.obj`` (frame 1, with UV) through ``meshes/mesh_02..10.obj``
frame by frame (k → k+1). btc's per-frame pipeline, as its time-lapse tutorial does it:
``registration.align_by_centroid_and_intertia(..., scale=True)``, ``registration.icp(...)``,
``wrapping.shrinkwrap_igl(...)``, ``smoothing.smooth_laplacian_on_surface(..., n_iter=5,
lamb=0.5, n_iter_laplace=10)``, run by btc's own interpreter in a subprocess. Ours:
``transfer_uv(..., method="shrinkwrap")``. Times are per frame (file reading excluded),
medians over the frames and repeats; the quality of both results is measured by the same
code (:func:`napari_tissue_cartography.transfer.transfer_qc`).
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

HERE = Path(__file__).resolve().parent
DATA = Path(os.environ.get("NTC_SHARED_DATA", HERE.parent.parent / "shared" / "data")) / "btc" / "midgut"

BTC_SCRIPT = r"""
import json, sys, time, warnings
import numpy as np
warnings.simplefilter("ignore")
from blender_tissue_cartography import mesh as tcmesh, registration as tcreg
from blender_tissue_cartography import wrapping as tcwrap, smoothing as tcsmooth
data, n_frames, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
np.random.seed(0)
src = tcmesh.ObjMesh.read_obj(f"{data}/initial_uv.obj")
targets = [tcmesh.ObjMesh.read_obj(f"{data}/meshes/mesh_{i:02d}.obj") for i in range(2, n_frames + 1)]
times, steps, verts = [], [], []
for tgt in targets:
    t0 = time.perf_counter()
    aff, _ = tcreg.align_by_centroid_and_intertia(src.vertices, tgt.vertices, scale=True)
    t1 = time.perf_counter()
    trafo, aligned, _ = tcreg.icp(src.vertices, tgt.vertices, initial=aff, threshold=1e-4,
                                  max_iterations=100, include_scaling=True, n_samples=5000)
    t2 = time.perf_counter()
    reg = tcmesh.ObjMesh(aligned, src.faces, texture_vertices=src.texture_vertices, name=src.name)
    reg.set_normals()
    wrapped = tcwrap.shrinkwrap_igl(reg, tgt, n_iter_smooth_target=10, n_iter_smooth_wrapped=10)
    t3 = time.perf_counter()
    smoothed = tcsmooth.smooth_laplacian_on_surface(wrapped, n_iter=5, lamb=0.5, n_iter_laplace=10)
    t4 = time.perf_counter()
    times.append(t4 - t0)
    steps.append([t1 - t0, t2 - t1, t3 - t2, t4 - t3])
    verts.append(np.asarray(smoothed.vertices))
    src = smoothed
np.savez(out, *verts)
print(json.dumps({"times": times, "steps": steps}))
"""


def run_ours(frames, ref, repeats):
    from napari_tissue_cartography.transfer import transfer_uv

    times, results = [], None
    for _ in range(repeats):
        cur, out = ref, []
        for tgt in frames[1:]:
            t0 = time.perf_counter()
            cur = transfer_uv(cur, tgt, "shrinkwrap")
            times.append(time.perf_counter() - t0)
            out.append(cur)
        results = out
    return times, results


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--btc", default="/work/btcvenv/bin/python")
    ap.add_argument("--skip-btc", action="store_true")
    args = ap.parse_args(argv)

    from napari_tissue_cartography.io import read_obj
    from napari_tissue_cartography.transfer import transfer_qc, transfer_uv

    ref = read_obj(DATA / "initial_uv.obj")
    frames = [read_obj(DATA / "meshes" / f"mesh_{i:02d}.obj") for i in range(1, args.frames + 1)]
    transfer_uv(ref, frames[1])  # warm-up (imports, caches)

    ours_t, ours_res = run_ours(frames, ref, args.repeats)
    btc_t = btc_steps = btc_res = None
    if not args.skip_btc and Path(args.btc).exists():
        with tempfile.TemporaryDirectory() as td:
            script = Path(td) / "btc_transfer.py"
            script.write_text(BTC_SCRIPT)
            out = Path(td) / "btc.npz"
            p = subprocess.run([args.btc, str(script), str(DATA), str(args.frames), str(out)],
                               capture_output=True, text=True, check=True)
            info = json.loads(p.stdout.strip().splitlines()[-1])
            btc_t, btc_steps = info["times"], np.asarray(info["steps"])
            z = np.load(out)
            btc_res = [z[f"arr_{i}"] for i in range(len(z.files))]
    # a second pass of ours after btc: the machine is shared, take the median of both passes
    t2, _ = run_ours(frames, ref, 1)
    ours_t += t2

    # QC and the conformal method, ours only (btc's harmonic wrap fails under numpy 2)
    t0 = time.perf_counter()
    qcs = [transfer_qc(m, f, ref) for m, f in zip(ours_res, frames[1:])]
    qc_time = (time.perf_counter() - t0) / len(qcs)
    t0 = time.perf_counter()
    transfer_uv(ref, frames[1], "conformal")
    conf_time = time.perf_counter() - t0
    t0 = time.perf_counter()
    transfer_uv(ref, frames[1], "rigid")
    rigid_time = time.perf_counter() - t0

    print(f"machine: {_machine()}\n")
    print(f"midgut: {ref.n_vertices} vertices, frames 2..{args.frames} reached frame by frame from initial_uv.obj\n")
    print("| per frame | ours (s) | btc 0.0.5 (s) | speed-up |")
    print("|---|---|---|---|")
    om = float(np.median(ours_t))
    if btc_t is not None:
        bm = float(np.median(btc_t))
        print(f"| shrink-wrap transfer (rigid + ICP + wrap + smoothing) | {om:.3f} | {bm:.3f} | {bm / om:.1f}x |")
        names = ["inertia alignment", "ICP", "shrinkwrap_igl", "smooth_laplacian_on_surface"]
        for k, nm in enumerate(names):
            print(f"| btc step: {nm} | | {np.median(btc_steps[:, k]):.3f} | |")
    else:
        print(f"| shrink-wrap transfer | {om:.3f} | (btc not run) | |")
    print(f"| rigid only | {rigid_time:.3f} | | |")
    print(f"| conformal (cMCF sphere map + Möbius) | {conf_time:.3f} | (fails under numpy 2) | |")
    print(f"| QC of one frame (both-way distances, distortion) | {qc_time:.3f} | | |")
    print(f"\nours: median of {len(ours_t)} frame transfers ({args.repeats + 1} passes); "
          f"btc: median of {len(btc_t) if btc_t else 0}.\n")
    print("| quality (over frames 2..10) | ours | btc 0.0.5 |")
    print("|---|---|---|")
    b_qcs = None
    if btc_res is not None:
        from napari_tissue_cartography.types import Mesh

        b_qcs = [transfer_qc(Mesh(v, ref.faces), Mesh(f.vertices, f.faces), Mesh(ref.vertices, ref.faces))
                 for v, f in zip(btc_res, frames[1:])]

    def agg(q, key, fn):
        return f"{fn([r[key] for r in q]):.3g}" if q else "-"

    for key, label, fn in [("mean_distance", "mean distance to target, worst frame (µm)", max),
                           ("max_distance", "max distance to target, worst frame (µm)", max),
                           ("mean_distance_back", "target → mesh mean distance, worst frame (µm)", max),
                           ("hausdorff", "Hausdorff distance, worst frame (µm)", max),
                           ("inverted", "inverted triangles, total", sum),
                           ("conformal_p99", "conformal distortion p99 vs reference, worst frame", max),
                           ("area_log_std", "std of log area ratio vs reference, worst frame", max)]:
        print(f"| {label} | {agg(qcs, key, fn)} | {agg(b_qcs, key, fn)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
