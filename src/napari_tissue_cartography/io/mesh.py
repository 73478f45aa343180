"""Meshes in the formats users bring: :func:`read_mesh` for OBJ, PLY, STL and OFF.

Every reader takes the file's coordinates as they are, as :func:`~.obj.read_obj` does: the
three numbers of a vertex are the mesh's (Z, Y, X) in µm (docs/conventions.md), nothing is
swapped, scaled or re-oriented, and the file's vertex order and winding are kept. A mesh made
by another tool in (x, y, z) order of the volume's array axes reversed needs
``mesh.copy(vertices=mesh.vertices[:, ::-1])`` (which also mirrors the winding).

* **OBJ** goes through :func:`~.obj.read_obj` (UV, normals, polygons, objects).
* **PLY** (ascii, binary little / big endian; :mod:`._ply`): vertices ``x y z``; a per-vertex
  UV from the property pair ``u v``, ``s t``, ``texture_u texture_v`` or ``texture_s
  texture_t`` (``uv_faces = faces``), or a per-corner UV from the face list property
  ``texcoord`` (MeshLab's wedge UVs; one UV row per corner); per-vertex normals ``nx ny nz``.
  Faces from the list ``vertex_indices`` (or ``vertex_index``); polygons are fan-triangulated
  with ``Mesh.face_polygon`` kept, as for OBJ. Other elements and properties are skipped.
* **STL** (ascii and binary): STL stores three corner positions per facet, no shared vertices.
  Corners with exactly equal coordinates (bit for bit, after the float32 of a binary file is
  widened to float64) are **welded** into one vertex, numbered in order of first appearance;
  no tolerance is used, so corners that differ in the last bit stay apart. The facet normals
  of the file are ignored (normals come from the welded faces, area weighted).
* **OFF** (``OFF``, ``COFF``, ``NOFF``, ``CNOFF``, ``STOFF`` and their combinations; ascii):
  vertices, polygon faces (fan-triangulated), ``ST`` texture coordinates per vertex (the last
  two numbers of each vertex line) as the UV map.

Why not trimesh's loaders: trimesh (5.2) keeps vertex order and PLY UVs, but it returns an
empty mesh for a truncated binary STL, accepts PLY faces that point past the vertices and NaN
coordinates, and its errors name neither file nor element; these readers are small, and
trimesh and libigl write the files the tests read back.

Errors
------
Each problem with a file raises :class:`~napari_tissue_cartography.errors.InputError` naming
the file and what was expected: an unknown extension, a file that is not of its format, a
header that does not parse, a file shorter than its header says (checked against the file's
size before any array is allocated, so a header claiming 10^12 faces is refused at once),
NaN / inf coordinates (naming the vertex), a face index out of range (naming the face), a
file without vertices or faces.
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import numpy as np

from ..errors import InputError, InputWarning
from ..types import Mesh
from ._files import _check_input_path

__all__ = ["read_mesh", "MESH_SUFFIXES"]

#: the file extensions :func:`read_mesh` reads (lower case)
MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off")


def read_mesh(path) -> Mesh:
    """Read a triangle mesh from an OBJ, PLY, STL or OFF file.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.obj``, ``.ply``, ``.stl`` or ``.off`` file (extension case-insensitive). The
        coordinates are taken as they are: µm, axis order (Z, Y, X) of the volume the mesh
        belongs to (docs/conventions.md); see the module docstring for each format.

    Returns
    -------
    Mesh
        ``vertices`` (V, 3) float64 in file order (STL: welded corners in order of first
        appearance), ``faces`` (F, 3) int64 with the file's winding (polygons fan-triangulated
        from their first corner, ``face_polygon`` kept), ``uv`` / ``uv_faces`` where the file
        has texture coordinates (PLY ``u v`` / ``s t`` / ``texture_u texture_v`` or
        ``texcoord``, OFF ``ST``, OBJ ``vt``), ``normals`` from PLY ``nx ny nz`` or OBJ ``vn``
        where present (else computed from the faces), ``name`` = the file's stem.

    Raises
    ------
    InputFileNotFoundError
        ``path`` does not exist.
    InputError
        Unknown extension; a file that is not of the format its extension says; truncated or
        garbled data; NaN / inf coordinates; a face index out of range; no vertices or no
        faces. The message names the file.
    """
    p = _check_input_path(path)
    suffix = p.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InputError(
            f"{p}: unknown mesh format {p.suffix or '(no extension)'!r}; expected one of "
            f"{', '.join(MESH_SUFFIXES)}"
        )
    if suffix == ".obj":
        from .obj import read_obj

        mesh = read_obj(p)
    else:
        size = p.stat().st_size
        if size == 0:
            raise InputError(f"{p}: empty file, expected a {suffix[1:].upper()} mesh")
        if suffix == ".ply":
            from ._ply import read_ply

            mesh = read_ply(p)
        elif suffix == ".stl":
            mesh = _read_stl(p)
        else:
            mesh = _read_off(p)
    if not mesh.name:
        mesh.name = p.stem
    return mesh


# -- shared assembly ------------------------------------------------------------------------


def _warn(msg: str) -> None:
    # point the warning at the caller of read_mesh (the readers sit at different depths)
    import sys

    level, f = 1, sys._getframe(0)
    here = {__file__, __file__.replace("mesh.py", "_ply.py")}
    while f is not None and f.f_code.co_filename in here:
        f = f.f_back
        level += 1
    warnings.warn(msg, InputWarning, stacklevel=level)


def check_vertices(p: Path, vertices: np.ndarray, what: str = "vertex") -> np.ndarray:
    """(V, 3) float64 vertices, refusing none and NaN / inf (naming the first bad vertex)."""
    v = np.asarray(vertices, dtype=np.float64)
    if len(v) == 0:
        raise InputError(f"{p}: no vertices; expected a surface mesh")
    fin = np.isfinite(v).all(axis=1)
    if not fin.all():
        i = int(np.argmin(fin))
        raise InputError(f"{p}: {what} {i} has a non-finite coordinate (NaN or inf): {v[i].tolist()}")
    return v


def polygons_to_mesh(p: Path, vertices, counts, flat, *, uv=None, corner_uv=None, normals=None) -> Mesh:
    """A Mesh from polygons given as ``counts`` (P,) corners each and ``flat`` vertex indices.

    Polygons are fan-triangulated from their first corner (``face_polygon`` kept when any has
    more than 3 corners). ``uv``: (V, 2) per-vertex UVs (``uv_faces = faces``); ``corner_uv``:
    (sum(counts), 2) one UV per polygon corner. Indices are checked against the vertices.
    """
    counts = np.asarray(counts, dtype=np.int64)
    flat = np.asarray(flat, dtype=np.int64)
    nv = len(vertices)
    if len(counts) == 0:
        raise InputError(f"{p}: no faces ({nv} vertices); expected a surface mesh, not a point cloud")
    few = counts < 3
    if few.any():
        i = int(np.argmax(few))
        raise InputError(f"{p}: face {i} has {int(counts[i])} corner(s), expected at least 3")
    bad = (flat < 0) | (flat >= nv)
    if bad.any():
        c = int(np.argmax(bad))
        face = int(np.searchsorted(np.cumsum(counts), c, side="right"))
        raise InputError(
            f"{p}: face {face} uses vertex index {int(flat[c])}, out of range (the file has {nv} vertices)"
        )
    first = np.r_[0, np.cumsum(counts)[:-1]]
    if np.all(counts == 3):
        corners = np.arange(len(flat)).reshape(-1, 3)
        face_polygon = None
    else:
        ntri = counts - 2
        poly = np.repeat(np.arange(len(counts)), ntri)
        j = np.arange(len(poly)) - np.repeat(np.r_[0, np.cumsum(ntri)[:-1]], ntri)
        a = first[poly]
        corners = np.stack([a, a + 1 + j, a + 2 + j], axis=1)
        face_polygon = poly
    faces = flat[corners]
    uv_faces = None
    if corner_uv is not None:
        uv, uv_faces = corner_uv, corners
    kw = {}
    if normals is not None:
        kw["normals"] = normals
    try:
        return Mesh(vertices, faces, uv=uv, uv_faces=uv_faces if uv is not None else None,
                    face_polygon=face_polygon, **kw)
    except InputError as e:  # e.g. NaN UVs: name the file
        raise InputError(f"{p}: {e}") from None


def usable_normals(p: Path, n) -> np.ndarray | None:
    """The file's per-vertex normals when every one is finite and non-zero, else None (warned)."""
    n = np.asarray(n, dtype=np.float64)
    ok = np.isfinite(n).all(axis=1) & (np.abs(n).sum(axis=1) > 0)
    if ok.all():
        return n
    _warn(f"{p}: {int((~ok).sum())} vertex normal(s) are zero, NaN or inf; normals computed from the faces")
    return None


