"""What a batch job returns: one FrameResult per frame, the BatchResult of a whole job.

Part of :mod:`napari_tissue_cartography.batch`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..types import Mesh, Projection


# ----------------------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------------------
@dataclass
class FrameResult:
    """One frame of a batch job.

    Attributes
    ----------
    index : int
    projection : Projection or None
        None when the frame failed (see ``qc["reason"]``).
    mesh : Mesh or None
        The transferred mesh of this frame.
    qc : dict
        The frame's QC row (``ok``, ``reason``, distances in µm, ...).
    files : list of Path
        Files written for this frame.
    status : {"done", "failed", "skipped"}
        "skipped": already complete in a resumed movie store.
    n_frames : int
        Frames in the movie (a cancelled job yields fewer).
    """

    index: int
    projection: Projection | None
    mesh: Mesh | None
    qc: dict
    files: list = field(default_factory=list)
    status: str = "done"
    n_frames: int = 0


@dataclass
class BatchResult:
    """A whole batch job.

    Attributes
    ----------
    data : (T, C, L, H, W) float32 array or None
        The projected movie (NaN frames where a frame failed); None with ``stack=False``.
    qc : pandas.DataFrame
        One row per frame.
    meshes : list of Mesh or None
    files : list of Path
        Everything written (projections, meshes, ``qc.csv``, ``qc.svg``).
    cancelled : bool
    offsets : (L,) float
    metadata : dict
        ``seconds``, ``counts`` (frames done / failed / skipped), channel names, spacing, grid.
    store : Path or None
        The movie store (``out=``).
    positions, normals : (T, 3, H, W) float32 or None
        The per-frame geometry with ``stack=True`` (NaN where a frame failed).
    """

    data: Any
    qc: Any
    meshes: list
    files: list
    cancelled: bool = False
    offsets: np.ndarray | None = None
    metadata: dict = field(default_factory=dict)
    store: Path | None = None
    positions: np.ndarray | None = None
    normals: np.ndarray | None = None

    def projection(self, t: int) -> Projection:
        """Frame ``t`` as a :class:`Projection` with its own positions and normals (from the
        store, or from the stacked arrays)."""
        if self.store is not None:
            from ..io.zarr import open_movie

            return open_movie(self.store).projection(t)
        if self.data is None or self.positions is None:
            raise InputError("projection: this result kept no frames (stack=False and no out=)")
        if not np.isfinite(self.positions[t]).any():
            raise InputError(f"projection: frame {t} failed (see qc)")
        return Projection(self.data[t], self.positions[t], self.normals[t], self.offsets,
                          grid=self.metadata.get("grid", "center"), spacing=self.metadata.get("spacing"),
                          channel_names=self.metadata.get("channel_names"), metadata={"frame": int(t)})
