"""The UV grid conventions, once: where pixel (i, j) of an (H, W) image lies in UV.

``"center"`` (the default): pixel centres, ``u = (j + 0.5) / W``, ``v = 1 - (i + 0.5) / H``.
``"btc"``: blender_tissue_cartography's grid, both ends included, ``u = j / (W - 1)``,
``v = 1 - i / (H - 1)``. Row 0 is at the top (``v`` near 1) in both; see docs/conventions.md.
This module imports only numpy, so that every stage (and the kernels) can use it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # numpy is imported where it is used
    import numpy as np

__all__ = ["GRIDS", "INSIDE_TOL", "OVERLAP_TOL", "grid_affine", "mask_to_runs", "runs_to_mask"]

GRIDS = ("center", "btc")

# A pixel whose barycentrics are all >= -INSIDE_TOL counts as inside the triangle: a small
# tolerance so that pixels exactly on an edge shared by two triangles are never dropped by
# rounding on both sides.
INSIDE_TOL = 1e-10
# Two triangles overlap at a pixel when it lies inside both by more than this margin
# (barycentrics > OVERLAP_TOL), which excludes pixels on shared edges and vertices.
OVERLAP_TOL = 1e-6


def grid_affine(h: int, w: int, grid: str) -> tuple[float, float, float, float]:
    """(au, bu, av, bv) of the UV grid: ``u = au*j + bu``, ``v = av*i + bv``.

    ``"center"``: pixel centres, u = (j + 0.5)/W, v = 1 - (i + 0.5)/H.
    ``"btc"``: both ends included, u = j/(W-1), v = 1 - i/(H-1) (a single row/column sits at 0 / 1).
    """
    if grid == "center":
        return 1.0 / w, 0.5 / w, -1.0 / h, 1.0 - 0.5 / h
    au = 1.0 / (w - 1) if w > 1 else 0.0
    av = -1.0 / (h - 1) if h > 1 else 0.0
    return au, 0.0, av, 1.0


def mask_to_runs(mask) -> list[int]:
    """A (H, W) bool mask as run-length pairs ``[start, length, start, length, ...]`` of its
    True pixels in the flattened (row-major) image: compact for the thin bands it records
    (a projection's metadata, JSON in its sidecar)."""
    import numpy as np

    m = np.asarray(mask, dtype=bool).ravel()
    d = np.diff(np.concatenate([[0], m.view(np.int8), [0]]))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)
    return np.column_stack([starts, ends - starts]).ravel().astype(int).tolist()


def runs_to_mask(runs, shape) -> np.ndarray:
    """The (H, W) bool mask of :func:`mask_to_runs`; None when ``runs`` is not a valid record
    for ``shape`` (an older or edited file)."""
    import numpy as np

    h, w = int(shape[0]), int(shape[1])
    try:
        r = np.asarray(runs, dtype=np.int64).reshape(-1, 2)
    except (TypeError, ValueError):
        return None
    out = np.zeros(h * w, dtype=bool)
    if len(r) and (r.min() < 0 or (r[:, 0] + r[:, 1]).max() > h * w):
        return None
    for a, n in r:
        out[a : a + n] = True
    return out.reshape(h, w)
