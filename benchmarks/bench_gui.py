"""Benchmark: the GUI side of live vertex shading and of making a projection's layers.

Times what the plugin adds around the computation, in a napari Viewer that is not shown
(``show=False``; under a virtual X display started here when ``$DISPLAY`` is unset), so the
OpenGL draw (and the texture upload, which happens at the draw) is excluded: only Python
and layer updates are timed.

(a) **live shading, one slider step**: a 10,000-vertex surface (a 100 × 100 grid sheet) in a
    (1, 64, 128, 128) float32 volume; the Vertex shading widget has shaded once; each step
    sets the offset slider (``widget.offset.value = x``, which fires the widget's slider
    callback) and waits until the shading layer's ``vertex_values`` hold the new offset's
    values and the widget is idle (a worker, if the widget uses one, has delivered). The
    sampling itself is timed alone for comparison (``project_vertices``).
(b) **layer making for an N² projection** (default 4096², one channel, one layer; NaN
    outside a disc, as a UV layout leaves): what the Project step does after the projection
    ("making layers"): ``projection_to_layer_tuples`` + ``projection_texture`` +
    ``mesh_to_surface_tuple(texture=...)``, then adding the layers to the viewer
    (``add_layer_tuples``), and a rerun that updates the same layers.

Only functions that exist before and after the GUI speed work are called, so that the same
script times an older tree: ``PYTHONPATH=<old tree>/src python benchmarks/bench_gui.py``.

Run::

    python benchmarks/bench_gui.py [--size 4096] [--steps 20] [--channels 1]

Prints a markdown table.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np
from _machine import machine


def _display():
    """A virtual X display when none is set (napari needs OpenGL; Qt's offscreen has none)."""
    if os.environ.get("DISPLAY"):
        return None
    from pyvirtualdisplay import Display

    d = Display(visible=False, size=(1024, 768), color_depth=24)
    d.start()
    return d


def sheet(n: int = 100, z: float = 32.0, size: float = 120.0):
    """An n × n vertex grid sheet at Z = ``z`` µm with a UV map (u along X, v along Y)."""
    from napari_tissue_cartography import Mesh

    t = np.linspace(0.0, 1.0, n)
    vv, uu = np.meshgrid(t, t, indexing="ij")
    ripple = 3.0 * np.sin(6 * uu) * np.cos(5 * vv)  # not flat: the normals vary
    verts = np.stack([z + ripple, 4 + vv * size, 4 + uu * size], axis=-1).reshape(-1, 3)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, d], 1)])
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    return Mesh(verts, faces, uv=uv, uv_faces=faces.copy(), name="sheet")


def volume():
    from napari_tissue_cartography import Volume

    rng = np.random.default_rng(0)
    z, y, x = np.mgrid[0:64, 0:128, 0:128].astype(np.float32)
    data = (np.sin(z / 3) + np.cos(y / 7) * np.sin(x / 5) + 0.1 * rng.standard_normal(z.shape)).astype(np.float32)
    return Volume(data[None], (1.0, 1.0, 1.0), channel_names=["membrane"])


def _process_until(app, cond, timeout=60.0):
    t0 = time.perf_counter()
    while not cond():
        app.processEvents()
        if time.perf_counter() - t0 > timeout:
            raise TimeoutError("the widget did not deliver in time")


def bench_shading(viewer, app, steps: int) -> dict:
    from napari_tissue_cartography import project_vertices
    from napari_tissue_cartography.viewer._layers import add_layer_tuples, mesh_to_surface_tuple, volume_to_layer_tuples
    from napari_tissue_cartography.viewer._widgets import ShadingWidget

    vol, mesh = volume(), sheet()
    add_layer_tuples(viewer, volume_to_layer_tuples(vol))
    (surf,) = add_layer_tuples(viewer, [mesh_to_surface_tuple(mesh, "sheet")])
    w = ShadingWidget(viewer)
    w.reset_choices()
    w.image.value = viewer.layers["membrane"]
    w.surface.value = surf
    w.shade()
    _process_until(app, lambda: w.worker is None and "sheet shading" in viewer.layers)
    lay = viewer.layers["sheet shading"]

    offsets = [(-1) ** k * (0.5 + 0.5 * (k % 8)) for k in range(steps + 1)]
    times = []
    for off in offsets:
        want = np.asarray(project_vertices(vol, mesh, offsets=(off,)))[0, 0]
        fin = np.isfinite(want)

        def delivered():
            got = np.asarray(lay.vertex_values)
            return (w.worker is None and got.shape == want.shape
                    and np.allclose(got[fin], want[fin], atol=1e-5))

        t0 = time.perf_counter()
        w.offset.value = off
        _process_until(app, delivered)
        times.append(time.perf_counter() - t0)
    times = times[1:]  # the first step may compile or warm caches
    samp = []
    for off in offsets[:10]:
        t0 = time.perf_counter()
        project_vertices(vol, mesh, offsets=(off,))
        samp.append(time.perf_counter() - t0)
    same_layer = viewer.layers["sheet shading"] is lay
    w.close()
    return dict(median=statistics.median(times), max=max(times), sampling=statistics.median(samp),
                n_vertices=mesh.n_vertices, same_layer=same_layer)


