"""The quality of a UV map: area and angle distortion, flipped triangles, charts.

The per-face numbers are those of :func:`.._geometry.map_distortion`, the one definition of
distortion and of a flipped triangle that ``measure.mesh_distortion``, the transfer QC and
the GUI report too.
"""

from __future__ import annotations

import numpy as np

from .._geometry import boundary_loops, face_areas, map_distortion
from ..errors import InputError
from ..types import Mesh
from ._common import check_uv_mesh, uv_charts


def uv_quality(mesh: Mesh) -> dict:
    """Distortion of a UV map: area, angle (conformal) and flipped triangles.

    Per face the Jacobian ``J`` of the affine map from the 3D triangle (in its own plane,
    µm) to the UV triangle has singular values ``σ1 >= σ2``.

    * Angle distortion: the quasi-conformal ratio ``σ1 / σ2`` (1 for a conformal face, the
      stretch ratio for an affine stretch).
    * Area distortion: ``log(r)`` with ``r = (A_uv / ΣA_uv) / (A_3d / ΣA_3d)``, the ratio of
      the face's share of the UV area to its share of the 3D area. 0 means the face keeps its
      share; ``+log 2`` means it takes twice its share of UV pixels. A global scale does
      not count.
    * Flipped: the UV orientation disagrees with the majority (by 3D area) of the faces;
      a consistently mirrored map has no flipped triangles.

    Faces without UV (``uv_faces == -1``) and faces of zero 3D area get NaN (and are never
    flipped); they are left out of the statistics.

    Parameters
    ----------
    mesh : Mesh
        With ``uv`` and ``uv_faces``.

    Returns
    -------
    dict
        Scalars: ``n_faces``, ``n_faces_without_uv``, ``n_flipped``, ``n_degenerate_uv``
        (UV area 0), ``mirrored`` (majority clockwise in UV), ``area_log_mean``,
        ``area_log_std``, ``area_log_min``, ``area_log_max`` (unweighted over faces),
        ``area_log_abs_mean`` (3D-area weighted mean of ``|log r|``),
        ``conformal_mean`` (3D-area weighted), ``conformal_p95``, ``conformal_max``,
        ``uv_per_um`` (UV units per µm: ``sqrt(ΣA_uv / ΣA_3d)``), ``n_charts``,
        ``n_uv_boundary_loops``, ``n_uv_outside`` (UV rows in use outside [0, 1]²).
        Per-face arrays (F,): ``area_distortion_per_face`` (``log r``),
        ``area_ratio_per_face`` (``r``), ``conformal_distortion_per_face`` (``σ1/σ2``),
        ``flipped`` (bool). Use :func:`face_to_vertex` to colour vertices.
    """
    mesh = check_uv_mesh(mesh, "uv_quality: mesh")
    if mesh.uv is None:
        raise InputError("uv_quality: mesh has no UV map (uv is None); compute one with ntc.uv_disk / uv_atlas / ...")
    F = mesh.n_faces
    has = np.all(mesh.uv_faces >= 0, axis=1)
    f = mesh.faces[has]
    uvf = mesh.uv_faces[has]
    uv = mesh.uv
    md = map_distortion(mesh.vertices, f, uv, uvf)
    area3 = md["area_src"]
    ok = area3 > 0  # faces of zero 3D area have no distortion (NaN) and are never flipped
    ratio = md["area_ratio"]
    with np.errstate(divide="ignore"):
        logr = np.log(ratio)
    conf = md["conformal"]
    flipped_sub = md["flipped"]
    degenerate = md["degenerate"]
    tot3 = area3[ok].sum()
    totuv = md["area_dst"][ok].sum()

    def full(x, fill=np.nan, dtype=np.float64):
        out = np.full(F, fill, dtype=dtype)
        out[has] = x
        return out

    fin_l = np.isfinite(logr)
    fin_c = np.isfinite(conf)
    w = area3[fin_l]

    def stat(fn, x, default=np.nan):
        return float(fn(x)) if len(x) else default

    used = np.unique(uvf)
    uvu = uv[used]
    n_charts = uv_charts(uvf, len(uv))[0] if len(uvf) else 0
    return dict(
        n_faces=int(F),
        n_faces_without_uv=int((~has).sum()),
        n_flipped=int(flipped_sub.sum()),
        n_degenerate_uv=int(degenerate.sum()),
        mirrored=bool(md["mirrored"]),
        area_log_mean=stat(np.mean, logr[fin_l]),
        area_log_std=stat(np.std, logr[fin_l]),
        area_log_min=stat(np.min, logr[fin_l]),
        area_log_max=stat(np.max, logr[fin_l]),
        area_log_abs_mean=float((np.abs(logr[fin_l]) * w).sum() / w.sum()) if w.sum() > 0 else np.nan,
        conformal_mean=float((conf[fin_c] * area3[fin_c]).sum() / area3[fin_c].sum()) if fin_c.any() else np.nan,
        conformal_p95=stat(lambda x: np.percentile(x, 95, method="higher"), conf[ok]) if ok.any() else np.nan,
        conformal_max=stat(np.max, conf[ok]),
        uv_per_um=float(np.sqrt(totuv / tot3)) if tot3 > 0 else np.nan,
        n_charts=int(n_charts),
        n_uv_boundary_loops=len(boundary_loops(uvf, len(uv))) if len(uvf) else 0,
        n_uv_outside=int(np.sum(np.any((uvu < 0) | (uvu > 1), axis=1))),
        area_distortion_per_face=full(logr),
        area_ratio_per_face=full(ratio),
        conformal_distortion_per_face=full(conf),
        flipped=full(flipped_sub, False, bool),
    )


def face_to_vertex(mesh: Mesh, per_face) -> np.ndarray:
    """Average a per-face quantity onto the vertices, weighted by 3D face area.

    NaN faces are ignored; a vertex whose faces are all NaN gets NaN.

    Parameters
    ----------
    mesh : Mesh
    per_face : (F,) or (F, K) array_like

    Returns
    -------
    (V,) or (V, K) float64
    """
    mesh = check_uv_mesh(mesh, "face_to_vertex: mesh")
    try:
        x = np.asarray(per_face, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"face_to_vertex: per_face must be numbers, one per face, got {type(per_face).__name__}") from None
    if x.shape[:1] != (mesh.n_faces,):
        raise InputError(f"face_to_vertex: per_face has {x.shape[:1]} rows, expected {mesh.n_faces} (one per face)")
    x2 = x.reshape(mesh.n_faces, -1)
    a = face_areas(mesh.vertices, mesh.faces)
    out = np.empty((mesh.n_vertices, x2.shape[1]))
    idx = mesh.faces.ravel()
    for k in range(x2.shape[1]):
        ok = np.isfinite(x2[:, k])
        w = np.where(ok, a, 0.0)
        num = np.bincount(idx, weights=np.repeat(np.where(ok, x2[:, k], 0.0) * w, 3), minlength=mesh.n_vertices)
        den = np.bincount(idx, weights=np.repeat(w, 3), minlength=mesh.n_vertices)
        # a vertex with only zero-area faces: plain mean of its finite faces (which the
        # area-weighted _geometry.face_to_vertex_mean would leave NaN)
        cnt = np.bincount(idx, weights=np.repeat(ok.astype(float), 3), minlength=mesh.n_vertices)
        num0 = np.bincount(idx, weights=np.repeat(np.where(ok, x2[:, k], 0.0), 3), minlength=mesh.n_vertices)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[:, k] = np.where(den > 0, num / den, np.where(cnt > 0, num0 / cnt, np.nan))
    return out.reshape((mesh.n_vertices,) + x.shape[1:])
