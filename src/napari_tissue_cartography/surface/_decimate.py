"""Edge-collapse decimation (libigl, or the optional fast_simplification)."""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import InputError
from ..mesh import remove_unreferenced_vertices, signed_volume
from ..types import Mesh
from ._cleanup import _boundary_vertex_mask


def _have(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None


def decimate(mesh: Mesh, target_faces: int, *, method="auto") -> Mesh:
    """Reduce a triangle mesh to about ``target_faces`` faces by edge collapses.

    Parameters
    ----------
    mesh : Mesh
        Edge-manifold triangle mesh. UVs are dropped (with a warning).
    target_faces : int
    method : {"auto", "igl", "qslim", "fast_simplification"}
        ``"igl"``: libigl's shortest-edge collapse to the midpoint (keeps triangles regular);
        ``"qslim"``: libigl's quadric error collapse (keeps shape, triangles less regular);
        ``"fast_simplification"``: the optional package's quadric simplification (fastest).
        ``"auto"``: fast_simplification when installed, else "igl".

    Returns
    -------
    Mesh
        Oriented like the input.
    """
    target_faces = int(target_faces)
    if target_faces < 4:
        raise InputError(f"target_faces: expected at least 4, got {target_faces}")
    if mesh.uv is not None:
        warnings.warn("decimate: the UV map is dropped (collapses do not keep seams)", stacklevel=2)
    if target_faces >= mesh.n_faces:
        return Mesh(mesh.vertices, mesh.faces, name=mesh.name)
    if method == "auto":
        method = "fast_simplification" if _have("fast_simplification") else "igl"
    v, f = mesh.vertices, mesh.faces
    if method == "fast_simplification":
        import fast_simplification

        v2, f2 = fast_simplification.simplify(
            v.astype(np.float32), f.astype(np.int32), target_reduction=1.0 - target_faces / len(f)
        )
        out = Mesh(np.asarray(v2, dtype=np.float64), np.asarray(f2, dtype=np.int64), name=mesh.name)
        out = remove_unreferenced_vertices(out)[0]
    elif method in ("igl", "qslim"):
        import igl

        if not igl.is_edge_manifold(f)[0]:
            raise InputError("mesh: libigl's decimation needs an edge-manifold mesh (an edge with > 2 faces found)")
        fun = igl.decimate if method == "igl" else igl.qslim
        res = fun(v, np.asarray(f, dtype=np.int32, order="F"), int(target_faces))
        v2, f2 = res[0], res[1]
        out = Mesh(np.asarray(v2, dtype=np.float64), np.asarray(f2, dtype=np.int64), name=mesh.name)
    else:
        raise InputError(f"method: expected 'auto', 'igl', 'qslim' or 'fast_simplification', got {method!r}")
    # collapses keep the orientation; guard a closed mesh against a flipped result all the same
    closed = not _boundary_vertex_mask(len(v), f).any()
    if closed and signed_volume(v, f) * signed_volume(out.vertices, out.faces) < 0:
        out = Mesh(out.vertices, out.faces[:, ::-1], name=mesh.name)
    return out
