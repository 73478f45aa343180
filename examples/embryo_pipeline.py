"""The whole pipeline on the synthetic embryo: mesh, UV map, projection, true pixel areas.

The built-in sample (``ntc.datasets.synthetic_embryo``: a cell sheet on an ellipsoid, membrane
and nuclei channels, (56, 128, 72) voxels of (2, 1.5, 1.5) µm) is segmented and meshed with
one recipe, given a spherical UV map and projected in three layers around the membrane. The
figure shows the membrane layer, the nuclei 2 µm inside it and the true area of each pixel:
their sum is the surface's area.

    python examples/embryo_pipeline.py [--out DIR]
"""

from __future__ import annotations

import numpy as np
from _example import arguments, save

import napari_tissue_cartography as ntc


def main(argv=None) -> None:
    args = arguments(__doc__, argv, size=(int, 256, "projection size N (N x N pixels)"))
    vol = ntc.datasets.synthetic_embryo()
    recipe = ntc.MeshRecipe(channel="membrane", threshold="otsu", sigma=2.0, fill_holes=True,
                            largest_component=True, smooth_iterations=10, target_edge_length=3.0)
    mesh = ntc.mesh_from_volume(vol, recipe)
    # the mask's surface is the outer face of the ~7 µm sheet: onto its middle (as ntc demo does)
    mesh = mesh.copy(vertices=mesh.vertices - 3.5 * mesh.normals)
    mesh = ntc.uv_spherical(mesh)
    proj = ntc.project(vol, mesh, args.size, offsets=(-2.0, 0.0, 2.0))
    area = ntc.area_factor(proj)
    mesh_area, map_area = ntc.surface_area(mesh), float(np.nansum(area))
    print(f"mesh: {mesh.n_vertices} vertices, {mesh_area:.0f} µm²; projection {proj.data.shape} (C, L, H, W); "
          f"pixel areas sum to {map_area:.0f} µm² ({map_area / mesh_area - 1:+.2%})")

    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 4.2), layout="constrained")
    panels = ((proj.data[0, 1], "membrane, offset 0 µm", "magma"),
              (proj.data[1, 0], "nuclei, offset -2 µm (inside)", "viridis"),
              (area, "true area per pixel (µm²)", "cividis"))
    for a, (img, title, cmap) in zip(ax, panels):
        im = a.imshow(img, cmap=cmap, extent=(0, 1, 0, 1))
        a.set_title(title)
        a.set_xlabel("u")
        a.set_ylabel("v")
        fig.colorbar(im, ax=a, shrink=0.75)
    fig.suptitle(f"synthetic embryo: spherical UV map, {args.size}² projection; "
                 f"Σ pixel areas = {map_area:.0f} µm², mesh area {mesh_area:.0f} µm²")
    save(fig, args, "gallery_embryo_pipeline.png")


if __name__ == "__main__":
    main()
