"""Surface curvature and tissue thickness, per vertex.

* :func:`curvature`: mean, Gaussian and principal curvatures (1/µm) by libigl's quadric fit
  (``igl.principal_curvature``: a height field fitted over a neighbourhood of each vertex, in
  the frame of its normal). Signs follow the mesh's orientation: with outward normals (the
  package's meshes) a sphere has positive mean curvature, a saddle negative Gaussian curvature.
* :func:`thickness`: distance from each vertex of one surface (e.g. apical) to the closest
  point of another (basal), µm.

For images, map any per-vertex field onto the UV grid of a projection with
:func:`~napari_tissue_cartography.vertex_field_to_uv`.
"""

from __future__ import annotations

import numpy as np

from ._validate import as_int
from .errors import ComputationError, InputError
from .mesh import check_mesh
from .types import Mesh

__all__ = ["curvature", "thickness"]


def curvature(mesh: Mesh, *, radius: int = 3) -> dict:
    """Per-vertex mean, Gaussian and principal curvatures, 1/µm.

    Parameters
    ----------
    mesh : Mesh
        µm (Z, Y, X), closed or open (boundary vertices get a one-sided fit).
    radius : int, default 3
        Neighbourhood of the quadric fit (libigl's ``radius``, in rings of neighbours). Small
        radii are accurate on smooth, fine meshes (a sphere of 13 edge lengths radius:
        +0.5 % at 2, +1 % at 3, +2.6 % at 5); larger radii average out the staircase noise of
        raw marching-cubes meshes (smooth them first, :func:`smooth_taubin`).

    Returns
    -------
    dict of (V,) float64
        ``"mean"`` (k1 + k2) / 2, ``"gaussian"`` k1 k2, ``"k1"`` ≥ ``"k2"`` the principal
        curvatures, and ``"dir1"`` / ``"dir2"`` (V, 3) their unit directions (Z, Y, X).
        Positive along a direction that bends away from the normal (a sphere with outward
        normals: mean = 1/R, Gaussian = 1/R²; a cylinder of radius r: 1/(2r) and 0).

    Raises
    ------
    InputError
        Not a Mesh, no faces, ``radius`` not a positive integer, a mesh with unreferenced or
        degenerate parts libigl cannot fit.
    ComputationError
        libigl failed or returned non-finite curvatures.
    """
    import igl

    mesh = check_mesh(mesh)
    rad = as_int(radius, "radius", lo=1, hi=50, expected="a positive integer number of rings")
    V = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    F = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    used = np.zeros(len(V), bool)
    used[F.ravel()] = True
    if not used.all():
        raise InputError(
            f"mesh: {int((~used).sum())} vertices belong to no face; remove them first "
            "(remove_unreferenced_vertices)"
        )
    try:
        pd1, pd2, pv1, pv2 = igl.principal_curvature(V, F, rad)[:4]
    except (RuntimeError, ValueError) as e:
        raise ComputationError(f"curvature: libigl's principal_curvature failed ({e})") from e
    pv1 = np.asarray(pv1, dtype=np.float64).reshape(-1)
    pv2 = np.asarray(pv2, dtype=np.float64).reshape(-1)
    if not (np.all(np.isfinite(pv1)) and np.all(np.isfinite(pv2))):
        bad = int(np.count_nonzero(~(np.isfinite(pv1) & np.isfinite(pv2))))
        raise ComputationError(
            f"curvature: {bad} vertices got non-finite curvature (degenerate faces or isolated "
            "pieces smaller than the fit); clean the mesh (remove_small_components, remesh_isotropic)"
        )
    swap = pv2 > pv1
    k1 = np.where(swap, pv2, pv1)
    k2 = np.where(swap, pv1, pv2)
    d1 = np.where(swap[:, None], pd2, pd1)
    d2 = np.where(swap[:, None], pd1, pd2)
    return {"mean": 0.5 * (k1 + k2), "gaussian": k1 * k2, "k1": k1, "k2": k2, "dir1": d1, "dir2": d2}


def thickness(inner: Mesh, outer: Mesh) -> np.ndarray:
    """Distance from each vertex of ``inner`` to the closest point of ``outer``, µm.

    For a tissue layer between two surfaces (apical and basal): the local thickness seen from
    the first surface. The closest point (not the intersection along the normal), so it is
    defined everywhere and never larger than the distance along the normal; where the second
    surface does not cover the first (an open sheet ending early) it measures to that
    surface's rim.

    Parameters
    ----------
    inner, outer : Mesh
        µm (Z, Y, X). ``inner``'s vertices are measured; ``outer``'s triangles are the target.

    Returns
    -------
    (V_inner,) float64
        µm. Map it onto a projection with ``vertex_field_to_uv(inner, thickness(...), size)``.
    """
    import igl

    inner = check_mesh(inner, "inner")
    outer = check_mesh(outer, "outer")
    P = np.ascontiguousarray(inner.vertices, dtype=np.float64)
    V = np.ascontiguousarray(outer.vertices, dtype=np.float64)  # (N, 3): never 2D into igl
    F = np.ascontiguousarray(outer.faces, dtype=np.int64)
    d2 = igl.point_mesh_squared_distance(P, V, F)[0]
    d = np.sqrt(np.maximum(np.asarray(d2, dtype=np.float64).reshape(-1), 0.0))
    if not np.all(np.isfinite(d)):
        raise ComputationError("thickness: libigl returned non-finite distances")
    return d
