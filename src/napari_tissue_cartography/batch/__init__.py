"""Movies frame by frame: UV transfer through a time-lapse and batch projection.

From a list of frames (volume files or arrays, plus either one mesh per frame or a
segmentation recipe) to the projected movie ``(T, C, L, H, W)``: the reference UV map is
carried through the frames (:func:`~napari_tissue_cartography.transfer.propagate_uv`), then
each frame's volume is read, projected and written (one tif per frame through
:func:`~napari_tissue_cartography.io.write_projection`), one frame at a time so that memory
stays bounded by one volume plus the output. Progress is reported through a callback and a
job can be cancelled (a ``threading.Event`` or a callable).

The command line (``ntc batch``, ``ntc transfer``) lives in :mod:`.cli`. Modules: ``_inputs``
(frame lists, meshes, volumes, recipes), ``_results``, ``_job`` (the chain and the frames),
``_exec`` (one frame's work, the scheduler, progress), ``_transfer`` (mesh-only transfer).
"""

from __future__ import annotations

from ._inputs import expand_paths
from ._job import batch_project, console_progress, iter_batch_projection
from ._results import BatchResult, FrameResult
from ._transfer import transfer_meshes

__all__ = [
    "expand_paths",
    "FrameResult",
    "BatchResult",
    "iter_batch_projection",
    "batch_project",
    "transfer_meshes",
    "console_progress",
]
