"""Wavefront OBJ meshes: a vectorised reader and a lossless, atomic writer.

:func:`read_obj` parses the whole file with numpy (no Python loop over vertices or faces):
``v``, ``vt``, ``vn`` and faces in every index form (``v``, ``v/vt``, ``v//vn``,
``v/vt/vn``, mixed within a file), negative (relative) indices and polygons, which are
fan-triangulated with the original polygon of each triangle kept in ``Mesh.face_polygon``.
``o`` / ``g`` blocks become ``Mesh.objects``; ``s``, ``usemtl``, ``mtllib``, ``l``, ``p``,
``vp``, the free-form geometry statements and comments are tolerated and ignored.

:func:`write_obj` writes positions, UVs and normals with ``repr`` precision (the shortest
decimal that reads back to the same float64), restores the original polygons and objects,
refuses to overwrite an existing file unless asked, and writes atomically (a temporary file in
the target folder, then :func:`os.replace`). ``read_obj(write_obj(read_obj(f)))`` reproduces
positions, faces, polygon structure, UVs and normals exactly.

Errors
------
Every problem with an input file raises :class:`~napari_tissue_cartography.types.InputError`
(a ``ValueError``) whose message names the file and, for OBJ content, the line number. Two
subclasses also derive from the matching ``OSError`` so that either ``except`` clause works:
:class:`InputFileNotFoundError` (a missing path; also a ``FileNotFoundError``) and
:class:`OutputExistsError` (the writer refusing to overwrite; also a ``FileExistsError``).
Recoverable oddities (a ``vt`` / ``vn`` index that points nowhere, a face with UVs on only some
corners) are dropped with an :class:`InputWarning` naming file and line, the way Blender's
importer treats them; pass ``strict=True`` to make them errors instead.
"""

from __future__ import annotations

import re
import sys
import warnings
from pathlib import Path

import numpy as np

from ..mesh import corner_normals_to_vertex_normals, vertex_normals
from ..errors import InputError, InputFileNotFoundError, InputWarning, OutputExistsError
from ..types import Mesh
from ._files import _check_input_path
from ._obj_write import write_obj  # the writer's home; re-exported here

__all__ = [
    "read_obj",
    "write_obj",
    "InputFileNotFoundError",
    "OutputExistsError",
    "InputWarning",
]


# -- reader -----------------------------------------------------------------------------------

# Statements of the OBJ specification that carry nothing a triangle mesh keeps.
_IGNORED = {
    b"s", b"usemtl", b"mtllib", b"l", b"p", b"vp", b"cstype", b"deg", b"bmat", b"step",
    b"curv", b"curv2", b"surf", b"parm", b"trim", b"hole", b"scrv", b"sp", b"end", b"con",
    b"mg", b"bevel", b"c_interp", b"d_interp", b"lod", b"usemap", b"maplib", b"shadow_obj",
    b"trace_obj", b"ctech", b"stech", b"call", b"csh", b"res",
}  # fmt: skip

# Bytes that may appear in a text OBJ: printable ASCII, whitespace, and UTF-8 (>= 0x80, for
# names and comments). Anything else (NUL, other control bytes) means a binary file.
_GOOD_BYTES = bytes([9, 10, 11, 12, 13] + list(range(32, 127)) + list(range(128, 256)))

_WS = np.zeros(256, dtype=bool)
_WS[[9, 10, 11, 12, 13, 32]] = True

K_BLANK, K_V, K_VT, K_VN, K_F, K_OTHER = 0, 1, 2, 3, 4, 5


class _ObjParse:
    """State of one parse: the (normalised) bytes, line table and error helpers."""

    def __init__(self, path: Path, data: bytes):
        self.path = path
        self.orig = data
        self._nl_orig = None

    def line_no(self, offset: int) -> int:
        """1-based physical line number of a byte offset (in the original file)."""
        if self._nl_orig is None:
            self._nl_orig = np.flatnonzero(np.frombuffer(self.orig, np.uint8) == 10)
        return int(np.searchsorted(self._nl_orig, offset, side="left")) + 1

    def error(self, offset: int, msg: str) -> InputError:
        return InputError(f"{self.path}, line {self.line_no(offset)}: {msg}")

    def warn(self, offset: int, msg: str) -> None:
        # point the warning at the caller of read_obj, not at a line of this module (the
        # helpers that warn sit at different depths below read_obj)
        level, f = 1, sys._getframe(0)
        while f is not None and f.f_code.co_filename == __file__:
            f = f.f_back
            level += 1
        warnings.warn(f"{self.path}, line {self.line_no(offset)}: {msg}", InputWarning, stacklevel=level)


