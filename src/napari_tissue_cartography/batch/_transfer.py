"""Mesh-only transfer: a reference UV mesh onto a list of target meshes, with QC and files.

Part of :mod:`napari_tissue_cartography.batch`.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path


from ..io import write_table
from ..errors import EXPECTED_ERRORS, InputError
from ..transfer import METHODS, plot_qc, propagate_uv, qc_table
from ..transfer.propagate import _cancelled
from ..types import Mesh
from ._inputs import _check_out_dir, _frame_list, _load_mesh


def transfer_meshes(
    reference,
    targets,
    *,
    key_frame: int = 0,
    mode: str = "chain",
    method: str = "shrinkwrap",
    out_dir=None,
    overwrite: bool = False,
    qc_thresholds: dict | None = None,
    progress=None,
    cancel=None,
    **options,
):
    """Transfer a reference UV mesh onto a list of target meshes; optionally write OBJs + QC.

    Parameters
    ----------
    reference : Mesh or path
    targets : glob str, folder, or list of paths / Mesh
    key_frame : int
        ``mode="chain"``: the target the reference lies on; the map is carried k → k±1 → ….
    mode : {"chain", "direct"}
        ``"direct"`` transfers the reference onto every target independently (for targets
        that are all close to the reference).
    method, qc_thresholds, progress, cancel, **options
        See :func:`~napari_tissue_cartography.transfer.propagate_uv`.
    out_dir : path, optional
        Writes ``<target stem>_uv.obj`` per target, ``qc.csv`` and ``qc.svg``.

    Returns
    -------
    meshes : list of Mesh or None
    table : pandas.DataFrame
    files : list of Path
    """
    from ..transfer import transfer_qc, transfer_with_report

    if mode not in ("chain", "direct"):
        raise InputError(f"mode: expected 'chain' or 'direct', got {mode!r}")
    if method not in METHODS:
        raise InputError(f"method: expected one of {METHODS}, got {method!r}")
    out = _check_out_dir(out_dir)
    ref = _load_mesh(reference, "reference")
    if not ref.has_uv:
        raise InputError("reference: the mesh has no (complete) UV map to transfer")
    items = _frame_list(targets, "targets", Mesh)
    if items is None:
        raise InputError("targets: required (one mesh per frame)")
    tg = [_load_mesh(it, f"targets[{i}]") for i, it in enumerate(items)]
    names = [
        Path(it).stem if isinstance(it, (str, Path)) else (it.name or f"frame_{i:04d}") for i, it in enumerate(items)
    ]
    if len(set(names)) < len(names):  # same file names in different folders: keep them apart
        names = [f"{i:04d}_{nm}" for i, nm in enumerate(names)]
    if out is not None:
        if not overwrite:
            for p in [out / f"{nm}_uv.obj" for nm in names] + [out / "qc.csv", out / "qc.svg"]:
                if p.exists():
                    raise InputError(f"out_dir: {p} exists; pass overwrite=True")
        out.mkdir(parents=True, exist_ok=True)
    if mode == "chain":
        meshes, table = propagate_uv(
            ref, key_frame, tg, method, qc_thresholds=qc_thresholds, progress=progress, cancel=cancel, **options
        )
    elif mode == "direct":
        meshes, rows = [], []
        for i, t in enumerate(tg):
            if _cancelled(cancel):
                meshes.append(None)
                rows.append({"frame": i, "ok": False, "reason": "cancelled", "method": method})
                continue
            t0 = time.perf_counter()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    m, rep = transfer_with_report(ref, t, method=method, **options)
                row = transfer_qc(m, t, ref, thresholds=qc_thresholds)
                row.update(frame=i, source_frame=-1, method=method, rigid_scale=rep["rigid_scale"],
                           rigid_mean_distance=rep["rigid_mean_distance"],
                           inverted_repaired=rep["inverted_found"] - rep["inverted_remaining"])
            except EXPECTED_ERRORS as e:  # bad input, a file problem, a failed solver: this frame fails
                m = None
                row = {"frame": i, "ok": False, "reason": f"{type(e).__name__}: {e}", "method": method}
            row["seconds"] = time.perf_counter() - t0
            meshes.append(m)
            rows.append(row)
            if progress is not None:
                progress(i + 1, len(tg), row)
        table = qc_table(rows)
    else:
        raise InputError(f"mode: expected 'chain' or 'direct', got {mode!r}")
    table.insert(1, "name", [names[int(f)] for f in table["frame"]])
    files: list[Path] = []
    if out is not None:
        from ..io import write_obj

        for nm, m in zip(names, meshes):
            if m is not None:
                files.append(Path(write_obj(m, out / f"{nm}_uv.obj", overwrite=overwrite)))
        files.append(write_table(table, out / "qc.csv", overwrite=overwrite))
        files.append(plot_qc(table, out / "qc.svg", overwrite=overwrite))
    return meshes, table, files
