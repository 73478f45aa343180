"""PLY (Stanford polygon file) reader: ascii, binary little and big endian.

Used by :func:`~.mesh.read_mesh` (the format's description and the coordinate rule are
there). The header is parsed first; every element's size is checked against what is left of
the file before anything of that size is allocated (a binary header claiming 10^12 faces is
refused by the file's size). Elements other than ``vertex`` and ``face`` and unknown
properties are read past and dropped.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..types import Mesh
from .mesh import check_vertices, polygons_to_mesh, usable_normals

__all__ = ["read_ply"]

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip

#: property pairs that hold a per-vertex UV (first found wins)
UV_NAMES = (("u", "v"), ("s", "t"), ("texture_u", "texture_v"), ("texture_s", "texture_t"))
_MAX_HEADER = 1 << 20  # a PLY header is text of a few lines; 1 MB is far beyond any real one


@dataclass
class _Prop:
    name: str
    dtype: str  # the item type (numpy code, no byte order)
    count: str | None = None  # list properties: the count's type


@dataclass
class _Element:
    name: str
    n: int
    props: list[_Prop] = field(default_factory=list)


def _header(p: Path, data: bytes):
    if not data.startswith(b"ply"):
        raise InputError(f"{p}: not a PLY file (the first line is not 'ply')")
    end = data.find(b"end_header", 0, _MAX_HEADER)
    if end < 0:
        raise InputError(f"{p}: PLY header without 'end_header' (truncated or not a PLY file)")
    body = end + len(b"end_header")
    if data[body : body + 2] == b"\r\n":
        body += 2
    elif data[body : body + 1] in (b"\n", b"\r", b" "):
        body += 1
    try:
        lines = data[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise InputError(f"{p}: PLY header is not ascii text") from None
    fmt = None
    elements: list[_Element] = []
    for k, raw in enumerate(lines[1:], start=2):
        t = raw.split()
        if not t or t[0] in ("comment", "obj_info"):
            continue
        where = f"{p}: PLY header line {k} {raw.strip()[:60]!r}"
        if t[0] == "format":
            if len(t) < 2 or t[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise InputError(f"{where}: expected 'format ascii|binary_little_endian|binary_big_endian 1.0'")
            fmt = t[1]
        elif t[0] == "element":
            if len(t) != 3 or not t[2].isdigit():
                raise InputError(f"{where}: expected 'element NAME COUNT'")
            elements.append(_Element(t[1], int(t[2])))
        elif t[0] == "property":
            if not elements:
                raise InputError(f"{where}: property before any element")
            if len(t) == 5 and t[1] == "list" and t[2] in _TYPES and t[3] in _TYPES:
                if _TYPES[t[2]][0] == "f":
                    raise InputError(f"{where}: a list count must be an integer type")
                elements[-1].props.append(_Prop(t[4], _TYPES[t[3]], _TYPES[t[2]]))
            elif len(t) == 3 and t[1] in _TYPES:
                elements[-1].props.append(_Prop(t[2], _TYPES[t[1]]))
            else:
                raise InputError(f"{where}: expected 'property TYPE NAME' or 'property list TYPE TYPE NAME'")
        else:
            raise InputError(f"{where}: unknown header keyword {t[0]!r}")
    if fmt is None:
        raise InputError(f"{p}: PLY header without a 'format' line")
    return fmt, elements, body


def _truncated(p, el, what=""):
    return InputError(
        f"{p}: truncated PLY: the header declares {el.n} {el.name} records, the file ends before them{what}"
    )


# -- binary -------------------------------------------------------------------------------------


def _binary_element(p: Path, buf: bytes, off: int, el: _Element, bo: str):
    """Columns of one binary element: name -> (n,) array, or (counts, flat) for lists."""
    left = len(buf) - off
    fixed = sum(np.dtype(q.count or q.dtype).itemsize for q in el.props)
    if el.n * fixed > left:  # every record holds at least its scalars and list counts
        raise _truncated(p, el, f" ({el.n} x at least {fixed} bytes, {left} bytes left)")
    if el.n == 0:
        return {}, off
    if all(q.count is None for q in el.props):
        dt = np.dtype([(f"f{i}", bo + q.dtype) for i, q in enumerate(el.props)])
        rec = np.frombuffer(buf, dtype=dt, count=el.n, offset=off)
        return {q.name: rec[f"f{i}"] for i, q in enumerate(el.props)}, off + el.n * dt.itemsize
    # Fast path: every record's lists as long as the first record's (triangle-only faces).
    pos, first = off, []
    for q in el.props:
        if q.count is None:
            pos += np.dtype(q.dtype).itemsize
        else:
            if pos + np.dtype(q.count).itemsize > len(buf):
                raise _truncated(p, el, " (record 0)")
            c = int(np.frombuffer(buf, bo + q.count, 1, pos)[0])
            pos += np.dtype(q.count).itemsize + c * np.dtype(q.dtype).itemsize
            if c < 0 or pos > len(buf):  # before a record dtype of that size is made
                raise _truncated(p, el, f" (record 0: a list of {c})")
            first.append(c)
    fields, it = [], iter(first)
    for i, q in enumerate(el.props):
        if q.count is None:
            fields.append((f"f{i}", bo + q.dtype))
        else:
            c = next(it)
            fields.append((f"c{i}", bo + q.count))
            if c:
                fields.append((f"f{i}", bo + q.dtype, (c,)))
    dt = np.dtype(fields)
    if el.n * dt.itemsize <= left:
        rec = np.frombuffer(buf, dtype=dt, count=el.n, offset=off)
        it = iter(first)
        if all(np.all(rec[f"c{i}"] == next(it)) for i, q in enumerate(el.props) if q.count is not None):
            out = {}
            for i, q in enumerate(el.props):
                if q.count is None:
                    out[q.name] = rec[f"f{i}"]
                else:
                    c = int(rec[f"c{i}"][0])
                    flat = rec[f"f{i}"].reshape(-1) if c else np.zeros(0, q.dtype)
                    out[q.name] = (rec[f"c{i}"].astype(np.int64), flat)
            return out, off + el.n * dt.itemsize
    # General path (mixed polygon sizes): walk the records.
    return _binary_walk(p, buf, off, el, bo)


def _binary_walk(p, buf, off, el, bo):
    cols: dict = {q.name: [] for q in el.props}
    counts: dict = {q.name: np.empty(el.n, np.int64) for q in el.props if q.count is not None}
    size = len(buf)
    for r in range(el.n):
        for q in el.props:
            if q.count is None:
                w = np.dtype(q.dtype).itemsize
                if off + w > size:
                    raise _truncated(p, el, f" (record {r})")
                cols[q.name].append(np.frombuffer(buf, bo + q.dtype, 1, off))
                off += w
            else:
                wc = np.dtype(q.count).itemsize
                if off + wc > size:
                    raise _truncated(p, el, f" (record {r})")
                c = int(np.frombuffer(buf, bo + q.count, 1, off)[0])
                off += wc
                w = c * np.dtype(q.dtype).itemsize
                if c < 0 or off + w > size:
                    raise _truncated(p, el, f" (record {r}: a list of {c})")
                cols[q.name].append(np.frombuffer(buf, bo + q.dtype, c, off))
                counts[q.name][r] = c
                off += w
    out = {}
    for q in el.props:
        flat = np.concatenate(cols[q.name]) if cols[q.name] else np.zeros(0, q.dtype)
        out[q.name] = flat if q.count is None else (counts[q.name], flat)
    return out, off


# -- ascii --------------------------------------------------------------------------------------


def _ascii_numbers(p: Path, body: bytes) -> np.ndarray:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            vals = np.fromstring(body, dtype=np.float64, sep=" ")
    except (ValueError, DeprecationWarning):
        for k, ln in enumerate(body.splitlines()):
            for tok in ln.split():
                try:
                    float(tok)
                except ValueError:
                    raise InputError(
                        f"{p}: PLY data line {k + 1} after the header: {tok[:40].decode('utf-8', 'replace')!r} "
                        "is not a number"
                    ) from None
        raise InputError(f"{p}: PLY data could not be parsed as numbers") from None
    return vals


def _is_count(c: float) -> bool:
    # inf is refused before int(c), which raises OverflowError for it
    return bool(np.isfinite(c) and c >= 0 and c == int(c))


def _ascii_element(p: Path, vals: np.ndarray, pos: int, el: _Element):
    left = len(vals) - pos
    k_min = len(el.props)
    if el.n * k_min > left:  # each record has at least one number per property
        raise _truncated(p, el, f" ({el.n} x at least {k_min} numbers, {left} left)")
    if el.n == 0:
        return {}, pos
    if all(q.count is None for q in el.props):
        t = vals[pos : pos + el.n * k_min].reshape(el.n, k_min)
        return {q.name: t[:, i] for i, q in enumerate(el.props)}, pos + el.n * k_min
    # Fast path: all lists as long as the first record's.
    first, cur = [], pos
    for q in el.props:
        if q.count is None:
            cur += 1
        else:
            c = vals[cur]
            if not _is_count(c):
                raise InputError(f"{p}: PLY {el.name} 0: list length {float(c)!r} is not a count")
            first.append(int(c))
            cur += 1 + int(c)
    width = cur - pos
    if el.n * width <= left:
        t = vals[pos : pos + el.n * width].reshape(el.n, width)
        out, col, it, ok = {}, 0, iter(first), True
        for q in el.props:
            if q.count is None:
                out[q.name] = t[:, col]
                col += 1
            else:
                c = next(it)
                if not np.all(t[:, col] == c):
                    ok = False
                    break
                out[q.name] = (np.full(el.n, c, np.int64), t[:, col + 1 : col + 1 + c].reshape(-1))
                col += 1 + c
        if ok:
            return out, pos + el.n * width
    cols: dict = {q.name: [] for q in el.props}
    counts: dict = {q.name: np.empty(el.n, np.int64) for q in el.props if q.count is not None}
    n_vals = len(vals)
    for r in range(el.n):
        for q in el.props:
            if pos >= n_vals:
                raise _truncated(p, el, f" (record {r})")
            if q.count is None:
                cols[q.name].append(vals[pos : pos + 1])
                pos += 1
            else:
                c = vals[pos]
                if not _is_count(c):
                    raise InputError(f"{p}: PLY {el.name} {r}: list length {float(c)!r} is not a count")
                c = int(c)
                if pos + 1 + c > n_vals:
                    raise _truncated(p, el, f" (record {r}: a list of {c})")
                cols[q.name].append(vals[pos + 1 : pos + 1 + c])
                counts[q.name][r] = c
                pos += 1 + c
    out = {}
    for q in el.props:
        flat = np.concatenate(cols[q.name]) if cols[q.name] else np.zeros(0)
        out[q.name] = flat if q.count is None else (counts[q.name], flat)
    return out, pos


# -- the mesh -----------------------------------------------------------------------------------


def _as_index(p: Path, flat, what: str) -> np.ndarray:
    a = np.asarray(flat)
    if a.dtype.kind == "f":
        if a.size and not (np.all(np.isfinite(a)) and np.all(a == np.round(a))):
            raise InputError(f"{p}: PLY face {what}: not integer vertex indices")
        if a.size and np.abs(a).max() >= 2.0**62:  # past int64: the cast would wrap
            i = int(np.argmax(np.abs(a)))
            raise InputError(f"{p}: PLY face {what}: vertex index {a[i]:g} is out of range")
    return a.astype(np.int64)


def read_ply(p: Path) -> Mesh:
    """Read a PLY file (see :func:`~.mesh.read_mesh`)."""
    data = p.read_bytes()
    fmt, elements, off = _header(p, data)
    cols: dict[str, dict] = {}
    if fmt == "ascii":
        vals = _ascii_numbers(p, data[off:])
        pos = 0
        for el in elements:
            cols[el.name], pos = _ascii_element(p, vals, pos, el)
    else:
        bo = "<" if fmt == "binary_little_endian" else ">"
        for el in elements:
            cols[el.name], off = _binary_element(p, data, off, el, bo)
    names = [el.name for el in elements]
    if "vertex" not in names:
        raise InputError(f"{p}: PLY without a 'vertex' element; expected a mesh")
    v = cols["vertex"]
    if not all(k in v for k in "xyz"):
        if next(el for el in elements if el.name == "vertex").n == 0:
            raise InputError(f"{p}: no vertices; expected a surface mesh")
        raise InputError(f"{p}: PLY vertex element without x, y and z properties")
    lists = [k for k in ("x", "y", "z", "nx", "ny", "nz", *sum(UV_NAMES, ())) if isinstance(v.get(k), tuple)]
    if lists:
        raise InputError(f"{p}: PLY vertex property {lists[0]!r} is a list; expected a scalar property")
    vertices = check_vertices(p, np.stack([v["x"], v["y"], v["z"]], axis=1))
    uv = None
    for a, b in UV_NAMES:
        if a in v and b in v:
            uv = np.stack([v[a], v[b]], axis=1).astype(np.float64)
            break
    normals = None
    if all(k in v for k in ("nx", "ny", "nz")):
        normals = usable_normals(p, np.stack([v["nx"], v["ny"], v["nz"]], axis=1))
    f = cols.get("face", {})
    key = "vertex_indices" if "vertex_indices" in f else "vertex_index" if "vertex_index" in f else None
    if key is None or not isinstance(f[key], tuple) or len(f[key][0]) == 0:
        n_f = next((el.n for el in elements if el.name == "face"), 0)
        if n_f and key is None:
            raise InputError(f"{p}: PLY face element without a 'vertex_indices' list")
        raise InputError(
            f"{p}: no faces ({len(vertices)} vertices); expected a surface mesh, not a point cloud"
        )
    counts, flat = f[key]
    flat = _as_index(p, flat, key)
    corner_uv = None
    if uv is None and isinstance(f.get("texcoord"), tuple):
        tc, tflat = f["texcoord"]
        if np.array_equal(tc, 2 * counts):
            corner_uv = np.asarray(tflat, dtype=np.float64).reshape(-1, 2)
        else:
            raise InputError(f"{p}: PLY face texcoord lists must hold 2 numbers (u, v) per corner")
    return polygons_to_mesh(p, vertices, counts, flat, uv=uv, corner_uv=corner_uv, normals=normals)