# -- STL ------------------------------------------------------------------------------------


def _weld(p: Path, corners: np.ndarray) -> Mesh:
    """Weld (3F, 3) corner positions that are exactly equal; vertices in order of first use."""
    corners = check_vertices(p, corners, "corner")
    corners = corners + 0.0  # -0.0 -> +0.0: equal positions weld whatever the sign of zero
    # lexsort is stable: within a run of equal rows the first is the earliest corner
    order = np.lexsort((corners[:, 2], corners[:, 1], corners[:, 0]))
    srt = corners[order]
    new = np.r_[True, np.any(srt[1:] != srt[:-1], axis=1)]
    group = np.empty(len(corners), dtype=np.int64)
    group[order] = np.cumsum(new) - 1
    first = order[new]  # earliest corner of each group
    by_first = np.argsort(first, kind="stable")  # groups in order of first appearance
    rank = np.empty_like(by_first)
    rank[by_first] = np.arange(len(by_first))
    return Mesh(corners[first[by_first]], rank[group].reshape(-1, 3))


def _read_stl(p: Path) -> Mesh:
    size = p.stat().st_size
    with open(p, "rb") as fh:
        head = fh.read(1024)
    n_bin = int.from_bytes(head[80:84], "little") if len(head) >= 84 else -1
    binary_size = 84 + 50 * n_bin
    if n_bin >= 0 and size == binary_size:
        return _read_stl_binary(p, n_bin)
    if head.lstrip()[:5].lower() == b"solid" and b"\0" not in head:
        return _read_stl_ascii(p, p.read_bytes())
    if n_bin < 0:
        raise InputError(f"{p}: {size} bytes, too short for a binary STL (84-byte header) and not ascii STL")
    if b"\0" not in head and head.isascii() and size < binary_size:
        first = head.split(b"\n", 1)[0].strip()[:40].decode("ascii", "replace")
        raise InputError(f"{p}: not an STL file: text starting {first!r}, expected 'solid' (ascii STL) or a binary STL")
    if size < binary_size:
        raise InputError(
            f"{p}: truncated binary STL: the header declares {n_bin} triangles ({binary_size} bytes), "
            f"the file has {size} bytes"
        )
    _warn(f"{p}: {size - binary_size} bytes after the {n_bin} triangles of this binary STL were ignored")
    return _read_stl_binary(p, n_bin)


