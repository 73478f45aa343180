"""Cells measured on the map with its distortion corrected: pixel counts are not areas.

The nuclei of the synthetic embryo are segmented on its projection 2 µm inside the membrane
(the embryo's own surface with its latitude-longitude UV map, ``ntc.datasets.embryo_mesh``)
and measured with ``ntc.measure_labels``: every nucleus of the sample has the same size on the
tissue, but near the poles the map stretches the surface and the same nucleus covers more
pixels. The true areas (µm²) stay flat across the map; the pixel counts do not.

    python examples/embryo_cells.py [--out DIR]
"""

from __future__ import annotations

import numpy as np
from _example import arguments, save
from scipy.ndimage import center_of_mass
from skimage.filters import gaussian, threshold_otsu
from skimage.measure import label
from skimage.morphology import h_maxima
from skimage.segmentation import clear_border, watershed

import napari_tissue_cartography as ntc


def main(argv=None) -> None:
    args = arguments(__doc__, argv, size=(int, 384, "projection size N (N x N pixels)"))
    vol = ntc.datasets.synthetic_embryo()
    mesh = ntc.datasets.embryo_mesh()
    proj = ntc.project(vol, mesh, args.size, offsets=(-2.0,))
    nuc = np.nan_to_num(proj.data[1, 0], nan=0.0)
    # touching nuclei are split by a watershed from the intensity peaks; cells cut by the
    # map's edge (the date line, the poles) are not whole: dropped
    fg = nuc > threshold_otsu(nuc[proj.mask])
    peaks = label(h_maxima(gaussian(nuc, 1.0), 0.05 * nuc.max()) & fg)
    labels = clear_border(watershed(-nuc, peaks, mask=fg))
    table = ntc.measure_labels(proj, labels)
    table = table[table["area_px"] >= 10]
    cv_px = table["area_px"].std() / table["area_px"].mean()
    cv_um = table["area_um2"].std() / table["area_um2"].mean()
    print(f"{len(table)} nuclei; spread of the sizes (std/mean): pixels {cv_px:.2f}, true areas {cv_um:.2f}")

    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 4.2), layout="constrained")
    ax[0].imshow(nuc, cmap="gray")
    ax[0].imshow(np.ma.masked_equal(labels, 0) % 20, cmap="tab20", alpha=0.55, interpolation="nearest")
    ax[0].set_title(f"{len(table)} nuclei on the map (-2 µm)")
    ax[0].axis("off")
    # v of each nucleus's centre on the map (row 0 is v = 1)
    rows = [c[0] for c in center_of_mass(labels > 0, labels, table["label"])]
    v = 1 - (np.asarray(rows) + 0.5) / labels.shape[0]
    ax[1].scatter(v, table["area_px"], s=8, color="tab:red")
    ax[1].set_xlabel("v of the centroid (0, 1: poles)")
    ax[1].set_ylabel("pixels per nucleus")
    ax[1].set_title(f"pixel counts (spread {cv_px:.2f})")
    ax[2].scatter(v, table["area_um2"], s=8, color="tab:blue")
    ax[2].set_xlabel("v of the centroid (0, 1: poles)")
    ax[2].set_ylabel("true area (µm²)")
    ax[2].set_ylim(0, 1.5 * table["area_um2"].max())
    ax[2].set_title(f"true areas, distortion corrected (spread {cv_um:.2f})")
    save(fig, args, "gallery_embryo_cells.png")


if __name__ == "__main__":
    main()
