"""napari readers: Wavefront OBJ meshes (Surface layer, UV kept), tif volumes, projection files
and ilastik h5 maps.

* ``*.tif`` / ``*.tiff``: a projection written by
  :func:`napari_tissue_cartography.write_projection` (or the Save widget; the ``.json``
  sidecar beside it) opens as the projection's layers, the Projection in
  ``metadata["ntc_projection"]`` (Measure, Distortion and Save take it); any other tif is a
  volume (ImageJ / OME metadata): one Image layer per channel named from the file's channel
  names, ``scale`` = the calibration in µm; a file without calibration opens at 1 µm per
  voxel with a visible warning notification.

* ``*.obj``, ``*.ply``, ``*.stl``, ``*.off``: one Surface layer (vertices µm, scale 1) with the
  Mesh read by :func:`napari_tissue_cartography.read_mesh` (the file's UV map included:
  OBJ ``vt``, PLY ``u v`` / ``s t`` / ``texture_u texture_v`` / ``texcoord``, OFF ``ST``) in
  ``metadata["ntc_mesh"]``; an STL's corners are welded exactly. When a projection of this mesh lies beside the file (written by
  the save widget or :func:`napari_tissue_cartography.write_projection` as
  ``<stem>_projection.tif`` or ``<stem>.tif`` with its sidecar), it is shown as the
  surface's texture (vertices split at the UV seams).
* ``*.h5`` / ``*.hdf5``: an ilastik export (``exported_data``) gives one Image layer per class
  with ``scale = spacing`` (a time-lapse export: (T, Z, Y, X) layers, time as a slider);
  another h5 volume is read with
  :func:`napari_tissue_cartography.read_volume` (one with a time axis in its axistags:
  (T, Z, Y, X) layers too).
* ``*.ome.zarr`` / ``*.zarr``: a movie store written by
  :func:`napari_tissue_cartography.batch_project` (``out="name.ome.zarr"``) opens lazily as
  one (L, T, 1, H, W) Image layer per channel (dask over the store: a frame is read when the
  time slider shows it; the offsets have their own slider); each layer carries the per-frame
  Projections (:class:`~._movie.StoreFrames`), so
  :func:`napari_tissue_cartography.viewer.projection_of` gives the frame shown, with that
  frame's own positions and normals. Other zarr folders are left to other readers.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

from .. import io as ntc_io
from ..types import Projection
from ._layers import PROJECTION_KEY, mesh_to_surface_tuple, projection_texture

__all__ = ["get_reader", "read_mesh_layers", "read_obj_layers", "read_h5_layers", "read_tif_layers", "read_movie_layers",
           "is_movie_store", "find_projection", "projection_sidecar"]

_H5 = (".h5", ".hdf5", ".hdf")
_TIF = (".tif", ".tiff")
_MESH = (".obj", ".ply", ".stl", ".off")


def get_reader(path):
    """npe2 reader contribution: a reader function for a mesh (OBJ, PLY, STL, OFF), tif, h5 or
    movie store path, else None."""
    if isinstance(path, (list, tuple)):
        if len(path) != 1:
            return None
        path = path[0]
    p = str(path).lower().rstrip("/\\")
    if p.endswith(".zarr"):
        return read_movie_layers if is_movie_store(str(path).rstrip("/\\")) else None
    if p.endswith(_MESH):
        return read_mesh_layers
    if p.endswith(_H5):
        return read_h5_layers
    if p.endswith(_TIF):
        return read_tif_layers
    return None


def is_movie_store(path) -> bool:
    """Whether ``path`` is a movie store of this package (a zarr folder with ``ntc`` attributes)."""
    from ..io.zarr import STORE_FORMAT, is_ome_zarr

    if not is_ome_zarr(path):
        return False
    try:
        import zarr

        attrs = dict(zarr.open_group(str(path), mode="r").attrs)
    except (OSError, ValueError, KeyError, TypeError):
        return False
    return (attrs.get("ntc") or {}).get("format") == STORE_FORMAT


def read_movie_layers(path):
    """A movie store → one lazy (L, T, 1, H, W) Image layer per channel (see the module docstring)."""
    from ._movie import store_to_layer_tuples

    p = _one(path)
    return store_to_layer_tuples(Path(str(p).rstrip("/\\")))


def projection_sidecar(path) -> Path | None:
    """The sidecar (``.json``) of a projection file written by ``write_projection`` (the data
    tif or its ``_positions`` / ``_normals`` tif), or None for any other tif."""
    import json

    p = Path(os.fspath(path))
    stem = p.with_suffix("")
    cands = [stem.with_name(stem.name + ".json")]
    for tail in ("_positions", "_normals"):
        if stem.name.endswith(tail):
            cands.append(stem.with_name(stem.name[: -len(tail)] + ".json"))
    from ..io.projection import FORMAT

    for c in cands:
        if c.is_file():
            try:
                side = json.loads(c.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            if isinstance(side, dict) and side.get("format") == FORMAT:
                return c
    return None


def read_tif_layers(path):
    """A projection file → the projection's layers; another tif → one Image layer per channel.

    Warnings of the reading (no calibration: 1 µm assumed) become napari notifications.
    """
    from ._worker import run_step

    path = _one(path)
    side = projection_sidecar(path)
    if side is not None:
        from ..io.projection import read_projection
        from ._layers import projection_to_layer_tuples
        from ._map_layers import saved_map_tuples

        proj = read_projection(side)
        stem = side.with_suffix("").name
        # (the best-focus choice and the curvature / thickness maps saved beside it too)
        return projection_to_layer_tuples(proj, name=stem) + saved_map_tuples(proj, name=stem)
    from ._steps import load_volume_step

    tuples, _ = run_step(load_volume_step(path), notify=True)
    return tuples


def _one(path):
    if isinstance(path, (list, tuple)):
        path = path[0]
    return Path(os.fspath(path))


def find_projection(obj_path, mesh=None) -> Projection | None:
    """A projection saved beside an OBJ (``<stem>_projection.tif`` or ``<stem>.tif``), or None.

    Needs :func:`napari_tissue_cartography.io.read_projection`. A projection whose sidecar
    names another mesh (its hash) is ignored.
    """
    read_projection = getattr(ntc_io, "read_projection", None)
    if read_projection is None:
        try:
            from ..io.projection import read_projection
        except ImportError:
            return None
    obj_path = Path(obj_path)
    for cand in (obj_path.with_name(obj_path.stem + "_projection.tif"), obj_path.with_suffix(".tif")):
        if not cand.exists():
            continue
        try:
            proj = read_projection(cand)
        except Exception as exc:  # not a projection tif: not an error for the mesh reader
            warnings.warn(f"{cand.name}: not read as a projection ({exc})", stacklevel=2)
            continue
        h = (proj.metadata or {}).get("mesh_hash")
        if mesh is not None and h:
            from ..mesh import mesh_hash

            if h != mesh_hash(mesh):
                continue
        return proj
    return None


def read_mesh_layers(path):
    """Read a mesh file (OBJ, PLY, STL, OFF) as a Surface layer data tuple, with its texture
    when a projection of this mesh lies beside it."""
    from ..io.mesh import read_mesh

    path = _one(path)
    mesh = read_mesh(path)
    if not mesh.name:
        mesh.name = path.stem
    proj = find_projection(path, mesh) if mesh.has_uv else None
    if proj is not None:
        l0 = int(abs(proj.offsets).argmin())
        tex = projection_texture(proj, layer=l0)
        return [mesh_to_surface_tuple(mesh, path.stem, texture=tex, shading="none",
                                      metadata={PROJECTION_KEY: proj, "ntc_source": str(path)})]
    return [mesh_to_surface_tuple(mesh, path.stem, metadata={"ntc_source": str(path)})]


def read_h5_layers(path):
    """Read an ilastik export (one Image layer per class; a time-lapse export gives
    (T, Z, Y, X) layers with a time slider) or an h5 volume."""
    from ._steps import read_volume_file_tuples

    path = _one(path)
    tuples = read_volume_file_tuples(path)
    if len(tuples) == 1:
        tuples[0][1]["name"] = path.stem
    return tuples


#: the OBJ reader is the mesh reader (kept under its first name for scripts)
read_obj_layers = read_mesh_layers
