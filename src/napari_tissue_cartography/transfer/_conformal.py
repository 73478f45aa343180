"""Conformal transfer: both surfaces mapped to a common domain (disk or sphere) and aligned by
the best Möbius transformation."""

from __future__ import annotations

import math

import igl
import numpy as np
from scipy.optimize import least_squares

from .._geometry import topology, vertex_areas
from ..errors import ComputationError, InputError
from ._rigid import _rotvec, _similarity
from ._target import _referenced, _Surface


def _genus0_loops(f, n_vertices, name):
    """The boundary loops of a genus-0 surface (disk, tube, sphere); InputError otherwise."""
    topo = topology(f, n_vertices)
    loops = topo["boundary_loops"]
    genus2 = 2 * topo["n_components"] - topo["euler"] - len(loops)
    if not topo["edge_manifold"] or topo["n_components"] != 1 or genus2 != 0:
        raise InputError(
            f"{name}: conformal transfer needs a connected genus-0 surface (a disk, a tube or a closed "
            f"sphere-like surface); this one has Euler characteristic {topo['euler']}, {len(loops)} boundary "
            f"loops and {topo['n_components']} component(s) (genus {genus2 / 2:g}); use method='shrinkwrap'"
        )
    return loops


def _cap_holes(v, f, loops):
    """Close each boundary loop with a fan around its centroid; returns new v, f and #real faces."""
    v = [v]
    f = [f]
    n = len(v[0])
    for loop in loops:
        c = v[0][loop].mean(0)
        v.append(c[None])
        a = loop
        b = np.roll(loop, -1)
        # boundary edge a->b belongs to an existing face; the cap uses it as b->a
        f.append(np.stack([b, a, np.full(len(a), n)], 1))
        n += 1
    return np.concatenate(v), np.concatenate(f)


def _sphere_map(v, f, max_iter=40, dt=0.5, roundness=0.02):
    """Conformal map of a closed genus-0 mesh to the unit sphere.

    Conformalized mean curvature flow (Kazhdan, Solomon & Ben-Chen 2012): implicit steps
    ``(M - dt L₀) x' = M x`` with the cotangent Laplacian ``L₀`` of the *input* frozen, area
    renormalised to 4π, until the surface is round (relative spread of the radii below
    ``roundness``), then radial projection. Mean angle error about 0.6° on an ellipsoid.
    """
    from scipy.sparse.linalg import splu

    a = vertex_areas(v, f)
    A = a.sum()
    x = (v - (a @ v) / A) * math.sqrt(4 * math.pi / A)
    L = igl.cotmatrix(x, f)
    for _ in range(max_iter):
        M = igl.massmatrix(x, f, igl.MASSMATRIX_TYPE_BARYCENTRIC)
        try:
            x = splu((M - dt * L).tocsc()).solve(M @ x)
        except RuntimeError as e:  # scipy: "Factor is exactly singular"
            raise ComputationError(f"conformal transfer: the mean-curvature flow step is singular ({e})") from e
        if not np.isfinite(x).all():
            raise ComputationError("conformal transfer: the mean-curvature flow diverged (non-finite positions)")
        a = vertex_areas(x, f)
        A = a.sum()
        x = (x - (a @ x) / A) * math.sqrt(4 * math.pi / A)
        r = np.linalg.norm(x, axis=1)
        if r.std() < roundness * r.mean():
            break
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def _mobius_ball(x, c):
    """Hyperbolic translation of the unit sphere moving the point ``c`` of the ball to 0."""
    c = np.asarray(c, float)
    cc = c @ c
    d = x - c
    return (1 - cc) * d / (d * d).sum(1, keepdims=True) - c


def _mobius_center(s, w, n_iter=200, tol=1e-8):
    """Möbius-normalise a spherical map so that the weighted centroid is the origin.

    The weights are the 3D vertex areas, so the result is canonical up to a rotation (the
    push-forward of the surface's area measure is centred), whatever the triangulation.
    """
    w = w / w.sum()
    for _ in range(n_iter):
        mu = w @ s
        nm = np.linalg.norm(mu)
        if nm < tol:
            break
        c = mu * min(0.5, 0.5 / max(nm, 1e-12))  # damped step, stays inside the ball
        s = _mobius_ball(s, c)
        s /= np.linalg.norm(s, axis=1, keepdims=True)
    return s


def _least_squares(res, p0, what):
    """Levenberg-Marquardt fit; a failed or non-finite solution is a ComputationError."""
    try:
        sol = least_squares(res, p0, method="lm", max_nfev=200)
    except (ValueError, np.linalg.LinAlgError) as e:  # non-finite residuals at the start
        raise ComputationError(f"conformal transfer: the {what} failed ({e})") from e
    if sol.status < 0 or not np.isfinite(sol.x).all():
        raise ComputationError(f"conformal transfer: the {what} failed ({sol.message})")
    return sol


def _fit_sphere_mobius(sr, st, w):
    """Best Möbius transform x ↦ R φ_c(x) of the sphere taking ``sr`` onto ``st`` (weighted)."""
    R0, _, _ = _similarity(sr, st, w, scale=False)
    sw = np.sqrt(w / w.sum())

    def apply(p, pts):
        c = np.tanh(np.linalg.norm(p[3:])) * p[3:] / max(np.linalg.norm(p[3:]), 1e-15)
        y = _mobius_ball(pts, c) if np.linalg.norm(c) > 0 else pts
        y /= np.linalg.norm(y, axis=1, keepdims=True)
        return y @ (_rotvec(p[:3]) @ R0).T

    def res(p):
        return ((apply(p, sr) - st) * sw[:, None]).ravel()

    sol = _least_squares(res, np.zeros(6), "sphere Möbius fit")
    return lambda pts: apply(sol.x, pts)


