"""Edge-collapse decimation (libigl, or the optional fast_simplification)."""

from __future__ import annotations

import warnings

import numpy as np

from .._validate import as_int
from ..errors import ComputationError, InputError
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

    Raises
    ------
    InputError
        A target that is not an integer >= 4 (NaN included), an unknown method; for libigl's
        methods a mesh that is not edge-manifold or has a face folded back flat onto its neighbour
        (libigl's collapse loop does not terminate there: it grows until memory runs out).
    ComputationError
        A result with more faces than the input or non-finite vertices.
    """
    if isinstance(mesh, Mesh) and mesh.uv is not None:
        warnings.warn("decimate: the UV map is dropped (collapses do not keep seams)", stacklevel=2)
    return _decimate(mesh, target_faces, method=method, checked=False)


def _decimate(mesh: Mesh, target_faces, *, method="auto", checked: bool = False) -> Mesh:
    """:func:`decimate`; ``checked``: the caller (the builtin remesher) checked the mesh for
    libigl's collapse loop already."""
    target_faces = as_int(target_faces, "target_faces", lo=4, expected="an integer number of faces >= 4")
    if method not in ("auto", "igl", "qslim", "fast_simplification"):
        raise InputError(f"method: expected 'auto', 'igl', 'qslim' or 'fast_simplification', got {method!r}")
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

        if not checked:  # the builtin remesher checked its input once already
            _check_collapsible(v, f)
        fun = igl.decimate if method == "igl" else igl.qslim
        res = fun(v, np.asarray(f, dtype=np.int32, order="F"), int(target_faces))
        v2, f2 = res[0], res[1]
        out = Mesh(np.asarray(v2, dtype=np.float64), np.asarray(f2, dtype=np.int64), name=mesh.name)
    if out.n_faces > len(f) or not np.all(np.isfinite(out.vertices)):
        raise ComputationError(
            f"decimate: {method} returned {out.n_faces} faces for a target of {target_faces} "
            f"(input {len(f)}){'' if np.all(np.isfinite(out.vertices)) else ' with non-finite vertices'}"
        )
    # collapses keep the orientation; guard a closed mesh against a flipped result all the same
    closed = not _boundary_vertex_mask(len(v), f).any()
    if closed and signed_volume(v, f) * signed_volume(out.vertices, out.faces) < 0:
        out = Mesh(out.vertices, out.faces[:, ::-1], name=mesh.name)
    return out


# cos of the dihedral angle below which two faces sharing an edge count as folded back
# onto each other (about 177.4 degrees: a 180-degree crease, not a sharp but real fin)
FOLD_COS = -0.999


def _check_collapsible(v: np.ndarray, f: np.ndarray) -> None:
    """InputError unless libigl's collapse loop can run on the mesh: manifold edges and no
    face folded back flat over an edge."""
    from .._geometry import edge_keys, face_normals

    f = np.asarray(f, dtype=np.int64)
    n = len(v)
    he0, he1 = f.reshape(-1), f[:, [1, 2, 0]].reshape(-1)
    key = edge_keys(he0, he1, n)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    start = np.flatnonzero(np.concatenate([[True], ks[1:] != ks[:-1]]))
    cnt = np.diff(np.append(start, len(ks)))
    if (cnt > 2).any():
        k = ks[start[np.argmax(cnt > 2)]]
        raise InputError(
            f"mesh: libigl's decimation needs an edge-manifold mesh (edge ({k // n}, {k % n}) has > 2 faces)"
        )
    # (no vertex-manifold check: libigl's is_vertex_manifold costs more than the collapses)
    two = start[cnt == 2]
    fa, fb = order[two] // 3, order[two + 1] // 3
    nrm = face_normals(v, f)
    cos = np.einsum("ij,ij->i", nrm[fa], nrm[fb])
    bad = np.flatnonzero(cos < FOLD_COS)
    if len(bad):
        i = bad[0]
        raise InputError(
            f"mesh: {len(bad)} edge(s) where a face is folded back flat onto its neighbour (faces "
            f"{int(fa[i])} and {int(fb[i])}, {np.degrees(np.arccos(np.clip(cos[i], -1, 1))):.1f} degrees); "
            "libigl's decimation does not terminate there: remove or unfold those faces first"
        )
