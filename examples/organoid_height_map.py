"""An open apical sheet of the neural-tube organoid (btc's example data) by a height map.

Usage::

    python examples/organoid_height_map.py [PATH/TO/Neural_tube_organoid_DAPI_betaCat-small.tif] [--data DIR] [--out DIR]

(default: ``btc/organoid/`` in the reference data, ``--data``). Height map of the beta-catenin
channel (1) along Z: per column the maximum of the local standard deviation (3.4 µm window),
2×2 binning, a smoothness prior, columns with less than 30 % of the typical contrast dropped.
Saves the height field, the sheet over a side view of the volume, and the projection of both
channels onto the sheet: ``organoid_height_map.png`` (docs/tissues.md).
"""

from __future__ import annotations

import numpy as np
from _example import arguments, need, save

import napari_tissue_cartography as ntc


def main(argv=None) -> None:
    args = arguments(__doc__, argv, positional=("path", "the organoid tif"))
    path = need(args.path or args.data / "btc" / "organoid" / "Neural_tube_organoid_DAPI_betaCat-small.tif")
    import matplotlib.pyplot as plt

    vol = ntc.read_volume(path)
    mesh, info = ntc.height_map(vol, channel=1, method="max_std", sigma_um=3.4, bin=2, smoothness=1.0,
                                min_contrast=0.3, return_info=True)
    proj = ntc.project(vol, mesh, 114, offsets=(-6.8, -3.4, 0.0), reduce="max")
    print(f"{mesh.n_vertices} vertices, {mesh.n_faces} faces, kept {info['kept'].mean():.0%} of the columns")

    fig, ax = plt.subplots(1, 3, figsize=(13, 4.2))
    ext = [info["cols_um"][0], info["cols_um"][-1], info["rows_um"][-1], info["rows_um"][0]]
    im = ax[0].imshow(info["height"], extent=ext, cmap="viridis")
    ax[0].set_title("height field (µm along Z)")
    ax[0].set_xlabel("X (µm)")
    ax[0].set_ylabel("Y (µm)")
    fig.colorbar(im, ax=ax[0], shrink=0.8)
    # side view: max over Y of channel 1, with the sheet's vertices near the middle row
    side = np.asarray(vol.data[1]).max(axis=1)
    sz, sx = vol.spacing[0], vol.spacing[2]
    ax[1].imshow(side, cmap="gray", aspect="auto", extent=[0, side.shape[1] * sx, side.shape[0] * sz, 0])
    mid = np.abs(mesh.vertices[:, 1] - 57 * vol.spacing[1]) < 20
    ax[1].plot(mesh.vertices[mid, 2], mesh.vertices[mid, 0], ".", ms=3, color="tab:orange")
    ax[1].set_title("sheet (orange, |Y - centre| < 20 µm) over max-Y view")
    ax[1].set_xlabel("X (µm)")
    ax[1].set_ylabel("Z (µm)")
    rgb = np.zeros((114, 114, 3))
    for c, k in ((0, 2), (1, 1)):
        ch = proj.data[c, 0]
        lo, hi = np.nanpercentile(ch, [1, 99.5])
        rgb[..., k] = np.clip((np.nan_to_num(ch, nan=lo) - lo) / (hi - lo), 0, 1)
    ax[2].imshow(rgb)
    ax[2].set_title("projection onto the sheet (max over 0..-6.8 µm)\nDAPI blue, beta-catenin green")
    ax[2].axis("off")
    fig.tight_layout()
    save(fig, args, "organoid_height_map.png")


if __name__ == "__main__":
    main()
