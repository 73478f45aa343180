"""Make docs/images/classifier_organoid.png: btc's organoid segmented from a few scribbles.

Panels: beta-catenin slice 15 with the scribbles (magenta background, green tissue), the
tissue probability on that slice, and the surface made from the prediction (marching cubes at
0.5 after a 2 µm Gaussian, largest component) with its genus. Run from the repository root
with the reference data beside it::

    python scripts/classifier_figure.py [path/to/btc/data]
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
import napari_tissue_cartography as ntc  # noqa: E402
from test_classifier_real import ORGANOID, organoid_scribbles  # noqa: E402

data = Path(sys.argv[1]) if len(sys.argv) > 1 else REPO.parent / "shared" / "data" / "btc"
v = ntc.read_volume(data / ORGANOID)
scr = organoid_scribbles(v)
clf = ntc.train_pixel_classifier(v, scr, n_estimators=50)
p = ntc.predict_probabilities(clf, v)
mesh = ntc.marching_cubes(p[1], 0.5, spacing=v.spacing, smooth_sigma=2.0, largest_component=True)
q = ntc.mesh_quality(mesh)
z = 15
ext = [0, v.shape[3] * v.spacing[2], v.shape[2] * v.spacing[1], 0]
fig = plt.figure(figsize=(13, 4.4))
ax = fig.add_subplot(1, 3, 1)
ax.imshow(v.data[1, z], cmap="gray", extent=ext, vmax=np.percentile(v.data[1], 99.5))
for k, col in ((1, "magenta"), (2, "lime")):
    yy, xx = np.nonzero(scr[z] == k)
    ax.scatter(xx * v.spacing[2], yy * v.spacing[1], s=2, c=col, label={1: "background", 2: "tissue"}[k])
ax.set_title(f"beta-catenin, slice {z}, scribbles\n({int((scr > 0).sum())} voxels in 3 slices, {100 * np.mean(scr > 0):.2f} %)")
ax.legend(loc="lower right", fontsize=8, markerscale=4)
ax.set_xlabel("x (µm)")
ax.set_ylabel("y (µm)")
ax = fig.add_subplot(1, 3, 2)
im = ax.imshow(p[1, z], cmap="viridis", vmin=0, vmax=1, extent=ext)
ax.contour(np.linspace(0, ext[1], v.shape[3]), np.linspace(0, ext[2], v.shape[2]), p[1, z], [0.5], colors="w", linewidths=1)
fig.colorbar(im, ax=ax, fraction=0.046)
ax.set_title("tissue probability (level 0.5 in white)")
ax.set_xlabel("x (µm)")
ax = fig.add_subplot(1, 3, 3, projection="3d")
small = ntc.decimate(mesh, 6000) if mesh.n_faces > 6000 else mesh
vv = small.vertices
ax.plot_trisurf(vv[:, 2], vv[:, 1], vv[:, 0], triangles=small.faces, color="tab:orange", linewidth=0, shade=True)
ax.set_box_aspect(np.ptp(vv[:, ::-1], axis=0))
ax.view_init(elev=35, azim=-60)
ax.set_title(f"surface: {q['n_components']} component, genus {q['genus']}, closed {q['closed']}")
ax.set_axis_off()
fig.tight_layout()
out = REPO / "docs" / "images" / "classifier_organoid.png"
fig.savefig(out, dpi=80)
print(out, q["genus"], q["n_components"])