def _read_stl_binary(p: Path, n: int) -> Mesh:
    if n == 0:
        raise InputError(f"{p}: no faces (binary STL with 0 triangles); expected a surface mesh")
    dt = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attr", "<u2")])
    with open(p, "rb") as fh:
        fh.seek(84)
        rec = np.fromfile(fh, dtype=dt, count=n)
    if len(rec) != n:  # the file shrank between the size check and the read
        raise InputError(f"{p}: truncated binary STL: {len(rec)} of {n} triangles")
    return _weld(p, rec["corners"].reshape(-1, 3).astype(np.float64))


def _read_stl_ascii(p: Path, data: bytes) -> Mesh:
    low = data.lower()
    n_facet = len(re.findall(rb"\bfacet\b", low))
    n_end = len(re.findall(rb"\bendfacet\b", low))
    n_vertex = len(re.findall(rb"\bvertex\b", low))
    if not low.rstrip().rsplit(b"\n", 1)[-1].lstrip().startswith(b"endsolid"):
        raise InputError(f"{p}: truncated ascii STL: no 'endsolid' at the end ({n_facet} facets started)")
    if n_facet == 0:
        raise InputError(f"{p}: no faces (ascii STL without facets); expected a surface mesh")
    xyz = re.findall(rb"\bvertex[ \t]+(\S+)[ \t]+(\S+)[ \t]+(\S+)", low)
    if n_end != n_facet or n_vertex != 3 * n_facet or len(xyz) != n_vertex:
        raise InputError(
            f"{p}: garbled ascii STL: {n_facet} 'facet', {n_end} 'endfacet' and {n_vertex} 'vertex' "
            f"statements ({len(xyz)} with three numbers); expected three vertices of x y z per facet"
        )
    try:
        corners = np.array(xyz, dtype=bytes).astype(np.float64)
    except ValueError:
        bad = next(t for row in xyz for t in row if not _is_float(t))
        raise InputError(f"{p}: ascii STL vertex: {bad[:40].decode('utf-8', 'replace')!r} is not a number") from None
    return _weld(p, corners.reshape(-1, 3))