def _fit_disk_mobius(zr, zt, w):
    """Best disk automorphism z ↦ e^{iθ} (z - a) / (1 - ā z) taking ``zr`` onto ``zt``."""
    sw = np.sqrt(w / w.sum())
    th0 = np.angle(np.sum(w * zt * np.conj(zr)))

    def apply(p, z):
        a = p[1] + 1j * p[2]
        r = abs(a)
        if r > 0:
            a = a / r * math.tanh(r)
        return np.exp(1j * p[0]) * (z - a) / (1 - np.conj(a) * z)

    def res(p):
        d = (apply(p, zr) - zt) * sw
        return np.concatenate([d.real, d.imag])

    sol = _least_squares(res, np.array([th0, 0.0, 0.0]), "disk Möbius fit")
    return lambda z: apply(sol.x, z)


def _conformal(x0, ref_faces, tgt: _Surface, n_corr=4000, seed=0):
    """Carry the (rigidly aligned) reference ``x0`` onto the target through a conformal map."""
    # the conformal maps need every vertex in a face (libigl's mass matrix drops trailing
    # loose vertices): map the used vertices, put loose ones at their closest target point
    ur = _referenced(ref_faces, len(x0))
    if len(ur) < len(x0):
        remap = np.full(len(x0), -1, dtype=np.int64)
        remap[ur] = np.arange(len(ur))
        x = tgt.closest(x0)[2]
        x[ur] = _conformal(x0[ur], remap[ref_faces], tgt, n_corr=n_corr, seed=seed)
        return x
    ut = _referenced(tgt.F, len(tgt.V))
    if len(ut) < len(tgt.V):
        remap = np.full(len(tgt.V), -1, dtype=np.int64)
        remap[ut] = np.arange(len(ut))
        tgt = _Surface(tgt.V[ut], remap[tgt.F])
    rng = np.random.default_rng(seed)
    loops_r = _genus0_loops(ref_faces, len(x0), "reference")
    loops_t = _genus0_loops(tgt.F, len(tgt.V), "target")
    if len(loops_r) != len(loops_t):
        raise InputError(
            f"target: conformal transfer needs the same topology on both surfaces; the reference has "
            f"{len(loops_r)} boundary loops, the target {len(loops_t)}"
        )
    # correspondences from the rigid alignment: reference vertex -> closest target point
    nr = len(x0)
    idx = rng.choice(nr, min(n_corr, nr), replace=False)
    _, I, C = tgt.closest(x0[idx])
    B = tgt.barycentric(C, I)
    w = vertex_areas(x0, ref_faces)[idx]
    if len(loops_r) == 1:
        # disk: harmonic map onto the unit disk, aligned by a disk automorphism
        def disk(v, f, loop):
            bnd = igl.map_vertices_to_circle(v, loop)
            z = igl.harmonic(v, f, loop, bnd, 1)
            return z[:, 0] + 1j * z[:, 1]

        zr = disk(x0, ref_faces, loops_r[0])
        zt = disk(tgt.V, tgt.F, loops_t[0])
        zt_c = np.einsum("pk,pk->p", B, zt[tgt.F[I]])
        m = _fit_disk_mobius(zr[idx], zt_c, w)
        zm = m(zr)
        zm = np.where(np.abs(zm) > 1, zm / np.abs(zm), zm)
        dom_t = np.stack([zt.real, zt.imag, np.zeros(len(zt))], 1)  # 3D for the AABB
        q = np.stack([zm.real, zm.imag, np.zeros(len(zm))], 1)
        dom_f = tgt.F
        n_real = len(tgt.F)
    else:
        vr, fr = _cap_holes(x0, ref_faces, loops_r)
        vt, ft = _cap_holes(tgt.V, tgt.F, loops_t)
        wr = vertex_areas(vr, fr)
        wr[nr:] = 0.0  # the caps are not tissue
        wt = vertex_areas(vt, ft)
        wt[len(tgt.V):] = 0.0
        sr = _mobius_center(_sphere_map(vr, fr), wr)
        st = _mobius_center(_sphere_map(vt, ft), wt)
        st_c = np.einsum("pk,pki->pi", B, st[tgt.F[I]])
        st_c /= np.linalg.norm(st_c, axis=1, keepdims=True)
        m = _fit_sphere_mobius(sr[idx], st_c, w)
        q = m(sr[:nr])
        dom_t, dom_f = st, ft
        n_real = len(tgt.F)
    dom = _Surface(dom_t, dom_f)
    _, J, Cd = dom.closest(q)
    Bd = dom.barycentric(Cd, J)
    # 3D positions of the domain's vertices: the target's, plus the cap centres (loop centroids)
    Vt_all = _cap_holes(tgt.V, tgt.F, loops_t)[0] if len(dom_t) > len(tgt.V) else tgt.V
    x = np.einsum("pk,pki->pi", Bd, Vt_all[dom_f[J]])
    in_cap = J >= n_real
    if in_cap.any():  # landed on an artificial cap: snap to the real surface
        _, _, x[in_cap] = tgt.closest(x[in_cap])
    if not np.isfinite(x).all():
        raise ComputationError("conformal transfer: the map produced non-finite positions")
    return x