def _normalise_blob(blob: bytes) -> bytes:
    """Single spaces between tokens, none at line ends (newlines kept, one per line)."""
    blob = re.sub(rb"[ \t\v\f\r]+", b" ", blob)
    return blob.replace(b" \n", b"\n").replace(b"\n ", b"\n").strip(b" ")


def _kind_blob(data: bytes, starts, ends, kinds, kind: int, kw: bytes, simple):
    """Concatenate the lines of one kind, keyword removed, one line per ``\\n``.

    Returns the blob and the (global) line indices, in order.
    """
    idx = np.flatnonzero(kinds == kind)
    if idx.size == 0:
        return b"", idx
    # Runs of consecutive lines of this kind are contiguous in the file: slice, don't loop lines.
    brk = np.flatnonzero(np.diff(idx) != 1)
    run_first = idx[np.r_[0, brk + 1]]
    run_last = idx[np.r_[brk, idx.size - 1]]
    pieces = [data[s:e] for s, e in zip(starts[run_first].tolist(), ends[run_last].tolist())]
    blob = b"\n".join(pieces)
    n = len(kw)
    # Every line starts with the keyword followed by whitespace (checked by the classifier);
    # where that is one space at the line start (``simple``), one replace drops them all.
    if simple[idx].all():
        blob = blob[n + 1 :].replace(b"\n" + kw + b" ", b"\n")
    else:  # leading whitespace or a tab after the keyword somewhere: one regex pass
        blob = re.sub(rb"(?m)^[ \t\v\f]*" + re.escape(kw), b"", blob)
    if b"#" in blob:  # a comment after the numbers runs to the end of its line
        blob = re.sub(rb"#[^\n]*", b"", blob)
    return blob, idx


def _structure(st: _ObjParse, blob: bytes, line_idx, starts, what: str):
    """Separator positions and tokens per line of one kind's blob (normalised if needed).

    Returns ``(blob, b, sep, counts)``: the (possibly normalised) blob, its bytes as uint8,
    the positions of the separators (single spaces and newlines) and the number of tokens on
    each line. A line without any token is an error.
    """
    for attempt in range(2):
        b = np.frombuffer(blob, np.uint8)
        # After the binary check, bytes <= 32 are whitespace only.
        sep = np.flatnonzero(b <= 32)
        sb = b[sep]
        clean = (
            len(b) > 0
            and bool(np.all((sb == 32) | (sb == 10)))
            and (sep.size == 0 or (sep[0] > 0 and sep[-1] < len(b) - 1 and bool(np.all(np.diff(sep) > 1))))
        )
        if clean:
            nlk = np.flatnonzero(sb == 10)
            counts = np.diff(np.r_[-1, nlk, len(sep)])
            if len(counts) != len(line_idx):  # a broken invariant: keep it loud
                raise AssertionError("OBJ parser: line count mismatch")
            return blob, b, sep, counts
        if attempt == 0:
            blob = _normalise_blob(blob)
    # Still not clean after normalising: some line has nothing after its keyword.
    lines = blob.split(b"\n")
    i = next((k for k, ln in enumerate(lines) if not ln.strip()), 0)
    raise st.error(int(starts[line_idx[i]]), f"{what}: no numbers on this line")


# glibc's strtold (x87 long double, 64-bit mantissa) parses long decimals about twice as fast
# as strtod; rounding its exact result once more to float64 is then correct except where the
# long double lies exactly on a float64 rounding midpoint, which is detected and re-parsed.
_LD80 = np.finfo(np.longdouble).nmant == 63 and np.finfo(np.longdouble).maxexp == 16384
_TINY = np.finfo(np.float64).tiny


