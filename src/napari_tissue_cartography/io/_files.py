"""File helpers shared by every reader and writer: path checks and atomic, no-clobber writes.

Writers never replace an existing file unless asked (``overwrite=True``) and never leave a
half-written file behind: data go to a temporary file beside the target, which is then moved
into place in one step (a hard link without ``overwrite``, so that a file created meanwhile is
not replaced either).
"""

from __future__ import annotations

import io
import os
import secrets
from pathlib import Path

import numpy as np

from ..errors import InputError, InputFileNotFoundError, OutputExistsError

__all__ = ["write_table"]


def _check_input_path(path) -> Path:
    """``path`` as a Path that names an existing regular file, else a clear error."""
    try:
        p = Path(os.fspath(path))
    except TypeError:
        raise InputError(f"path: expected a file path (str or os.PathLike), got {type(path).__name__}") from None
    if not p.exists():
        raise InputFileNotFoundError(f"{p}: no such file", p)
    if p.is_dir():
        raise InputError(f"{p}: is a directory, expected a file")
    eff = os.access in os.supports_effective_ids
    if not os.access(p, os.R_OK, effective_ids=eff):
        raise InputError(f"{p}: permission denied: the file is not readable by this user")
    return p


def _check_output_path(path, overwrite: bool) -> Path:
    try:
        p = Path(os.fspath(path))
    except TypeError:
        raise InputError(f"path: expected a file path (str or os.PathLike), got {type(path).__name__}") from None
    if "\0" in str(p):  # the OS refuses it (ValueError: embedded null byte) only at the write
        raise InputError(f"path: {str(p)!r} contains a NUL character; expected a file name")
    if p.is_dir():
        raise InputError(f"{p}: is a directory, expected a file name to write")
    if not p.parent.is_dir():
        raise InputError(f"{p}: the folder {p.parent} does not exist")
    eff = os.access in os.supports_effective_ids
    if not os.access(p.parent, os.W_OK | os.X_OK, effective_ids=eff):
        raise InputError(f"{p}: permission denied: the folder {p.parent} is not writable by this user")
    if p.exists() and not overwrite:
        raise OutputExistsError(f"{p}: file exists; pass overwrite=True to replace it", p)
    return p


def _atomic_write_bytes(path: Path, chunks, overwrite: bool) -> None:
    """Write ``chunks`` (iterable of bytes) to a temporary file beside ``path``, then move it
    into place with one atomic rename, so that readers never see a half-written file."""
    tmp = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    # os.open with mode 0o666 honours the umask (tempfile would make the file 0600).
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as fh:
            for c in chunks:
                fh.write(c)
            fh.flush()
            os.fsync(fh.fileno())
        _move_into_place(tmp, path, overwrite)
    finally:
        if tmp.exists():
            tmp.unlink()


def _move_into_place(tmp: Path, path: Path, overwrite: bool) -> None:
    """Move a finished temporary file onto ``path`` in one atomic step (the caller removes
    ``tmp`` if it is still there). Without ``overwrite`` an existing ``path`` is never
    replaced, even one that appeared after the caller's own check."""
    if overwrite:
        os.replace(tmp, path)
        return
    # link() fails if the target appeared meanwhile: no silent overwrite even in a race.
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise OutputExistsError(f"{path}: file exists; pass overwrite=True to replace it", path) from None
    except OSError:
        # File systems without hard links: fall back to check-then-rename.
        if path.exists():
            raise OutputExistsError(f"{path}: file exists; pass overwrite=True to replace it", path) from None
        os.replace(tmp, path)




def write_table(table, path, overwrite: bool = False) -> Path:
    """Write a table (pandas DataFrame or dict of equal-length columns) as CSV, atomically.

    Parameters
    ----------
    table : pandas.DataFrame or dict
    path : path-like
        ``.csv`` file to write.
    overwrite : bool
        Replace an existing file (otherwise :class:`OutputExistsError`).

    Returns
    -------
    Path

    Raises
    ------
    InputError
        ``table`` is not a DataFrame or a dict of columns, its columns differ in length, the
        folder does not exist. Nothing is written.
    OutputExistsError
        ``path`` exists and ``overwrite`` is False.
    """
    import pandas as pd

    if isinstance(table, pd.DataFrame):
        df = table
    else:
        if not isinstance(table, dict):
            raise InputError(
                f"table: expected a pandas DataFrame or a dict of equal-length columns, got {type(table).__name__}"
            )
        lengths = {}
        for k, col in table.items():
            if np.ndim(col) > 1:
                raise InputError(f"table: column {k!r} is not one-dimensional (shape {np.shape(col)})")
            lengths[k] = int(np.size(col)) if np.ndim(col) == 1 else None
        sized = {k: n for k, n in lengths.items() if n is not None}
        if len(set(sized.values())) > 1:
            raise InputError(f"table: columns of different lengths {sized}; expected equal-length columns")
        try:
            # scalars broadcast against the columns (pandas' rule); only scalars: one row
            df = pd.DataFrame(table) if sized or not lengths else pd.DataFrame(table, index=[0])
        except (ValueError, TypeError) as e:
            raise InputError(f"table: not a table ({e})") from None
    p = _check_output_path(path, overwrite)
    buf = io.StringIO()
    df.to_csv(buf, index=False)
    _atomic_write_bytes(p, [buf.getvalue().encode("utf-8")], overwrite)
    return p