def _is_float(tok: bytes) -> bool:
    try:
        float(tok)
    except ValueError:
        return False
    return True


# -- OFF ------------------------------------------------------------------------------------

_OFF_KW = re.compile(rb"^(ST)?(C)?(N)?(4)?(n)?OFF$")


def _read_off(p: Path) -> Mesh:
    data = p.read_bytes()
    if b"\0" in data[:1024]:
        raise InputError(f"{p}: binary data; expected an ascii OFF file (binary OFF is not supported)")
    lines = [ln.split(b"#", 1)[0].strip() for ln in data.splitlines()]
    lines = [ln for ln in lines if ln]
    if not lines:
        raise InputError(f"{p}: no content; expected an OFF file ('OFF' then 'nv nf ne')")
    first = lines[0].split()
    m = _OFF_KW.match(first[0])
    if m is None:
        raise InputError(f"{p}: not an OFF file: first word {first[0][:40].decode('utf-8', 'replace')!r}, expected 'OFF'")
    st, _col, nrm, four, ndim = m.groups()
    if four or ndim:
        raise InputError(f"{p}: {first[0].decode()} (homogeneous / n-dimensional OFF) is not supported; expected 3D OFF")
    if len(first) > 1 and first[1].upper() == b"BINARY":
        raise InputError(f"{p}: binary OFF is not supported; expected an ascii OFF file")
    rest = first[1:]
    body = 1
    if len(rest) < 2:
        if len(lines) < 2:
            raise InputError(f"{p}: truncated OFF: no 'nv nf ne' counts line")
        rest = lines[1].split()
        body = 2
    try:
        nv, nf = int(rest[0]), int(rest[1])
    except (ValueError, IndexError):
        raise InputError(f"{p}: OFF counts line {b' '.join(rest)[:60].decode('utf-8', 'replace')!r}: expected 'nv nf ne'") from None
    if nv < 0 or nf < 0:
        raise InputError(f"{p}: OFF counts {nv} vertices, {nf} faces: expected non-negative numbers")
    if nv + nf > len(lines) - body:  # checked before anything of size nv or nf is made
        raise InputError(
            f"{p}: truncated OFF: the header declares {nv} vertices and {nf} faces, the file has "
            f"{len(lines) - body} data lines"
        )
    if nv == 0:
        raise InputError(f"{p}: no vertices; expected a surface mesh")
    vlines = lines[body : body + nv]
    flines = lines[body + nv : body + nv + nf]
    vt = _off_table(p, vlines, "vertex")
    if vt.shape[1] < 3:
        raise InputError(f"{p}: OFF vertex lines need at least 3 numbers (x y z), a line has {vt.shape[1]}")
    vertices = check_vertices(p, vt[:, :3])
    normals = usable_normals(p, vt[:, 3:6]) if nrm and vt.shape[1] >= 6 else None
    uv = None
    if st:
        if vt.shape[1] < 5:
            raise InputError(f"{p}: STOFF vertex lines need x y z ... s t, a line has {vt.shape[1]} numbers")
        uv = vt[:, -2:]
    counts, flat = _off_faces(p, flines, nv)
    return polygons_to_mesh(p, vertices, counts, flat, uv=uv, normals=normals)


