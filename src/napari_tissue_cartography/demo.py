"""The whole pipeline on the built-in synthetic embryo, headless (``ntc demo``).

volume → segmentation → marching cubes → smoothing / remeshing → UV map → multilayer
projection → distortion and corrected cell measurements, all written to one folder.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

__all__ = ["run_demo"]


def run_demo(out_dir="ntc_demo_output", size=512, overwrite: bool = True, verbose: bool = True) -> dict:
    """Run the pipeline on :func:`~napari_tissue_cartography.datasets.synthetic_embryo`.

    Parameters
    ----------
    out_dir : path
        Folder for the outputs (created).
    size : int or (H, W)
        Projection size.
    overwrite : bool
        Replace the outputs of an earlier run.

    Returns
    -------
    dict
        ``volume``, ``mask``, ``mesh``, ``projection``, ``table`` (per-cell measurements),
        ``summary`` (numbers, also written to ``summary.json``) and ``files``.
    """
    from . import datasets, io, measure, uv
    from .pipeline import MeshRecipe, mesh_from_volume, segment_volume
    from .mesh import surface_area
    from ._project import project

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    timings = {}

    def step(name):
        timings[name] = round(time.perf_counter() - t0 - sum(timings.values()), 3)
        if verbose:
            print(f"  {name:<28s} {timings[name]:7.2f} s")

    if verbose:
        print(f"napari-tissue-cartography demo -> {out.resolve()}")
    vol = datasets.synthetic_embryo()
    step("synthetic embryo volume")

    # The membrane sheet is a thin shell: threshold it, fill its inside, keep the embryo; then
    # the recipe's marching cubes, Taubin smoothing and remeshing (the napari widget's recipe).
    recipe = MeshRecipe(channel="membrane", threshold="otsu", sigma=2.0, fill_holes=True, largest_component=True,
                        smooth_iterations=10, target_edge_length=3.0)
    mask = segment_volume(vol, recipe)
    step("segmentation")
    mesh = mesh_from_volume(vol, recipe, mask=mask)
    # The mask's surface is the outer face of the ~7 µm thick sheet: move it onto the sheet's
    # middle, 3.5 µm inward along the normals, so that offset 0 is the membrane layer.
    mesh = mesh.copy(vertices=mesh.vertices - 3.5 * mesh.normals)
    step("marching cubes + remeshing")

    mesh = uv.uv_spherical(mesh)  # polar axis: the long axis, through its extreme vertices
    step("UV map (spherical)")
    quality = uv.uv_quality(mesh)

    # onion layers around the membrane; the nuclei lie ~2 µm inside it
    offsets = (-4.0, -2.0, 0.0, 2.0, 4.0)
    proj = project(vol, mesh, size, offsets=offsets)
    step("projection")

    files = {}
    files["mesh"] = str(out / "embryo_mesh_uv.obj")
    io.write_obj(mesh, files["mesh"], overwrite=overwrite)
    files["projection"] = io.write_projection(proj, out / "embryo_projection.tif", overwrite=overwrite)
    step("writing mesh + projection")

    # Cells: nuclei sit ~2 µm inside the surface: segment them on the projected layer and
    # measure with the map's distortion corrected.
    from skimage.filters import threshold_otsu
    from skimage.measure import label

    li = offsets.index(-2.0)
    nuc = np.nan_to_num(proj.data[1, li], nan=0.0)
    labels = label(nuc > threshold_otsu(nuc[proj.mask]))
    table = measure.measure_labels(proj, labels)
    files["table"] = str(out / "nuclei_measurements.csv")
    io.write_table(table, files["table"], overwrite=overwrite)
    af = measure.area_factor(proj)
    step("cell measurements")

    summary = {
        "volume_shape_czyx": list(vol.shape),
        "spacing_um_zyx": vol.spacing.tolist(),
        "mesh_vertices": mesh.n_vertices,
        "mesh_faces": mesh.n_faces,
        "mesh_area_um2": round(surface_area(mesh), 1),
        "projection_area_um2": round(float(np.nansum(af)), 1),
        "uv_flipped_triangles": int(quality.get("n_flipped", 0)),
        "projection_shape_clhw": list(proj.data.shape),
        "projection_inside_fraction": round(float(proj.mask.mean()), 4),
        "n_nuclei": int(len(table["label"])),
        "seconds": timings,
    }
    files["summary"] = str(out / "summary.json")
    Path(files["summary"]).write_text(json.dumps(summary, indent=2))
    if verbose:
        for k, v in summary.items():
            if k != "seconds":
                print(f"  {k:<28s} {v}")
        print(f"outputs: {', '.join(Path(f).name for f in _flat(files.values()))}")
    return dict(volume=vol, mask=mask, mesh=mesh, projection=proj, table=table, labels=labels,
                summary=summary, files=files)


def _flat(items):
    for it in items:
        if isinstance(it, dict):
            yield from _flat(it.values())
        else:
            yield it
