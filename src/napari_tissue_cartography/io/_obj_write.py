"""Writing Wavefront OBJ files (the reader is :mod:`.obj`): ``v`` / ``vt`` / ``vn`` / ``f``
lines that Blender, libigl and trimesh read, polygons kept where the mesh remembers them, the
file's own per-corner normals written back unchanged, atomically and without overwriting
unless asked (docs/conventions.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..types import Mesh
from ._files import _atomic_write_bytes, _check_output_path

__all__ = ["write_obj"]


def _float_lines(kw: str, arr: np.ndarray) -> bytes:
    """``kw x y z`` lines with repr (shortest exact) formatting."""
    if len(arr) == 0:
        return b""
    cols = arr.shape[1]
    fmt = kw + " " + " ".join(["{!r}"] * cols) + "\n"
    # Python floats (tolist) so that repr is the bare shortest round-trip decimal.
    return "".join(fmt.format(*row) for row in arr.tolist()).encode("ascii")


def _polygon_runs(mesh: Mesh) -> np.ndarray:
    """(F,) bool: True where a triangle starts a new polygon in the written file.

    A triangle continues the previous one's polygon when both came from the same polygon and
    they form a fan (same first corner, shared edge) in every index array, and no object starts
    there. Stale ``face_polygon`` data therefore never produces a wrong face.
    """
    f = mesh.faces
    nf = len(f)
    new = np.ones(nf, dtype=bool)
    if mesh.face_polygon is None or nf < 2:
        return new
    fp = mesh.face_polygon
    cont = fp[1:] == fp[:-1]
    for a in (mesh.faces, mesh.uv_faces, mesh.normal_faces):
        if a is None:
            continue
        cont &= (a[1:, 0] == a[:-1, 0]) & (a[1:, 1] == a[:-1, 2])
    new[1:] = ~cont
    for _, first in mesh.objects:
        if 0 <= first < nf:
            new[first] = True
    return new


def _corner_strings(v, t, n) -> list[str]:
    vs = (v + 1).astype(str)
    if t is None and n is None:
        return vs.tolist()
    if t is not None and n is not None and (t >= 0).all() and (n >= 0).all():
        out = np.char.add(np.char.add(np.char.add(np.char.add(vs, "/"), (t + 1).astype(str)), "/"), (n + 1).astype(str))
        return out.tolist()
    # General case, element-wise presence.
    ts = np.where(t >= 0, (t + 1).astype(str), "") if t is not None else np.full(len(v), "")
    ns = np.where(n >= 0, (n + 1).astype(str), "") if n is not None else np.full(len(v), "")
    has_t = ts != ""
    has_n = ns != ""
    out = np.where(
        has_n,
        np.char.add(np.char.add(np.char.add(np.char.add(vs, "/"), ts), "/"), ns),
        np.where(has_t, np.char.add(np.char.add(vs, "/"), ts), vs),
    )
    return out.tolist()


def write_obj(mesh: Mesh, path, overwrite: bool = False) -> Path:
    """Write a :class:`~napari_tissue_cartography.types.Mesh` as a Wavefront OBJ file.

    Parameters
    ----------
    mesh : Mesh
        Written as is: vertices (µm, in stored axis order), faces with their winding, UVs
        (``vt``), normals (``vn``) and objects (``o``).
    path : str or os.PathLike
        Target file; its folder must exist.
    overwrite : bool, default False
        Replace an existing file. Without it an existing ``path`` raises
        :class:`OutputExistsError` and nothing is written.

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    InputError
        ``mesh`` is not a Mesh or has no faces (:func:`~napari_tissue_cartography.read_obj` refuses a face-less OBJ, so
        none is written), the folder does not exist, ``path`` is a folder.
    OutputExistsError
        ``path`` exists and ``overwrite`` is False.

    Notes
    -----
    * Normals: the file's own per-corner normals (``corner_normals`` / ``normal_faces``)
      unchanged when the mesh has them, else explicitly set per-vertex normals (one ``vn`` per
      vertex); normals that were only computed from the faces are not written (any reader
      recomputes them identically).
    * Polygons: consecutive triangles of one original polygon (``face_polygon``) that still
      form a fan are written back as that polygon.
    * Numbers are written with ``repr``: the shortest decimal that reads back to the same
      float64, so a read -> write -> read cycle is exact.
    * The file is written to a temporary file in the same folder and renamed into place, so
      an interrupted write never leaves a partial OBJ under ``path``.
    * Blender: import with "Forward Y, Up Z" keeps the coordinates unchanged.
    """
    if not isinstance(mesh, Mesh):
        raise InputError(f"mesh: expected a napari_tissue_cartography Mesh, got {type(mesh).__name__}")
    if mesh.n_faces == 0:
        # read_obj refuses an OBJ without faces (a point cloud is not a surface): do not write one
        raise InputError(
            f"mesh: has no faces ({mesh.n_vertices} vertices); an OBJ without faces is not a surface "
            "mesh (read_obj refuses it), so nothing is written"
        )
    p = _check_output_path(path, overwrite)

    faces = mesh.faces
    tf = mesh.uv_faces if mesh.uv is not None else None
    if mesh.corner_normals is not None:
        vn, nf = mesh.corner_normals, mesh.normal_faces
    elif mesh.has_file_normals:
        vn, nf = mesh.normals, faces
    else:
        vn, nf = None, None
    if tf is not None and not (tf >= 0).any():
        tf_w = None  # keep the vt table, but no face references it
    else:
        tf_w = tf
    nf_w = nf if nf is not None and (nf >= 0).any() else None

    new = _polygon_runs(mesh)
    # Corners to write: all three of a polygon's first triangle, then the last of each next one.
    sel = np.zeros((len(faces), 3), dtype=bool)
    sel[new] = True
    sel[~new, 2] = True
    flat = sel.ravel()
    cv = faces.ravel()[flat]
    ct = tf_w.ravel()[flat] if tf_w is not None else None
    cn = nf_w.ravel()[flat] if nf_w is not None else None
    cs = _corner_strings(cv, ct, cn)
    n_per_face = sel.sum(axis=1)
    poly_start_face = np.flatnonzero(new)
    corner_off = np.r_[0, np.cumsum(n_per_face)]
    bounds = corner_off[np.r_[poly_start_face, len(faces)]].tolist()

    obj_at: dict[int, list[str]] = {}
    objects = list(mesh.objects)
    if not objects and mesh.name:
        objects = [(mesh.name, 0)]
    for nm, first in objects:
        obj_at.setdefault(int(first), []).append(nm)
    start_face = poly_start_face.tolist()

    def face_chunks():
        buf = []
        for k in range(len(start_face)):
            names = obj_at.get(start_face[k])
            if names is not None and start_face[k] != 0:
                buf.extend(f"o {nm}\n" for nm in names)
            buf.append("f " + " ".join(cs[bounds[k] : bounds[k + 1]]) + "\n")
        for nm in obj_at.get(len(faces), []) if len(faces) else []:
            buf.append(f"o {nm}\n")
        return "".join(buf).encode("utf-8")

    from .. import __version__ as _ver

    head = [f"# napari-tissue-cartography {_ver}\n".encode()]
    if 0 in obj_at:
        head.append("".join(f"o {nm}\n" for nm in obj_at[0]).encode("utf-8"))
    chunks = head + [
        _float_lines("v", mesh.vertices),
        _float_lines("vt", mesh.uv) if mesh.uv is not None else b"",
        _float_lines("vn", vn) if vn is not None else b"",
        face_chunks(),
    ]
    _atomic_write_bytes(p, chunks, overwrite)
    return p