def _ld_to_f64(q: np.ndarray, blob: bytes, sep: np.ndarray) -> np.ndarray:
    """float64 of the decimals whose long-double values are ``q``, exactly as ``float()``."""
    ld = np.longdouble
    with np.errstate(invalid="ignore", over="ignore"):  # inf / nan are reported by the caller
        x = q.astype(np.float64)
        d = q - x.astype(ld)  # exact (Sterbenz)
        k = np.flatnonzero(d != 0)
        if not k.size:
            return x
        xk = x[k]
        nxt = np.nextafter(xk, np.where(d[k] > 0, np.inf, -np.inf))
        mid = (xk.astype(ld) + nxt.astype(ld)) / 2  # exact: 55 bits at most
        amb = (q[k] == mid) | (np.abs(xk) < _TINY)  # ties, and subnormal / underflow results
    if amb.any():
        kk = k[amb]
        bnd = np.r_[-1, sep, len(blob)]
        x[kk] = [float(blob[a + 1 : b]) for a, b in zip(bnd[kk].tolist(), bnd[kk + 1].tolist())]
    return x


def _parse_floats(st: _ObjParse, blob: bytes, line_idx, starts, what: str) -> tuple[np.ndarray, np.ndarray]:
    """All numbers of the lines of one kind and the count on each line."""
    if len(line_idx) == 0:
        return np.zeros(0), np.zeros(0, np.int64)
    blob, _, sep, counts = _structure(st, blob, line_idx, starts, what)
    # Long tokens (full-precision output such as repr) are where strtod is slow.
    use_ld = _LD80 and len(blob) > 12 * (len(sep) + 1)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            vals = np.fromstring(blob, dtype=np.longdouble if use_ld else np.float64, sep=" ")
    except (ValueError, DeprecationWarning):
        vals = None
    if vals is None or len(vals) != counts.sum():
        # Find the offending line (error path only).
        for i, ln in enumerate(blob.split(b"\n")):
            for tok in ln.split():
                try:
                    float(tok)
                except ValueError:
                    txt = tok[:40].decode("utf-8", "replace")
                    raise st.error(int(starts[line_idx[i]]), f"{what}: {txt!r} is not a number") from None
        raise st.error(int(starts[line_idx[0]]), f"{what}: could not parse the numbers")
    if use_ld:
        vals = _ld_to_f64(vals, blob, sep)
    return vals, counts


def _take_columns(st, vals, counts, line_idx, starts, what, lo, hi, keep, pad=0.0, finite=True) -> np.ndarray:
    """(N, keep) array from ``counts[i]`` numbers per line, checking ``lo <= counts <= hi``
    (and that every number is finite, unless ``finite=False``)."""
    n = len(counts)
    bad = np.flatnonzero((counts < lo) | (counts > hi))
    if bad.size:
        i = int(bad[0])
        want = f"{lo}" if lo == hi else f"{lo} to {hi}"
        raise st.error(int(starts[line_idx[i]]), f"{what}: expected {want} numbers, got {int(counts[i])}")
    if n and np.all(counts == keep):
        out = vals.reshape(n, keep)
    else:
        out = np.full((n, keep), pad, dtype=np.float64)
        off = np.r_[0, np.cumsum(counts)[:-1]]
        for k in range(keep):
            has = counts > k
            out[has, k] = vals[off[has] + k]
    fin = np.isfinite(out)
    if finite and not fin.all():
        i = int(np.argwhere(~fin)[0, 0])
        raise st.error(int(starts[line_idx[i]]), f"{what}: non-finite coordinate (NaN or inf)")
    return out


