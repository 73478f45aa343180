"""The btc Drosophila embryo: a five-layer projection, checked against btc's own bake.

blender-tissue-cartography's Drosophila example ships a mesh with a UV map made in Blender
(``Drosophila_CAAX-mCherry_mesh_uv.obj``, µm), btc's 512² positions map of it
(``..._3d_coordinates.tif``) and a downsampled volume (``...-tiny.tif``, (48, 128, 47) voxels
of the (190, 509, 188)-voxel, 1.05 µm original, so 4.2 × 4.2 × 4.2 µm roughly). With
``grid="btc"`` the positions map is btc's own (the script prints the largest distance between
our positions and btc's, and whether the NaN masks agree): the figure shows the projection at
offset 0, the maximum over the five layers (-2 … 2 µm) and the true area of each pixel, the
distortion of the Blender map that measurements correct.

    python examples/drosophila_projection.py [--data DIR] [--out DIR]
"""

from __future__ import annotations

import numpy as np
import tifffile
from _example import arguments, need, save

import napari_tissue_cartography as ntc

FULL = (190, 509, 188)  # voxels of the original volume, 1.05 µm each


def main(argv=None) -> None:
    args = arguments(__doc__, argv)
    d = need(args.data / "btc" / "drosophila")
    tiny = need(d / "Drosophila_CAAX-mCherry-tiny.tif")
    mesh = ntc.read_obj(need(d / "Drosophila_CAAX-mCherry_mesh_uv.obj"))
    ref = tifffile.imread(need(d / "Drosophila_CAAX-mCherry_3d_coordinates.tif"))
    data = tifffile.imread(tiny).astype(np.float32)
    spacing = 1.05 * np.array(FULL) / np.array(data.shape)
    vol = ntc.Volume(data, spacing=spacing)
    n = ref.shape[-1]
    proj = ntc.project(vol, mesh, n, offsets=(-2.0, -1.0, 0.0, 1.0, 2.0), grid="btc")
    dist = np.linalg.norm(proj.positions.astype(np.float64) - ref, axis=0)
    same_mask = np.array_equal(np.isnan(proj.positions[0]), np.isnan(ref[0]))
    print(f"projection {proj.data.shape} (C, L, H, W), spacing {np.round(spacing, 3)} µm; "
          f"NaN masks identical: {same_mask}; positions vs btc: max {np.nanmax(dist):.2e} µm")

    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 4.4), layout="constrained")
    ax[0].imshow(proj.data[0, 2], cmap="gray")
    ax[0].set_title("CAAX-mCherry, offset 0 µm")
    ax[1].imshow(np.fmax.reduce(proj.data[0], axis=0), cmap="gray")  # NaN outside the layout
    ax[1].set_title("maximum over offsets -2 … 2 µm")
    im = ax[2].imshow(ntc.area_factor(proj), cmap="cividis")
    ax[2].set_title("true area per pixel (µm²)")
    fig.colorbar(im, ax=ax[2], shrink=0.75)
    for a in ax:
        a.axis("off")
    fig.suptitle(f"btc's Drosophila embryo, {n}² grid=\"btc\": positions within {np.nanmax(dist):.1e} µm of btc's, "
                 f"NaN masks {'identical' if same_mask else 'different'}")
    save(fig, args, "gallery_drosophila_projection.png")


if __name__ == "__main__":
    main()
