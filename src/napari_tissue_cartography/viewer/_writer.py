"""napari writers: Surface layer → OBJ (UV kept), projection Image layer → tif (+ sidecar).

Both are npe2 single-layer writers ``(path, data, attributes) -> [paths]``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .. import io as ntc_io
from ..errors import InputError
from ..types import Mesh, Projection
from ._layers import MESH_KEY, NEW_TO_OLD_KEY, PROJECTION_KEY

__all__ = ["write_surface_obj", "write_projection_tif", "mesh_from_surface_data"]


def mesh_from_surface_data(data, attributes: dict) -> Mesh:
    """The Mesh to write for a Surface layer's data and attributes.

    ``metadata["ntc_mesh"]`` (UV map, file normals, polygons) when its geometry matches the
    data (directly or through the seam split of a textured layer); otherwise a plain mesh of
    the layer's vertices and faces (with the layer's ``texcoords`` as UVs if it has them).
    """
    verts = np.asarray(data[0], dtype=np.float64)
    faces = np.asarray(data[1], dtype=np.int64)
    if verts.ndim != 2 or verts.shape[1] != 3:
        raise InputError(f"OBJ writer: expected (V, 3) vertices, got {verts.shape}")
    scale = np.asarray(attributes.get("scale", (1, 1, 1)), float)[-3:]
    translate = np.asarray(attributes.get("translate", (0, 0, 0)), float)[-3:]
    if not (np.allclose(scale, 1) and np.allclose(translate, 0)):
        verts = verts * scale + translate
    meta = attributes.get("metadata") or {}
    mesh = meta.get(MESH_KEY)
    if isinstance(mesh, Mesh):
        n2o = meta.get(NEW_TO_OLD_KEY)
        if n2o is None:
            if verts.shape == mesh.vertices.shape and faces.shape == mesh.faces.shape \
                    and np.array_equal(faces, mesh.faces) and np.allclose(verts, mesh.vertices, atol=1e-4):
                return mesh
        else:
            n2o = np.asarray(n2o)
            if len(n2o) == len(verts) and faces.shape == mesh.faces.shape \
                    and np.array_equal(n2o[faces], mesh.faces) and np.allclose(verts, mesh.vertices[n2o], atol=1e-4):
                return mesh
    tc = attributes.get("texcoords")
    name = attributes.get("name")
    if tc is not None and len(tc) == len(verts):
        return Mesh(verts, faces, uv=np.asarray(tc, float), name=name)
    return Mesh(verts, faces, name=name)


def write_surface_obj(path: str, data, attributes: dict) -> list[str]:
    """Write a Surface layer as a Wavefront OBJ (UV map and normals kept when known)."""
    path = Path(os.fspath(path))
    if path.suffix.lower() != ".obj":
        path = path.with_suffix(".obj")
    mesh = mesh_from_surface_data(data, attributes)
    # napari asks before overwriting in its save dialog
    ntc_io.write_obj(mesh, path, overwrite=True)
    return [str(path)]


def write_projection_tif(path: str, data, attributes: dict) -> list[str]:
    """Write the Projection an Image layer carries (``metadata["ntc_projection"]``) with
    :func:`napari_tissue_cartography.write_projection` (ImageJ tif, µm calibration, sidecar)."""
    meta = attributes.get("metadata") or {}
    proj = meta.get(PROJECTION_KEY)
    if not isinstance(proj, Projection):
        raise InputError(
            f"projection writer: layer {attributes.get('name')!r} carries no projection "
            f"(metadata['{PROJECTION_KEY}']); save a layer made by the project widget"
        )
    path = Path(os.fspath(path))
    if path.suffix.lower() not in (".tif", ".tiff"):
        path = path.with_suffix(".tif")
    res = ntc_io.write_projection(proj, path, overwrite=True)
    if isinstance(res, dict) and res:
        return [str(p) for p in res.values()]
    if isinstance(res, (list, tuple)) and res:
        return [str(p) for p in res]
    return [str(path)]