def _int_parse(blob: bytes, n_expected: int):
    """All integers of a blob (whitespace separated), or None if that is not exactly them."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            nums = np.fromstring(blob, dtype=np.int64, sep=" ")
    except (ValueError, DeprecationWarning):
        return None
    return nums if len(nums) == n_expected else None


def _face_error(st, blob, line_idx, starts):
    """Raise for the first corner that is not ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn``."""
    for i, ln in enumerate(blob.split(b"\n")):
        for tok in ln.split():
            parts = tok.split(b"/")
            ok = (
                len(parts) <= 3
                and re.fullmatch(rb"[+-]?[0-9]+", parts[0]) is not None
                and all(q == b"" or re.fullmatch(rb"[+-]?[0-9]+", q) for q in parts[1:])
            )
            if not ok:
                txt = tok[:40].decode("utf-8", "replace")
                raise st.error(
                    int(starts[line_idx[i]]),
                    f"face: {txt!r} is not a vertex reference (v, v/vt, v//vn or v/vt/vn)",
                )
    raise st.error(int(starts[line_idx[0]]), "face: could not parse the indices")


def _parse_faces(st: _ObjParse, blob: bytes, line_idx, starts):
    """Corner index fields of every face line.

    Returns ``corners_per_line`` (P,) and, for each of ``v``, ``vt``, ``vn``, the raw 1-based
    (or negative) values per corner (None when no corner has that field; 0 where absent) and
    their presence (None when every corner has the field).
    """
    blob, b, sep, cpl = _structure(st, blob, line_idx, starts, "face")
    few = np.flatnonzero(cpl < 3)
    if few.size:
        i = int(few[0])
        raise st.error(int(starts[line_idx[i]]), f"face: {int(cpl[i])} corner(s), expected at least 3")
    n_corners = int(cpl.sum())
    slash = np.flatnonzero(b == 47)
    cols: list = [None, None, None]
    pres: list = [None, None, None]

    # Fast paths: every corner has the same form. Corner k spans (bnd[k], bnd[k + 1]).
    nums = None
    if slash.size == 0:  # "v"
        nums = _int_parse(blob, n_corners)
        if nums is not None:
            cols[0] = nums
    elif slash.size in (n_corners, 2 * n_corners):
        bnd = np.r_[-1, sep, len(b)]
        if slash.size == n_corners:  # "v/vt"
            if np.all((slash > bnd[:-1] + 1) & (slash < bnd[1:] - 1)):
                nums = _int_parse(blob.replace(b"/", b" "), 2 * n_corners)
                if nums is not None:
                    cols[0], cols[1] = nums[0::2], nums[1::2]
        else:  # "v/vt/vn" or "v//vn"
            s0, s1 = slash[0::2], slash[1::2]
            if np.all((s0 > bnd[:-1] + 1) & (s1 < bnd[1:] - 1)):
                empty_vt = s1 == s0 + 1
                if not empty_vt.any():
                    nums = _int_parse(blob.replace(b"/", b" "), 3 * n_corners)
                    if nums is not None:
                        cols = [nums[0::3], nums[1::3], nums[2::3]]
                elif empty_vt.all():
                    nums = _int_parse(blob.replace(b"//", b" "), 2 * n_corners)
                    if nums is not None:
                        cols[0], cols[2] = nums[0::2], nums[1::2]

    if nums is None:
        # General path (mixed forms, or an error to locate). Fields are the stretches
        # between consecutive delimiters (separator or slash); an empty one is an absent index.
        is_sep = np.zeros(len(b), dtype=bool)
        is_sep[sep] = True
        delim = np.flatnonzero(is_sep | (b == 47))
        field_empty = np.diff(np.r_[-1, delim, len(b)]) == 1
        ends_corner = np.r_[is_sep[delim], True]
        corner_of_field = np.r_[0, np.cumsum(ends_corner[:-1])]
        corner_first_field = np.r_[0, np.flatnonzero(ends_corner[:-1]) + 1]
        field_idx = np.arange(len(field_empty)) - corner_first_field[corner_of_field]
        if field_idx.max(initial=0) > 2:
            _face_error(st, blob, line_idx, starts)
        full = np.flatnonzero(~field_empty)
        vals = _int_parse(blob.replace(b"/", b" "), len(full))
        if vals is None:
            _face_error(st, blob, line_idx, starts)
        fields = np.zeros((n_corners, 3), dtype=np.int64)
        present = np.zeros((n_corners, 3), dtype=bool)
        fields[corner_of_field[full], field_idx[full]] = vals
        present[corner_of_field[full], field_idx[full]] = True
        if not present[:, 0].all():
            c = int(np.argmin(present[:, 0]))
            line = np.searchsorted(np.cumsum(cpl), c, side="right")
            raise st.error(int(starts[line_idx[line]]), "face: a corner has no vertex index")
        for k in range(3):
            if present[:, k].any():
                cols[k] = fields[:, k]
                pres[k] = None if present[:, k].all() else present[:, k]

    # Explicit zero: OBJ indices start at 1 (absent fields are 0 but not present).
    for k, name in enumerate(("vertex", "texture (vt)", "normal (vn)")):
        if cols[k] is None:
            continue
        zero = cols[k] == 0 if pres[k] is None else (cols[k] == 0) & pres[k]
        if zero.any():
            c = int(np.argmax(zero))
            line = np.searchsorted(np.cumsum(cpl), c, side="right")
            raise st.error(int(starts[line_idx[line]]), f"face: {name} index 0 (OBJ indices start at 1)")
    return cpl, cols, pres


def _resolve(raw, present, corner_gline, n_before_line, n_total, starts, what):
    """0-based indices from 1-based / negative OBJ references.

    ``present`` is None (every corner has the field) or a bool mask; ``corner_gline()`` gives
    each corner's line. Returns the indices (-1 where absent), a mask of the invalid ones (or
    None), and the message and byte offset of the first invalid one.
    """
    if n_before_line is None and present is None and raw.min() > 0 and raw.max() <= n_total:
        return raw - 1, None, None, None  # every reference present, positive and in range
    pr = np.ones(len(raw), dtype=bool) if present is None else present
    idx = np.where(raw > 0, raw - 1, -1)
    neg = pr & (raw < 0)
    if neg.any():
        # Relative index -k: the k-th element defined before this line.
        idx[neg] = n_before_line[corner_gline()[neg]] + raw[neg]
    bad = pr & ((idx < 0) | (idx >= n_total))
    if bad.any():
        c = int(np.argmax(bad))
        r = int(raw[c])
        line = int(corner_gline()[c])
        if r > 0:
            msg = f"face: {what} index {r} out of range (the file has {n_total})"
        else:
            have = int(n_before_line[line])
            msg = f"face: relative {what} index {r} out of range ({have} defined before this line)"
        return idx, bad, msg, int(starts[line])
    return idx, None, None, None


def _polygon_vertex_normals(n_vertices, cv, cn, corner_poly, n_poly, vn) -> np.ndarray:
    """btc's rule on polygons: per polygon the mean of its corner normals, per vertex the mean
    over the polygons around it (polygons lacking a normal on some corner are ignored)."""
    cnt_poly = np.bincount(corner_poly, minlength=n_poly)
    has_poly = np.bincount(corner_poly, weights=cn >= 0, minlength=n_poly) == cnt_poly
    use = has_poly[corner_poly]
    cp, cvu, cnu = corner_poly[use], cv[use], cn[use]
    count = np.bincount(cvu, minlength=n_vertices).astype(np.float64)
    out = np.zeros((n_vertices, 3))
    for d in range(3):
        per_poly = np.bincount(cp, weights=vn[cnu, d], minlength=n_poly) / np.maximum(cnt_poly, 1)
        out[:, d] = np.bincount(cvu, weights=per_poly[cp], minlength=n_vertices)
    out = np.divide(out, count[:, None], out=np.zeros_like(out), where=count[:, None] > 0)
    ln = np.linalg.norm(out, axis=1, keepdims=True)
    return np.divide(out, ln, out=np.zeros_like(out), where=ln > 0)


def _drop_nonfinite_normals(st, vn, bad, nidx, corner_poly, n_poly, nlines, starts):
    """Drop the ``vn`` rows with NaN / inf (one warning naming the first line) and the normal
    references of every polygon that uses one; those vertices get normals from the faces."""
    n_bad = int(bad.sum())
    more = f" ({n_bad} such lines)" if n_bad > 1 else ""
    st.warn(
        int(starts[nlines[int(np.argmax(bad))]]),
        f"normal (vn) with NaN or inf coordinates{more}; normals recomputed from the faces where they are used",
    )
    new_index = np.cumsum(~bad) - 1
    if nidx is not None:
        hit = (nidx >= 0) & bad[np.maximum(nidx, 0)]
        if hit.any():
            poly_hit = np.bincount(corner_poly()[hit], minlength=n_poly) > 0
            hit = poly_hit[corner_poly()]
        nidx = np.where(hit | (nidx < 0), -1, new_index[np.maximum(nidx, 0)])
    return vn[~bad], nidx


def read_obj(path, *, strict: bool = False) -> Mesh:
    """Read a Wavefront OBJ file into a triangle :class:`~napari_tissue_cartography.types.Mesh`.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.obj`` file. Coordinates are taken as they are (btc convention: µm, axis order
        (Z, Y, X) of the volume the mesh was made from).
    strict : bool, default False
        Also raise on recoverable problems: a ``vt`` / ``vn`` index that points to no
        ``vt`` / ``vn`` line and a polygon with UVs (or normals) on only some corners. By
        default those UVs (normals) are dropped for that polygon with an
        :class:`InputWarning`, as Blender's importer does.

    Returns
    -------
    Mesh
        ``vertices`` (V, 3) float64 in file order; ``faces`` (F, 3) int64 with the file's
        winding (polygons fan-triangulated from their first corner); ``uv`` / ``uv_faces`` from
        ``vt`` (``-1`` rows for faces without UVs); ``corner_normals`` / ``normal_faces`` from
        ``vn`` and per-vertex ``normals`` by btc's rule (per face the mean of its corner
        normals, then the mean over the faces around each vertex; vertices no normal reaches
        get area-weighted face normals); ``face_polygon`` (None when every face is a triangle);
        ``objects`` from ``o`` lines (from ``g`` lines when the file has no ``o``); ``name``,
        the first object's name.

    Raises
    ------
    InputFileNotFoundError
        ``path`` does not exist (an :class:`InputError` and a ``FileNotFoundError``).
    InputError
        Empty or binary file, unknown statement, a number that does not parse, NaN / inf
        coordinates (for ``vn`` only with ``strict=True``: by default a ``vn`` with NaN / inf is
        dropped with one :class:`InputWarning` naming its line, and the vertices it was meant
        for get normals from the faces), a ``v`` with fewer than 3 numbers, a face with fewer than 3 corners, a
        vertex index of 0 or out of range, no faces. The message names the file and line.

    Notes
    -----
    Positive indices may refer to elements defined later in the file; negative indices count
    back from the line they are on. Vertices with 4 or more numbers (``w``, vertex colours)
    keep the first three; ``vt`` keeps ``u`` and ``v`` (``v`` = 0 when absent).
    """
    p = _check_input_path(path)
    with open(p, "rb") as fh:
        data = fh.read()
    st = _ObjParse(p, data)
    if not data or (data[:1].isspace() and not data.strip()):
        raise InputError(f"{p}: empty file, expected Wavefront OBJ text (v / f lines)")
    bad = data.translate(None, _GOOD_BYTES)
    if bad:
        off = data.find(bad[:1])
        raise st.error(off, f"binary data (byte 0x{bad[0]:02x}); not a text OBJ file")

    # Same-length rewrites keep byte offsets, hence line numbers, valid.
    if data.startswith(b"\xef\xbb\xbf"):  # UTF-8 byte order mark (Windows editors)
        data = b"   " + data[3:]
    if b"\r" in data:
        data = data.replace(b"\r", b"\n" if b"\n" not in data else b" ")
        st.orig = data
    if data.find(b"\\") >= 0 and b"\\\n" in data:  # line continuation
        data = data.replace(b"\\\n", b"  ")

    buf = np.frombuffer(data, np.uint8)
    n = len(data)
    nl = np.flatnonzero(buf == 10)
    starts = np.r_[0, nl + 1]
    ends = np.r_[nl, n]
    if starts[-1] >= n:  # file ends with a newline: no last empty line
        starts, ends = starts[:-1], ends[:-1]
    line_start = starts
    # Lines with leading whitespace: move their start to the first token.
    lead = np.flatnonzero(_WS[buf[starts]] & (starts < ends))
    if lead.size:
        starts = starts.copy()
        if lead.size < 10000:  # the usual case: a few indented lines
            for i in lead.tolist():
                seg = data[starts[i] : ends[i]]
                starts[i] += len(seg) - len(seg.lstrip())
        else:
            nonws = np.flatnonzero(~_WS[buf])
            pos = np.searchsorted(nonws, starts)
            first = np.where(pos < len(nonws), nonws[np.minimum(pos, len(nonws) - 1)], n)
            starts = np.where(first < ends, first, ends)
    # First three bytes of each line (a newline past the end of the file).
    c0 = buf[np.minimum(starts, n - 1)]
    c1 = np.where(starts + 1 < n, buf[np.minimum(starts + 1, n - 1)], 10)
    c2 = np.where(starts + 2 < n, buf[np.minimum(starts + 2, n - 1)], 10)
    ws1, ws2 = _WS[c1], _WS[c2]
    kinds = np.full(len(starts), K_OTHER, dtype=np.int8)
    kinds[starts >= ends] = K_BLANK
    kinds[(c0 == 118) & ws1] = K_V
    kinds[(c0 == 118) & (c1 == 116) & ws2] = K_VT
    kinds[(c0 == 118) & (c1 == 110) & ws2] = K_VN
    kinds[(c0 == 102) & ws1] = K_F
    kinds[c0 == 35] = K_BLANK  # comment lines; comments after a statement go in _kind_blob
    # Lines whose keyword sits at the line start followed by one space: the fast path.
    simple = (starts == line_start) & np.where((kinds == K_VT) | (kinds == K_VN), c2 == 32, c1 == 32)

    # Other statements: objects / groups, ignored ones, unknown ones (an error).
    objects_o: list[tuple[str, int]] = []
    objects_g: list[tuple[str, int]] = []
    other = np.flatnonzero(kinds == K_OTHER)
    if other.size:
        face_lines_before = np.cumsum(kinds == K_F) - (kinds == K_F)
        for i in other.tolist():
            line = data[starts[i] : ends[i]].split(b"#", 1)[0]
            parts = line.split(None, 1)
            if not parts:
                continue
            kw = parts[0]
            if kw in (b"o", b"g"):
                nm = parts[1].strip().decode("utf-8", "replace") if len(parts) > 1 else ""
                (objects_o if kw == b"o" else objects_g).append((nm, int(face_lines_before[i])))
            elif kw not in _IGNORED:
                txt = kw[:40].decode("utf-8", "replace")
                raise st.error(int(starts[i]), f"unknown statement {txt!r}; not a Wavefront OBJ file?")

    # Vertices, UVs, normals.
    vblob, vlines = _kind_blob(data, starts, ends, kinds, K_V, b"v", simple)
    vals, counts = _parse_floats(st, vblob, vlines, starts, "vertex (v)")
    vertices = _take_columns(st, vals, counts, vlines, starts, "vertex (v)", 3, 7, 3)
    tblob, tlines = _kind_blob(data, starts, ends, kinds, K_VT, b"vt", simple)
    vals, counts = _parse_floats(st, tblob, tlines, starts, "texture coordinate (vt)")
    uv = _take_columns(st, vals, counts, tlines, starts, "texture coordinate (vt)", 1, 3, 2)
    nblob, nlines = _kind_blob(data, starts, ends, kinds, K_VN, b"vn", simple)
    vals, counts = _parse_floats(st, nblob, nlines, starts, "normal (vn)")
    # Some tools write `vn nan nan nan` (e.g. for vertices no face uses): those normals are
    # dropped below and recomputed from the faces (strict: an error).
    vn = _take_columns(st, vals, counts, nlines, starts, "normal (vn)", 3, 3, 3, finite=strict)
    vn_bad = ~np.isfinite(vn).all(axis=1)

    # Faces.
    fblob, flines = _kind_blob(data, starts, ends, kinds, K_F, b"f", simple)
    if flines.size == 0:
        raise InputError(
            f"{p}: no faces (no 'f' lines; {len(vertices)} vertices); expected a surface mesh, "
            "not a point cloud or polyline"
        )
    cpl, cols, pres = _parse_faces(st, fblob, flines, starts)
    n_poly = len(cpl)
    cache: dict = {}

    def corner_poly():  # polygon (= face line) of each corner
        if "cp" not in cache:
            cache["cp"] = np.repeat(np.arange(n_poly), cpl)
        return cache["cp"]

    def corner_gline():  # global line of each corner
        return flines[corner_poly()]

    def before(kind):  # number of elements of a kind defined before each line
        k = kinds == kind
        return np.cumsum(k) - k

    nb = before(K_V) if (cols[0] < 0).any() else None
    vidx, badv, msg, off = _resolve(cols[0], pres[0], corner_gline, nb, len(vertices), starts, "vertex")
    if badv is not None:
        raise st.error(off, msg)

    poly_first = np.r_[0, np.cumsum(cpl)[:-1]]

    def per_poly_all_or_none(idx_arr, what):
        """-1 for a whole polygon unless every corner has a valid reference."""
        has_arr = idx_arr >= 0
        if has_arr.all():
            return idx_arr
        n_has = np.bincount(corner_poly(), weights=has_arr, minlength=n_poly)
        partial = (n_has > 0) & (n_has < cpl)
        if partial.any():
            i = int(np.argmax(partial))
            m = f"face with {what} on only some corners"
            if strict:
                raise st.error(int(starts[flines[i]]), m)
            st.warn(int(starts[flines[i]]), m + f"; {what} of this face dropped")
        keep = (n_has == cpl)[corner_poly()]
        return np.where(keep, idx_arr, -1)

    def optional_refs(k, total, kind, what):
        r, pr = cols[k], pres[k]
        if r is None:
            return None
        neg = (r < 0) if pr is None else (r < 0) & pr
        nb = before(kind) if neg.any() else None
        idx, bad, msg, off = _resolve(r, pr, corner_gline, nb, total, starts, what)
        if bad is not None:
            if strict:
                raise st.error(off, msg)
            nb_bad = int(bad.sum())
            more = f" ({nb_bad} such references in the file)" if nb_bad > 1 else ""
            st.warn(off, msg + f"; dropped{more}")
            idx = np.where(bad, -1, idx)
        if pr is not None:
            idx = np.where(pr, idx, -1)
        return per_poly_all_or_none(idx, what)

    tidx = optional_refs(1, len(uv), K_VT, "texture coordinate (vt)")
    nidx = optional_refs(2, len(vn), K_VN, "normal (vn)")
    if vn_bad.any():
        vn, nidx = _drop_nonfinite_normals(st, vn, vn_bad, nidx, corner_poly, n_poly, nlines, starts)

    # Fan triangulation: polygon (c0, c1, ..., ck) -> (c0, ci, ci+1).
    ntri = cpl - 2
    if np.all(cpl == 3):  # triangles only: the corners are the faces already
        tri_poly = np.arange(n_poly)
        corners = None
        face_polygon = None
    else:
        tri_poly = np.repeat(np.arange(n_poly), ntri)
        j = np.arange(len(tri_poly)) - np.repeat(np.r_[0, np.cumsum(ntri)[:-1]], ntri)
        c_a = poly_first[tri_poly]
        c_b = c_a + 1 + j
        corners = np.stack([c_a, c_b, c_b + 1], axis=1)
        face_polygon = tri_poly

    def tri(a):
        if a is None:
            return None
        return a.reshape(-1, 3) if corners is None else a[corners]

    faces = tri(vidx)
    uv_faces = tri(tidx)
    normal_faces = tri(nidx)
    tri_first = np.r_[0, np.cumsum(ntri)]  # first triangle of each polygon (+ total)

    objects = [(nm, int(tri_first[k])) for nm, k in (objects_o or objects_g)]
    objects = [(nm or f"object_{i}", ff) for i, (nm, ff) in enumerate(objects)]

    # Keep the vt / vn tables even where no face uses them, so that they round-trip.
    uv_arg = uv if len(uv) else None
    uv_faces = None if uv_arg is None else (np.full_like(faces, -1) if uv_faces is None else uv_faces)
    cn_arg = vn if len(vn) else None
    normal_faces = None if cn_arg is None else (np.full_like(faces, -1) if normal_faces is None else normal_faces)
    normals = None
    if cn_arg is not None and (normal_faces >= 0).any():
        if face_polygon is None:
            normals = corner_normals_to_vertex_normals(len(vertices), faces, cn_arg, normal_faces)
        else:
            # btc's rule with the file's polygons as the faces (each polygon counts once).
            normals = _polygon_vertex_normals(len(vertices), vidx, nidx, corner_poly(), n_poly, cn_arg)
        missing = ~np.any(normals != 0, axis=1)
        if missing.any():
            normals[missing] = vertex_normals(vertices, faces)[missing]

    return Mesh(
        vertices,
        faces,
        uv=uv_arg,
        uv_faces=uv_faces,
        normals=normals,
        corner_normals=cn_arg,
        normal_faces=normal_faces,
        face_polygon=face_polygon,
        objects=objects,
        name=objects[0][0] if objects else None,
    )


# -- writer -----------------------------------------------------------------------------------

