"""Vector calculus on triangle meshes (linear finite elements) and on projections.

Fields live on mesh vertices (P1: linear inside each triangle). The operators are the
standard FEM ones, consistent with each other:

* :func:`surface_gradient`: per-face gradient of a P1 scalar (exact for a linear function on
  each face), averaged onto vertices weighted by face area, projected to the vertex tangent
  plane;
* :func:`surface_divergence`: the weak divergence ``div = M⁻¹ (-Gᵀ A F + boundary flux)``
  with the lumped (barycentric) mass matrix M: on a closed mesh ``Σ_i M_ii div_i = 0``
  exactly (Gauss), and it is the negative adjoint of the gradient;
* :func:`surface_curl`: the normal component of the curl, ``curl_n F = div(F × n)`` (the
  divergence of the field rotated by -90° in the tangent plane), so that a rigid rotation
  ``ω × x`` of a sphere gives ``2 ω·n̂`` and the planar field (-y, x) gives +2;
* :func:`tangent_normal_split`.

Fields measured on a projection (e.g. PIV velocities on the 2D movie) are pushed forward
to 3D with :func:`uv_field_to_3d` and moved onto the mesh with :func:`pixel_field_to_vertices`.

Units: a field in µm/time gives a divergence and curl in 1/time; the gradient of a scalar
``f`` is in [f]/µm.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp

from .mesh import boundary_edges
from .mesh import check_mesh as _check_mesh
from .measure import pixel_jacobian, uv_to_pixel, vertex_uv
from .measure._common import _bilinear, _positions_of
from .errors import InputError
from .types import Mesh

__all__ = [
    "tangent_normal_split",
    "gradient_operator",
    "surface_gradient",
    "surface_divergence",
    "surface_curl",
    "uv_field_to_3d",
    "pixel_field_to_vertices",
]

#: A field passed as tangent whose normal component is more than this fraction of its
#: magnitude (on average over the vertices) gets a warning.
TANGENT_TOLERANCE = 0.01


def _as_numbers(a, name: str) -> np.ndarray:
    try:
        f = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an array of numbers") from None
    return f


def _check_finite(f: np.ndarray, name: str, faces=None) -> None:
    """Refuse NaN / inf on the vertices the faces use (unreferenced vertices may hold NaN)."""
    bad_mask = ~np.isfinite(f)
    if faces is not None and bad_mask.any():
        used = np.zeros(len(f), bool)
        used[np.asarray(faces).ravel()] = True
        bad_mask &= used.reshape((-1,) + (1,) * (f.ndim - 1))
    if bad_mask.any():
        bad = np.argwhere(bad_mask)[0]
        raise InputError(f"{name}: non-finite value (NaN or inf) at index {tuple(bad.tolist())}")


def _vertex_field(mesh: Mesh, field, name: str = "field") -> np.ndarray:
    f = _as_numbers(field, name)
    if f.shape != (mesh.n_vertices, 3):
        raise InputError(
            f"{name}: expected a per-vertex 3D vector field of shape (V, 3) = ({mesh.n_vertices}, 3) "
            f"(Z, Y, X components), got {f.shape}"
        )
    _check_finite(f, name, mesh.faces)
    return f


def _normals(mesh: Mesh, normals=None) -> np.ndarray:
    if normals is None:
        return mesh.normals
    n = np.asarray(normals, dtype=np.float64)
    if n.shape != (mesh.n_vertices, 3):
        raise InputError(f"normals: expected shape ({mesh.n_vertices}, 3), got {n.shape}")
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)


def tangent_normal_split(mesh: Mesh, field, *, normals=None) -> tuple[np.ndarray, np.ndarray]:
    """Split a per-vertex 3D vector field into its tangential part and normal component.

    Parameters
    ----------
    mesh : Mesh
    field : (V, 3) array_like
        Per-vertex vectors, (Z, Y, X) components.
    normals : (V, 3) array_like, optional
        Unit normals to use (default ``mesh.normals``).

    Returns
    -------
    tangent : (V, 3)
        ``F - (F·n) n``.
    normal_component : (V,)
        ``F·n`` (signed, along the mesh's normals).
    """
    mesh = _check_mesh(mesh)
    f = _vertex_field(mesh, field)
    n = _normals(mesh, normals)
    fn = np.einsum("vk,vk->v", f, n)
    return f - fn[:, None] * n, fn


def _face_geometry(mesh: Mesh):
    v = mesh.vertices
    f = mesh.faces
    p = v[f]  # (F, 3, 3)
    cr = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    dbl = np.linalg.norm(cr, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        nf = cr / dbl[:, None]
    nf[~np.isfinite(nf)] = 0.0
    # ∇φ_k = n × e_k / (2A), e_k the edge opposite corner k, oriented counter-clockwise
    grads = np.empty((len(f), 3, 3))
    for k in range(3):
        e = p[:, (k + 2) % 3] - p[:, (k + 1) % 3]
        with np.errstate(invalid="ignore", divide="ignore"):
            grads[:, k] = np.cross(nf, e) / dbl[:, None]
    grads[dbl == 0] = 0.0
    if not np.any(dbl > 0):
        # every derivative would be 0/0: refuse instead of returning NaN or zeros silently
        raise InputError(
            f"mesh: every one of its {len(f)} face(s) is degenerate (zero area); surface derivatives "
            "are undefined"
        )
    return 0.5 * dbl, nf, grads


def gradient_operator(mesh: Mesh) -> sp.csr_matrix:
    """Sparse (3F, V) per-face gradient of P1 functions: rows ``d*F + f`` hold component d.

    The same layout as ``igl.grad``; ``(G @ values).reshape(3, F).T`` is the (F, 3) gradient.
    Built from the per-corner gradients that the weak divergence needs as well (equal to
    ``igl.grad`` to 1e-16, tested; degenerate faces get zero rows where libigl gives NaN).
    """
    mesh = _check_mesh(mesh)
    _, _, grads = _face_geometry(mesh)
    nf = mesh.n_faces
    rows = (np.arange(3)[:, None, None] * nf + np.arange(nf)[None, :, None]) * np.ones((1, 1, 3), int)
    cols = np.broadcast_to(mesh.faces[None], (3, nf, 3))
    vals = np.moveaxis(grads, 2, 0)  # (3 components, F, 3 corners)
    return sp.csr_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * nf, mesh.n_vertices))


def _lumped_mass(mesh: Mesh, area: np.ndarray) -> np.ndarray:
    """Barycentric vertex areas (libigl's lumped mass matrix diagonal) from the face areas."""
    return np.bincount(mesh.faces.ravel(), weights=np.repeat(area / 3.0, 3), minlength=mesh.n_vertices)


def surface_gradient(mesh: Mesh, values, *, normals=None) -> np.ndarray:
    """Tangential gradient of a per-vertex scalar, (V, 3), [values]/µm.

    The gradient of the linear interpolant on each face (exact for a function linear on the
    face), averaged onto the vertices weighted by face area, and projected onto the tangent
    plane of each vertex (``normals``, default ``mesh.normals``). For ``f = a·x`` on a smooth
    surface the result converges to ``a - (a·n) n``.

    Parameters
    ----------
    mesh : Mesh
    values : (V,) array_like
    normals : (V, 3) array_like, optional

    Returns
    -------
    (V, 3) array, (Z, Y, X) components. Unreferenced vertices get 0.
    """
    mesh = _check_mesh(mesh)
    f = _as_numbers(values, "values")
    if f.shape != (mesh.n_vertices,):
        raise InputError(f"values: expected one scalar per vertex, shape ({mesh.n_vertices},), got {f.shape}")
    _check_finite(f, "values", mesh.faces)
    area, _, grads = _face_geometry(mesh)
    gf = np.einsum("fkd,fk->fd", grads, f[mesh.faces])  # (F, 3)
    idx = mesh.faces.ravel()
    w = np.repeat(area, 3)
    num = np.stack([np.bincount(idx, weights=w * np.repeat(gf[:, d], 3), minlength=mesh.n_vertices) for d in range(3)], 1)
    den = np.bincount(idx, weights=w, minlength=mesh.n_vertices)
    g = np.divide(num, den[:, None], out=np.zeros_like(num), where=den[:, None] > 0)
    n = _normals(mesh, normals)
    return g - np.einsum("vk,vk->v", g, n)[:, None] * n


def _warn_if_not_tangent(mesh: Mesh, f: np.ndarray, normals, what: str):
    n = _normals(mesh, normals)
    mag = np.linalg.norm(f, axis=1)
    if not np.any(mag > 0):
        return
    rel = np.abs(np.einsum("vk,vk->v", f, n)).mean() / mag.mean()
    if rel > TANGENT_TOLERANCE:
        warnings.warn(
            f"{what}: the field is not tangent to the surface (its normal component is {100 * rel:.1f} % "
            f"of its magnitude on average, tolerance {100 * TANGENT_TOLERANCE:.0f} %); the result is that of "
            "its tangential part only. Split it with tangent_normal_split(mesh, field) first.",
            stacklevel=3,
        )


def _weak_divergence(mesh: Mesh, f: np.ndarray, rotate: bool, normals=None) -> np.ndarray:
    """M⁻¹ (-Σ_f A_f F_f·∇φ_i + ∮ φ_i F·ν); ``rotate``: use F × n_f instead of F.

    ∇φ_i and the conormal ν do not depend on the faces' winding; for the rotation the face
    normals are oriented like the vertex normals (``normals``, default ``mesh.normals``), so
    the sign of the curl follows the mesh's normals even where the winding is inward.
    """
    area, nf, grads = _face_geometry(mesh)
    ff = f[mesh.faces].mean(axis=1)  # (F, 3): the P1 field's mean over the face
    if rotate:
        vn = _normals(mesh, normals)
        side = np.einsum("fkd,fd->f", vn[mesh.faces], nf)
        n_rot = np.where((side < 0)[:, None], -nf, nf)
        ff = np.cross(ff, n_rot)
    contrib = -area[:, None] * np.einsum("fkd,fd->fk", grads, ff)  # (F, 3 corners)
    out = np.bincount(mesh.faces.ravel(), weights=contrib.ravel(), minlength=mesh.n_vertices)
    oriented, bf = boundary_edges(mesh.faces, return_faces=True)
    if len(oriented):
        pa = mesh.vertices[oriented[:, 0]]
        pb = mesh.vertices[oriented[:, 1]]
        # (b - a) × n has length |b - a| and points out of the face: ν·ℓ
        nu_l = np.cross(pb - pa, nf[bf])
        fa = f[oriented[:, 0]]
        fb = f[oriented[:, 1]]
        if rotate:
            fa = np.cross(fa, n_rot[bf])
            fb = np.cross(fb, n_rot[bf])
        # ∫ φ_a F·ν over the edge with F linear: ℓ (2 F_a + F_b)/6 · ν
        ca = np.einsum("ek,ek->e", (2 * fa + fb) / 6.0, nu_l)
        cb = np.einsum("ek,ek->e", (fa + 2 * fb) / 6.0, nu_l)
        out += np.bincount(oriented[:, 0], weights=ca, minlength=mesh.n_vertices)
        out += np.bincount(oriented[:, 1], weights=cb, minlength=mesh.n_vertices)
    m = _lumped_mass(mesh, area)
    return np.divide(out, m, out=np.full_like(out, np.nan), where=m > 0)


def surface_divergence(mesh: Mesh, field, *, normals=None, check_tangent: bool = True) -> np.ndarray:
    """Surface divergence of a per-vertex tangent vector field, (V,), 1/time for µm/time.

    The weak (finite-element) divergence with a lumped mass matrix,
    ``div_i = (1/M_ii) (-Σ_faces A_f F̄_f · ∇φ_i + ∮ φ_i F·ν ds)``, F̄_f the mean of the field
    over face f and ν the outward conormal on boundary edges (open meshes). Only the part
    of the field in each face's plane enters: a field with a normal component is treated as
    its tangential part (a warning says so when that part exceeds 1 %).

    Parameters
    ----------
    mesh : Mesh
    field : (V, 3) array_like
        Per-vertex vectors (Z, Y, X components), µm/time for a velocity.
    normals : (V, 3), optional
        Unit normals for the tangency check (default ``mesh.normals``).
    check_tangent : bool
        Warn when the field has a significant normal component.

    Returns
    -------
    (V,) float64; NaN at unreferenced vertices.
    """
    mesh = _check_mesh(mesh)
    f = _vertex_field(mesh, field)
    if check_tangent:
        _warn_if_not_tangent(mesh, f, normals, "surface_divergence")
    return _weak_divergence(mesh, f, rotate=False)


def surface_curl(mesh: Mesh, field, *, normals=None, check_tangent: bool = True) -> np.ndarray:
    """Normal component of the curl of a per-vertex tangent field, (V,), 1/time for µm/time.

    ``curl_n F = n · (∇ × F) = div(F × n)``, computed as the weak divergence of the field
    rotated in each face's plane (see :func:`surface_divergence`); positive for a
    counter-clockwise circulation seen from the side the normals point to (``normals``,
    default ``mesh.normals``: the file's ``vn`` when it has them, else from the winding). A rigid rotation
    ``F = ω × x`` of a sphere with outward normals gives ``2 ω·n̂``.

    Parameters and returns as :func:`surface_divergence`.
    """
    mesh = _check_mesh(mesh)
    f = _vertex_field(mesh, field)
    if check_tangent:
        _warn_if_not_tangent(mesh, f, normals, "surface_curl")
    return _weak_divergence(mesh, f, rotate=True, normals=normals)


def uv_field_to_3d(projection, field_uv, *, order: str = "rc", mesh: Mesh | None = None) -> np.ndarray:
    """Push a 2D vector field on a projection's grid forward to 3D vectors on the surface.

    ``v3d = ∂P/∂i · d_row + ∂P/∂j · d_col`` with the Jacobian of :func:`~.measure.pixel_jacobian`.

    Parameters
    ----------
    projection : Projection or (3, H, W) positions
    field_uv : (2, H, W) array_like
        The displacement per frame (or velocity) in pixels per time unit. With
        ``order="rc"`` (default) the components are (d_row, d_col): rows down, columns right,
        the axis order of the image array (and of napari vectors on it). With ``order="xy"``
        they are (d_x, d_y) = (d_col, -d_row): x right, y up, i.e. along u and v (the
        convention of most PIV software that reports y up; give ``order="xy_down"`` for
        (d_col, d_row) with y down).
    mesh : Mesh, optional
        Exact per-face Jacobian of the UV map (see :func:`~.measure.pixel_jacobian`).

    Returns
    -------
    (3, H, W) float64, µm per time unit, (Z, Y, X) components, tangent to the surface; NaN
    outside the layout.
    """
    pos, grid = _positions_of(projection)
    fld = np.asarray(field_uv, dtype=np.float64)
    if fld.shape != (2,) + pos.shape[1:]:
        raise InputError(
            f"field_uv: expected shape (2, H, W) = (2, {pos.shape[1]}, {pos.shape[2]}) pixels/time, got {fld.shape}"
        )
    if order == "rc":
        dr, dc = fld[0], fld[1]
    elif order == "xy":
        dc, dr = fld[0], -fld[1]
    elif order == "xy_down":
        dc, dr = fld[0], fld[1]
    else:
        raise InputError(f"order: expected 'rc', 'xy' or 'xy_down', got {order!r}")
    jac = pixel_jacobian(pos, mesh=mesh, grid=grid)
    return jac[0] * dr[None] + jac[1] * dc[None]


def pixel_field_to_vertices(mesh: Mesh, projection, field) -> np.ndarray:
    """Sample a field given on a projection's grid at each mesh vertex (its UV pixel).

    Parameters
    ----------
    mesh : Mesh
        With a UV map (the projection's mesh, or one with the same UV layout).
    projection : Projection or (3, H, W) positions
        Gives the grid (shape and convention).
    field : (K, H, W) or (H, W) array_like
        E.g. the (3, H, W) output of :func:`uv_field_to_3d`.

    Returns
    -------
    (V, K) (or (V,) for an (H, W) field): bilinear interpolation at each vertex's UV, NaN
    pixels left out; NaN where no value is near.
    """
    pos, grid = _positions_of(projection)
    h, w = pos.shape[1:]
    fld = np.asarray(field, dtype=np.float64)
    scalar = fld.ndim == 2
    if scalar:
        fld = fld[None]
    if fld.ndim != 3 or fld.shape[1:] != (h, w):
        raise InputError(f"field: expected shape (K, {h}, {w}) or ({h}, {w}) on the projection's grid, got {fld.shape}")
    uv = vertex_uv(mesh)
    ok = np.isfinite(uv[:, 0])
    out = np.full((mesh.n_vertices, fld.shape[0]), np.nan)
    out[ok] = _bilinear(fld, uv_to_pixel(uv[ok], (h, w), grid))
    return out[:, 0] if scalar else out
