"""Flow maps on btc's midgut meshes (real geometry, no volumes): docs/images/flow_midgut.png.

The midgut example of blender-tissue-cartography has one surface per time point
(``meshes/mesh_XX.obj``) and a UV map for the first (``initial_uv.obj``), but no volumes.
Without an image there is no tissue texture to follow, so a texture is painted in UV (the
same image every frame): the measured velocity is then the motion the UV transfer implies,
``(P₁(r) − P₀(r)) / dt``. Its normal part and the area rate are the surface's own; its
tangential part is how the transfer (shrinkwrap) slides, not the tissue's flow.

    python examples/midgut_flow.py [DATA_DIR] [--size 512] [--frames 3] [--data DIR] [--out DIR]

``DATA_DIR`` (default: ``btc/midgut`` in the reference data, ``--data``) holds
``initial_uv.obj`` and ``meshes/``. Writes ``flow_midgut.png`` (docs/flow.md).
"""

from __future__ import annotations

import numpy as np
from _example import arguments, need, save

import napari_tissue_cartography as ntc
from napari_tissue_cartography.types import Projection


def painted(mesh, size):
    """A projection of ``mesh`` whose image is a texture painted in UV."""
    pos, nrm = ntc.uv_to_3d(mesh, size)
    h, w = pos.shape[1:]
    rr, cc = np.mgrid[0:h, 0:w] / max(h, w)
    img = np.cos(60 * rr + 3 * np.sin(40 * cc)) + np.cos(55 * cc + 2 * np.sin(35 * rr))
    img = np.where(np.isfinite(pos[0]), img, np.nan)
    return Projection(data=img[None, None], positions=pos, normals=nrm, offsets=[0.0])


def main(argv=None):
    args = arguments(__doc__, argv, positional=("midgut", "btc's midgut folder (default: DATA/btc/midgut)"),
                     size=(int, 512, "projection size N"), frames=(int, 3, "number of frames"))
    folder = need(args.midgut or args.data / "btc" / "midgut")
    need(folder / "initial_uv.obj")
    ref = ntc.read_obj(folder / "initial_uv.obj")
    targets = sorted((folder / "meshes").glob("mesh_*.obj"))[: args.frames]
    meshes = [ref] + [ntc.transfer_uv(ref, ntc.read_obj(p)) for p in targets[1:]]
    frames = [painted(m, args.size) for m in meshes]
    table, maps = ntc.flow_movie(frames, meshes=meshes, method="ilk")
    print(table.to_string())

    import matplotlib.pyplot as plt

    p0 = frames[0]
    v = maps["velocity"][0].astype(float)
    fig, axs = plt.subplots(2, 2, figsize=(11, 9), constrained_layout=True)
    panels = [("normal_velocity", "normal velocity (µm/frame)"), ("area_rate", "area rate (1/frame)"),
              ("divergence", "div v_t (1/frame)"), ("curl", "curl v (1/frame)")]
    for ax, (nm, title) in zip(axs.ravel(), panels):
        a = maps[nm][0]
        lim = np.nanpercentile(np.abs(a), 98) or 1.0
        im = ax.imshow(a, cmap="RdBu_r", vmin=-lim, vmax=lim)
        ax.set_title(title)
        ax.set_xticks([])
        ax.set_yticks([])
        fig.colorbar(im, ax=ax, shrink=0.8)
    # the tangential velocity drawn in pixels: d = g⁻¹ Jᵀ v_t
    jac = ntc.pixel_jacobian(p0, mesh=meshes[0])
    g = np.einsum("akhw,bkhw->abhw", jac, jac)
    jv = np.einsum("akhw,khw->ahw", jac, v)
    det = g[0, 0] * g[1, 1] - g[0, 1] ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        d_row = (g[1, 1] * jv[0] - g[0, 1] * jv[1]) / det
        d_col = (g[0, 0] * jv[1] - g[0, 1] * jv[0]) / det
    s = max(args.size // 32, 1)
    rr, cc = np.mgrid[0 : args.size : s, 0 : args.size : s]
    ax = axs[0, 0]
    ax.quiver(cc, rr, d_col[::s, ::s], -d_row[::s, ::s], color="k", angles="xy", scale_units="xy", scale=0.2, width=0.002)
    fig.suptitle("btc midgut, frame 1 → 2 (texture painted in UV: the UV transfer's motion)")
    save(fig, args, "flow_midgut.png", dpi=80)


if __name__ == "__main__":
    main()
