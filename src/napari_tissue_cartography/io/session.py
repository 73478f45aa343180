"""Session files: the record of a GUI (or scripted) session that can be replayed headless.

A session file is JSON::

    {
      "format": "napari-tissue-cartography session",
      "format_version": 1,
      "software": "napari-tissue-cartography", "version": "...",
      "steps": [
        {"step": "load_volume", "name": "membrane", "path": "embryo.tif", "spacing": null, ...},
                                  # or {"step": "load_sample", "dataset": "synthetic_embryo", "names": [...]}
        {"step": "mesh_volume", "input": "membrane", "name": "membrane surface", "recipe": {...}},
        {"step": "compute_uv", "input": "membrane surface", "method": "sphere", ...},
        {"step": "project", "images": ["membrane"], "surface": "membrane surface", "size": [512, 512], ...}
      ],
      "files": ["..."],           # what the save wrote (informative)
      "mesh": {...}, "projection": {...}   # summaries of what was saved (informative)
    }

Each step names the objects it reads (``input``, ``images``, ``surface``) and the one it makes
(``name``), so that :func:`napari_tissue_cartography.pipeline.replay_session` can redo the
chain without a viewer. The writer is atomic (a half-written session never exists) and refuses
to replace a file unless asked.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError
from ._files import _atomic_write_bytes, _check_input_path, _check_output_path

__all__ = ["SESSION_FORMAT", "SESSION_VERSION", "STEPS", "read_session", "write_session"]

SESSION_FORMAT = "napari-tissue-cartography session"
SESSION_VERSION = 1
#: the steps a session may hold, in pipeline order
STEPS = ("load_sample", "load_volume", "segment", "mesh_volume", "height_map", "refine_to_signal", "compute_uv", "project")


def _check_steps(steps, where: str) -> list[dict]:
    if not isinstance(steps, list):
        raise InputError(f"{where}: 'steps' must be a list, got {type(steps).__name__}")
    out = []
    for k, st in enumerate(steps):
        if not isinstance(st, dict) or not isinstance(st.get("step"), str):
            raise InputError(f"{where}: steps[{k}] must be an object with a 'step' name")
        if st["step"] not in STEPS:
            raise InputError(f"{where}: steps[{k}] is {st['step']!r}; expected one of {STEPS}")
        out.append(dict(st))
    return out


def write_session(session: dict, path, *, overwrite: bool = False) -> Path:
    """Write a session record as JSON, atomically.

    Parameters
    ----------
    session : dict
        At least ``steps`` (a list of step records, see the module docstring); ``format``,
        ``format_version``, ``software`` and ``version`` are filled in.
    path : path-like
    overwrite : bool
        Replace an existing file (otherwise :class:`~napari_tissue_cartography.OutputExistsError`).
    """
    from .._version import __version__

    p = _check_output_path(path, overwrite)
    if not isinstance(session, dict):
        raise InputError(f"session: expected a dict, got {type(session).__name__}")
    rec = {"format": SESSION_FORMAT, "format_version": SESSION_VERSION,
           "software": "napari-tissue-cartography", "version": __version__}
    rec.update({k: v for k, v in session.items() if k not in rec})
    rec["steps"] = _check_steps(rec.get("steps", []), "session")
    try:
        text = json.dumps(rec, indent=2, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise InputError(f"session: not representable as JSON ({e})") from e
    _atomic_write_bytes(p, [text.encode("utf-8")], overwrite)
    return p


def read_session(path) -> dict:
    """Read and check a session file written by :func:`write_session` (or the Save widget).

    Raises
    ------
    InputError
        Not JSON, not a session file, a newer format version, or malformed steps; the message
        names the file and the field.
    """
    p = _check_input_path(path)
    try:
        rec = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(f"{p}: not a session file (not valid JSON: {e})") from None
    if not isinstance(rec, dict) or rec.get("format") != SESSION_FORMAT:
        raise InputError(f"{p}: not a session file (expected 'format': {SESSION_FORMAT!r})")
    ver = rec.get("format_version")
    if not isinstance(ver, int) or ver < 1:
        raise InputError(f"{p}: 'format_version' must be a positive integer, got {ver!r}")
    if ver > SESSION_VERSION:
        raise InputError(f"{p}: session format {ver} is newer than this version understands ({SESSION_VERSION}); "
                         "update napari-tissue-cartography")
    rec["steps"] = _check_steps(rec.get("steps", []), str(p))
    return rec
