"""The target surface query structure and the checks every transfer entry point shares."""

from __future__ import annotations

import math

import igl
import numpy as np

from .._geometry import compact_faces, face_normals
from ..errors import InputError
from ..types import Mesh


def _check_mesh(mesh, name: str) -> Mesh:
    """Refuse what cannot be transferred: not a Mesh, no faces, out-of-range or malformed faces,
    non-finite or zero-extent vertices (the attributes of a Mesh can be reassigned after it was
    built, so they are checked again here, cheaply, before any allocation)."""
    if not isinstance(mesh, Mesh):
        raise InputError(f"{name}: expected a napari_tissue_cartography.Mesh, got {type(mesh).__name__}")
    v = np.asarray(mesh.vertices)
    f = np.asarray(mesh.faces)
    if v.ndim != 2 or v.shape[1:] != (3,):
        raise InputError(f"{name}: vertices must be (V, 3), got shape {v.shape}")
    if f.ndim != 2 or f.shape[1:] != (3,) or not np.issubdtype(f.dtype, np.integer):
        raise InputError(f"{name}: faces must be an integer (F, 3) array, got shape {f.shape} {f.dtype}")
    if len(f) == 0 or len(v) < 3:
        raise InputError(f"{name}: the mesh is empty ({len(v)} vertices, {len(f)} faces)")
    lo, hi = int(f.min()), int(f.max())
    if lo < 0 or hi >= len(v):
        raise InputError(
            f"{name}: faces index vertices {lo}..{hi}, out of range for {len(v)} vertices"
        )
    if not np.isfinite(v).all():
        raise InputError(f"{name}: the vertices contain NaN or infinite coordinates")
    if not np.ptp(v, axis=0).max() > 0:
        raise InputError(f"{name}: the mesh has zero extent (all vertices at one point)")
    return mesh


def _check_count(value, name: str, minimum: int = 1) -> int:
    """An integer parameter >= ``minimum`` (bool refused: ``True`` is not a count)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise InputError(f"{name}: expected an integer >= {minimum}, got {value}")
    return int(value)


def _check_real(value, name: str, *, positive: bool = False, allow_none: bool = False):
    """A finite real parameter (optionally > 0); NaN and infinity are refused by name."""
    if value is None and allow_none:
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a real number, got {value!r}") from None
    if not math.isfinite(x):
        raise InputError(f"{name}: expected a finite number, got {value!r}")
    if positive and not x > 0:
        raise InputError(f"{name}: expected a number > 0, got {value!r}")
    return x


def _referenced(f, n) -> np.ndarray:
    """Indices of the vertices that some face uses (OBJ files may hold loose vertices)."""
    return compact_faces(f, n)[0]


def _mean_edge(v, f) -> float:
    """Mean edge length (µm) over the unique edges of the faces (libigl)."""
    return float(
        igl.avg_edge_length(np.ascontiguousarray(v, dtype=np.float64), np.ascontiguousarray(f, dtype=np.int64))
    )


class _Surface:
    """A target surface with a closest-point query structure (libigl AABB, 3D only)."""

    def __init__(self, vertices, faces):
        self.V = np.ascontiguousarray(vertices, dtype=np.float64)
        self.F = np.ascontiguousarray(faces, dtype=np.int64)
        if self.V.ndim != 2 or self.V.shape[1] != 3:  # igl.AABB aborts the interpreter on 2D points
            raise InputError(f"vertices: the AABB needs (V, 3) points, got shape {self.V.shape}")
        self.tree = igl.AABB()
        self.tree.init(self.V, self.F)
        self._fn = None
        self._raw = None

    @property
    def raw_normals(self):
        """(F, 3) face normals of length twice the face area."""
        if self._raw is None:
            self._raw = face_normals(self.V, self.F, normalize=False)
        return self._raw

    @property
    def face_normals(self):
        """(F, 3) unit face normals (zero for degenerate faces)."""
        if self._fn is None:
            n = self.raw_normals
            ln = np.linalg.norm(n, axis=1, keepdims=True)
            self._fn = np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)
        return self._fn

    def closest(self, P):
        """Squared distances, face indices and closest points of ``P`` (N, 3)."""
        P = np.ascontiguousarray(P, dtype=np.float64)
        d2, I, C = self.tree.squared_distance(self.V, self.F, P)
        return d2, I, C

    def barycentric(self, C, I):
        F = self.F[I]
        return igl.barycentric_coordinates(
            np.ascontiguousarray(C), self.V[F[:, 0]], self.V[F[:, 1]], self.V[F[:, 2]]
        )
