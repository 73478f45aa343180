"""Curvature of the embryo's surface on the map, against the ellipsoid's exact curvature.

``ntc.curvature`` gives per-vertex mean and Gaussian curvature (1/µm, positive on a convex
surface with outward normals); ``ntc.vertex_field_to_uv`` paints them on the UV grid. The
synthetic embryo's surface (``ntc.datasets.embryo_mesh``) is an ellipsoid with semi-axes
(a, b, c) = ``datasets.EMBRYO_SEMI_AXES`` µm, whose Gaussian curvature at a point (z, y, x)
from its centre is ``1 / (a² b² c² (z²/a⁴ + y²/b⁴ + x²/c⁴)²)``; the integral of K over any
closed surface of genus 0 is 4π (Gauss-Bonnet). The curvatures are fitted per vertex (not a
discrete angle deficit), so the integral is 4π only up to the fit's error (a few %).

    python examples/embryo_curvature.py [--out DIR]
"""

from __future__ import annotations

import numpy as np
from _example import arguments, save

import napari_tissue_cartography as ntc
from napari_tissue_cartography.datasets import EMBRYO_CENTER, EMBRYO_SEMI_AXES


def main(argv=None) -> None:
    args = arguments(__doc__, argv, size=(int, 256, "UV image size N (N x N pixels)"))
    mesh = ntc.datasets.embryo_mesh()
    curv = ntc.curvature(mesh)
    a, b, c = EMBRYO_SEMI_AXES
    z, y, x = (mesh.vertices - np.asarray(EMBRYO_CENTER)).T
    exact = 1.0 / (a * a * b * b * c * c * (z**2 / a**4 + y**2 / b**4 + x**2 / c**4) ** 2)
    # Gauss-Bonnet with the barycentric vertex areas (a third of each adjacent face)
    vertex_area = np.bincount(mesh.faces.ravel(), np.repeat(ntc.face_areas(mesh.vertices, mesh.faces) / 3, 3), mesh.n_vertices)
    total = float(np.sum(curv["gaussian"] * vertex_area))
    rel = np.median(np.abs(curv["gaussian"] / exact - 1))
    print(f"∫K dA = {total:.4f} (4π = {4 * np.pi:.4f}); median |K / K_exact - 1| = {rel:.3f}; "
          f"mean curvature {curv['mean'].min():.4f} to {curv['mean'].max():.4f} 1/µm")

    maps = ntc.vertex_field_to_uv(mesh, np.stack([curv["mean"], curv["gaussian"], exact], 1), args.size)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 4.2), layout="constrained")
    lo, hi = np.nanpercentile(maps[2], [0.5, 99.5])
    titles = ("mean curvature H (1/µm)", "Gaussian curvature K (1/µm²)", "exact K of the ellipsoid (1/µm²)")
    for k, (a_, title) in enumerate(zip(ax, titles)):
        im = a_.imshow(maps[k], cmap="coolwarm" if k == 0 else "viridis", extent=(0, 1, 0, 1),
                       **({} if k == 0 else {"vmin": lo, "vmax": hi}))
        a_.set_title(title)
        a_.set_xlabel("u")
        a_.set_ylabel("v")
        fig.colorbar(im, ax=a_, shrink=0.75)
    fig.suptitle(f"synthetic embryo: ∫K dA = {total:.3f} (4π = {4 * np.pi:.3f}, {total / (4 * np.pi) - 1:+.1%}), "
                 f"median |K/K_exact - 1| = {rel:.1%}")
    save(fig, args, "gallery_embryo_curvature.png")


if __name__ == "__main__":
    main()