def projection(size: int, channels: int):
    from napari_tissue_cartography import Projection

    rng = np.random.default_rng(1)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32) / size
    inside = (yy - 0.5) ** 2 + (xx - 0.5) ** 2 < 0.24
    data = np.empty((channels, 1, size, size), np.float32)
    for c in range(channels):
        data[c, 0] = np.sin(20 * xx + c) * np.cos(13 * yy) + 0.1 * rng.standard_normal((size, size), np.float32)
    data[:, :, ~inside] = np.nan
    pos = np.stack([32 + 3 * np.sin(6 * xx), 4 + 120 * (1 - yy), 4 + 120 * xx]).astype(np.float32)
    nrm = np.zeros((3, size, size), np.float32)
    nrm[0] = 1.0
    pos[:, ~inside] = np.nan
    nrm[:, ~inside] = np.nan
    return Projection(data, pos, nrm, offsets=[0.0], spacing=(1.0, 1.0, 1.0),
                      channel_names=[f"ch{c}" for c in range(channels)])


def bench_layers(viewer, size: int, channels: int) -> dict:
    from napari_tissue_cartography.viewer._api import show_projection_layer
    from napari_tissue_cartography.viewer._layers import (
        add_layer_tuples,
        mesh_to_surface_tuple,
        projection_texture,
        projection_to_layer_tuples,
    )

    mesh = sheet()
    add_layer_tuples(viewer, [mesh_to_surface_tuple(mesh, "sheet")])
    proj = projection(size, channels)

    def make():
        t0 = time.perf_counter()
        tuples = projection_to_layer_tuples(proj, name="projection", z_range=(-0.5, 63.5))
        t1 = time.perf_counter()
        tex = projection_texture(proj, channels=None, layer=0)
        t2 = time.perf_counter()
        tuples.append(mesh_to_surface_tuple(mesh, "sheet", texture=tex, shading="none", metadata={}))
        t3 = time.perf_counter()
        return tuples, dict(tuples=t1 - t0, texture=t2 - t1, surface=t3 - t2)

    out = {}
    for run in ("add", "update"):
        tuples, parts = make()
        t0 = time.perf_counter()
        add_layer_tuples(viewer, tuples)
        show_projection_layer(viewer, tuples)
        t1 = time.perf_counter()
        parts["viewer"] = t1 - t0
        parts["total"] = sum(parts.values())
        out[run] = parts
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=4096)
    ap.add_argument("--channels", type=int, default=1)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--skip-layers", action="store_true")
    ap.add_argument("--skip-shading", action="store_true")
    args = ap.parse_args(argv)

    disp = _display()
    try:
        import napari
        import napari_tissue_cartography as ntc
        from qtpy.QtWidgets import QApplication

        viewer = napari.Viewer(show=False)
        app = QApplication.instance()
        print(f"machine: {machine()}; napari {napari.__version__}; package {os.path.dirname(ntc.__file__)}")
        print()
        print("| measurement | time |")
        print("|---|---|")
        if not args.skip_shading:
            r = bench_shading(viewer, app, args.steps)
            print(f"| live shading, one slider step ({r['n_vertices']} vertices), median of {args.steps} "
                  f"| {1e3 * r['median']:.1f} ms (max {1e3 * r['max']:.1f} ms) |")
            print(f"| sampling alone (project_vertices), median | {1e3 * r['sampling']:.2f} ms |")
            print(f"| same shading layer object after the steps | {r['same_layer']} |")
            viewer.layers.clear()
        if not args.skip_layers:
            r = bench_layers(viewer, args.size, args.channels)
            for run, parts in r.items():
                detail = ", ".join(f"{k} {v:.2f} s" for k, v in parts.items() if k != "total")
                print(f"| layer making {args.size}², {args.channels} channel(s), {run} | "
                      f"{parts['total']:.2f} s ({detail}) |")
        viewer.close()
    finally:
        if disp is not None:
            disp.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