def _fast_table(lines: list[bytes]) -> np.ndarray | None:
    """(N, k) float64 of lines that all hold k numbers, or None (then the per-line path)."""
    counts = set(map(len, map(bytes.split, lines)))
    if len(counts) != 1:
        return None
    k = counts.pop()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            vals = np.fromstring(b" ".join(lines), dtype=np.float64, sep=" ")
    except (ValueError, DeprecationWarning):
        return None
    return vals.reshape(len(lines), k) if vals.size == k * len(lines) else None


def _off_table(p: Path, lines: list[bytes], what: str) -> np.ndarray:
    """The numbers of ``lines`` as a (N, k) table; lines of unequal length keep the shortest k."""
    t = _fast_table(lines)
    if t is not None:
        return t
    toks = [ln.split() for ln in lines]
    k = min(len(t) for t in toks)
    try:
        return np.array([[float(x) for x in t[:k]] for t in toks], dtype=np.float64).reshape(len(toks), k)
    except ValueError:
        for i, t in enumerate(toks):
            for x in t[:k]:
                if not _is_float(x):
                    raise InputError(f"{p}: OFF {what} {i}: {x[:40].decode('utf-8', 'replace')!r} is not a number") from None
        raise


def _off_faces(p: Path, lines: list[bytes], nv: int):
    t = _fast_table(lines) if lines else None
    if t is not None and t.shape[1] >= 4:  # every face the same: "k i1 .. ik [colour]"
        k = t[0, 0]
        if np.all(t[:, 0] == k) and k == int(k) and 3 <= k <= t.shape[1] - 1:
            idx = t[:, 1 : 1 + int(k)]
            big = np.abs(idx) >= 2.0**62  # past int64: the cast would wrap
            if big.any():
                i = int(np.argmax(big.any(axis=1)))
                raise InputError(f"{p}: face {i} uses vertex index {idx[i][big[i]][0]:g}, out of range "
                                 f"(the file has {nv} vertices)")
            if np.all(idx == np.round(idx)):
                return np.full(len(lines), int(k), np.int64), idx.astype(np.int64).reshape(-1)
    counts = np.empty(len(lines), dtype=np.int64)
    flat: list[int] = []
    for i, ln in enumerate(lines):
        t = ln.split()
        try:
            k = int(t[0])
            idx = [int(x) for x in t[1 : 1 + k]]
        except ValueError:
            raise InputError(f"{p}: OFF face {i}: {ln[:60].decode('utf-8', 'replace')!r} is not 'n i1 ... in'") from None
        if len(idx) != k:
            raise InputError(f"{p}: OFF face {i} declares {k} corners and lists {len(idx)}")
        counts[i] = k
        flat.extend(idx)
    try:
        return counts, np.asarray(flat, dtype=np.int64)
    except OverflowError:
        v = next(x for x in flat if abs(x) >= 2**63)
        raise InputError(f"{p}: a face uses vertex index {v}, out of range (the file has {nv} vertices)") from None


def mesh_suffix(path) -> str | None:
    """The mesh extension of ``path`` (``".ply"``, ...) when :func:`read_mesh` reads it, else None."""
    s = Path(os.fspath(path)).suffix.lower()
    return s if s in MESH_SUFFIXES else None
