"""UV design: the layers of the UV widget beyond the surface (pure functions and a step; no
viewer here).

* the seams as paths on the surface (a 3D Vectors layer: one segment per cut edge, lifted off
  the surface along the normals so that it is not hidden in it, one colour per seam);
* a checker texture through the UV map (:func:`checker_texture`: squares that stay squares
  where the map keeps angles, and keep their size where it keeps areas);
* the map itself beside the surface (:func:`uv_map_tuples`): the UV triangles as a flat
  Surface layer in the 3D scene, to the right of the surface at its size, ``v`` up on screen,
  textured like the surface (or coloured by area distortion), the seams drawn on it in
  their colours (both sides of each cut).

:func:`uv_design_step` is :func:`._steps.uv_step` plus these layers.
"""

from __future__ import annotations

import numpy as np

from ..types import Mesh
from ._layers import MESH_KEY, mesh_to_surface_tuple
from ._steps import uv_distortion, uv_quality_text, uv_step

#: RGBA of seam k (k modulo the length): the seam points, its path on the surface and on the map
SEAM_COLORS = np.array([
    [1.0, 0.15, 0.15, 1.0], [0.15, 0.55, 1.0, 1.0], [1.0, 0.8, 0.0, 1.0],
    [0.2, 0.85, 0.3, 1.0], [0.9, 0.3, 0.95, 1.0], [0.0, 0.9, 0.9, 1.0],
])

#: metadata keys of the design layers
SEAM_POINTS_KEY = "ntc_seam_points"  # on a seam's Points layer: the surface's name
SEAM_ID_KEY = "ntc_seam_id"
UV_MAP_KEY = "ntc_uv_map_of"  # on the flat map layer: the surface's name


def seam_color(k: int) -> np.ndarray:
    return SEAM_COLORS[int(k) % len(SEAM_COLORS)]


def checker_texture(n_squares: int = 8, size: int = 512) -> np.ndarray:
    """An (size, size, 3) float32 UV checker: ``n_squares`` x ``n_squares`` light and dark
    squares, tinted red along ``u`` and blue along ``v`` so that the map's orientation shows.
    Row 0 is v = 1 (napari's Surface texture convention). Squares are whole texels (size is
    a multiple of n_squares) so that their edges are sharp."""
    size = max(n_squares, size - size % n_squares)
    c = (np.arange(size) + 0.5) / size
    u = c[None, :]
    v = 1.0 - c[:, None]
    cell = size // n_squares
    idx = np.arange(size) // cell
    dark = (idx[:, None] + idx[None, :]) % 2 == 1
    tone = np.where(dark, 0.35, 0.92)
    rgb = np.stack([tone * (0.7 + 0.3 * u + 0 * v), tone * np.full((size, size), 0.85), tone * (0.7 + 0.3 * v + 0 * u)],
                   axis=-1)
    return rgb.astype(np.float32)


def _segments_tuple(starts, ends, colors, name: str, width: float, metadata: dict) -> tuple:
    starts = np.asarray(starts, float).reshape(-1, 3)
    ends = np.asarray(ends, float).reshape(-1, 3)
    data = np.stack([starts, ends - starts], axis=1) if len(starts) else np.zeros((0, 2, 3))
    kw = dict(name=name, edge_width=width, vector_style="line", metadata=metadata, blending="translucent")
    if len(starts):
        kw["edge_color"] = np.asarray(colors, float).reshape(-1, 4)
    return (data, kw, "vectors")


def _extent(vertices: np.ndarray) -> float:
    return float(np.linalg.norm(np.ptp(vertices, axis=0))) or 1.0


def seam_paths_tuple(mesh: Mesh, paths, name: str, seam_ids=None) -> tuple:
    """The seams as paths on the surface: a Vectors layer tuple named ``"<name> seam paths"``,
    one segment per edge of each vertex path, lifted 0.5 % of the surface's diagonal along the
    vertex normals, in :func:`seam_color` of ``seam_ids`` (default 0, 1, ...).
    ``metadata["ntc_seam_paths"]`` is the number of paths."""
    v = mesh.vertices
    lift = mesh.normals * (0.005 * _extent(v))
    starts, ends, colors = [], [], []
    ids = list(range(len(paths))) if seam_ids is None else list(seam_ids)
    for k, p in zip(ids, paths):
        p = np.asarray(p, np.int64)
        starts.append(v[p[:-1]] + lift[p[:-1]])
        ends.append(v[p[1:]] + lift[p[1:]])
        colors.append(np.repeat(seam_color(k)[None], len(p) - 1, axis=0))
    cat = (lambda x, w: np.concatenate(x) if x else np.zeros((0, w)))  # noqa: E731
    return _segments_tuple(cat(starts, 3), cat(ends, 3), cat(colors, 4), f"{name} seam paths",
                           0.006 * _extent(v), {"ntc_seam_paths": len(paths)})


def uv_map_frame(mesh: Mesh) -> tuple[np.ndarray, float]:
    """Where the flat map goes: the world point (Z, Y, X) of UV (0, 1) (its top-left corner on
    screen) and the side of the unit square (µm): beside the surface in +X, a fifth of the
    side apart, as large as the surface's (Y, X) extent, in the surface's middle Z plane."""
    used = np.unique(mesh.faces)
    lo, hi = mesh.vertices[used].min(0), mesh.vertices[used].max(0)
    side = float(max(hi[1] - lo[1], hi[2] - lo[2])) or 1.0
    return np.array([(lo[0] + hi[0]) / 2, lo[1], hi[2] + 0.2 * side]), side


def uv_to_world(uv: np.ndarray, origin: np.ndarray, side: float) -> np.ndarray:
    """UV (T, 2) → world (T, 3) µm on the flat map: u to +X, v up on screen (-Y)."""
    uv = np.asarray(uv, float)
    return np.stack([np.full(len(uv), origin[0]), origin[1] + (1.0 - uv[:, 1]) * side, origin[2] + uv[:, 0] * side],
                    axis=1)


def uv_map_tuples(mesh: Mesh, name: str, paths=None, texture: np.ndarray | None = None,
                  quality: dict | None = None, seam_ids=None) -> list[tuple]:
    """The UV map beside the surface: a flat Surface layer ``"<name> UV map"`` (the UV
    triangles at :func:`uv_map_frame`; ``texture`` through the UV, else the area distortion
    per UV vertex, colormap "PiYG" -1..1) and, with ``paths``, the seams on it
    (``"<name> UV seams"``, both sides of each cut, in the seams' colours).
    ``metadata["ntc_uv_quality"]`` holds the map's quality numbers."""
    from .. import uv as uvm

    origin, side = uv_map_frame(mesh)
    has = np.all(mesh.uv_faces >= 0, axis=1)
    faces = mesh.uv_faces[has]
    verts = uv_to_world(mesh.uv, origin, side)
    q = quality if quality is not None else uvm.uv_quality(mesh)
    scalars = {k: v for k, v in q.items() if not isinstance(v, np.ndarray)}
    meta = {UV_MAP_KEY: name, "ntc_uv_quality": scalars, "ntc_uv_frame": (origin.tolist(), side)}
    kw: dict = dict(name=f"{name} UV map", shading="none", metadata=meta, visible=True)
    if texture is not None:
        kw.update(texture=np.ascontiguousarray(texture, np.float32),
                  texcoords=np.ascontiguousarray(mesh.uv, np.float32), colormap="gray", contrast_limits=(0.0, 1.0))
        values = np.ones(len(verts), np.float32)
    else:
        per_face = np.asarray(q["area_distortion_per_face"])[has]
        w = np.repeat(np.where(np.isfinite(per_face), 1.0, 0.0), 3)
        num = np.bincount(faces.ravel(), weights=np.repeat(np.nan_to_num(per_face), 3) * w, minlength=len(verts))
        den = np.bincount(faces.ravel(), weights=w, minlength=len(verts))
        values = np.divide(num, den, out=np.zeros(len(verts)), where=den > 0).astype(np.float32)
        kw.update(colormap="PiYG", contrast_limits=(-1.0, 1.0))
    out = [((verts.astype(np.float32), faces.astype(np.int64), values), kw, "surface")]
    if paths is not None:
        segs = uvm.seam_uv_edges(mesh, paths)
        # drawn just in front of and behind the map's plane (no depth fight with its triangles)
        eps = np.array([0.004 * side, 0, 0])
        starts, ends, colors = [], [], []
        ids = list(range(len(segs))) if seam_ids is None else list(seam_ids)
        for k, sg in zip(ids, segs):
            for sgn in (-1, 1):
                starts.append(uv_to_world(sg[:, 0], origin, side) + sgn * eps)
                ends.append(uv_to_world(sg[:, 1], origin, side) + sgn * eps)
                colors.append(np.repeat(seam_color(k)[None], len(sg), axis=0))
        cat = (lambda x, w: np.concatenate(x) if x else np.zeros((0, w)))  # noqa: E731
        out.append(_segments_tuple(cat(starts, 3), cat(ends, 3), cat(colors, 4), f"{name} UV seams",
                                   0.006 * side, {"ntc_seam_paths": len(segs), UV_MAP_KEY: name}))
    return out


def surface_preview_tuple(mesh: Mesh, name: str, metadata: dict, checker: bool) -> tuple:
    """The surface's layer tuple with the checker through its UV map (``checker``) or its area
    distortion as vertex colours (as :func:`._steps.uv_step` makes it)."""
    meta = {k: v for k, v in (metadata or {}).items() if k not in (MESH_KEY, "ntc_new_to_old")}
    meta["ntc_uv_checker"] = bool(checker)
    if checker:
        return mesh_to_surface_tuple(mesh, name, texture=checker_texture(), metadata=meta)
    return mesh_to_surface_tuple(mesh, name, vertex_values=uv_distortion(mesh), colormap="PiYG",
                                 contrast_limits=(-1.0, 1.0), metadata=meta)


def design_text(q: dict | None, solver: str | None, boundary: str | None, n_seams: int) -> str:
    """The quality in words, after what made the map (solver, boundary, seams) and a verdict."""
    if not q:
        return ""
    head = []
    if n_seams:
        head.append(f"{n_seams} seam{'s' if n_seams != 1 else ''}")
    if solver:
        head.append(f"{solver.upper() if solver in ('lscm', 'arap', 'slim') else solver}"
                    + (f", {boundary} boundary" if boundary else ""))
    flips = int(q.get("n_flipped") or 0)
    p95 = float(q.get("conformal_p95", np.nan))
    if flips:
        verdict = f"not usable as is: {flips} triangle(s) fold over"
    elif p95 <= 1.2:
        verdict = "good: no folds, angles kept within 20 % on 95 % of the surface"
    elif p95 <= 2.0:
        verdict = "usable: no folds, some angle distortion"
    else:
        verdict = "no folds, but strong angle distortion: try LSCM or SLIM with a free boundary, or more seams"
    lines = ([", ".join(head)] if head else []) + [verdict, uv_quality_text(q)]
    return "\n".join(lines)


def uv_design_step(mesh: Mesh, *, method: str, obj_path=None, axis: int = 1, seams=None, solver: str | None = None,
                   boundary: str | None = None, join: bool = True, checker: bool = False, beside: bool = True,
                   name: str = "surface", metadata: dict | None = None, seam_ids=None):
    """Step: :func:`._steps.uv_step` (``seams`` a list of (K_i, 3) µm point arrays; one seam
    takes the single-seam path, so that its result is that of ``points=``), then the design
    layers: the surface with the checker (``checker``), the cut as coloured paths on the
    surface and, with ``beside``, the map beside the surface with the seams on it; ``seam_ids``
    pick the seams' colours (:func:`seam_color`, default 0, 1, ...)."""
    from .. import uv as uvm

    one = seams is not None and len(seams) == 1
    tuples = yield from uv_step(mesh, method=method, obj_path=obj_path, axis=axis,
                                points=np.asarray(seams[0], float) if one else None,
                                seams=None if one or seams is None else seams, solver=solver, boundary=boundary,
                                join=join, name=name, metadata=metadata)
    yield "design layers"
    data, kw, _ = tuples[0]
    out = kw["metadata"][MESH_KEY]
    meta = kw["metadata"]
    paths = None
    seam_tuple = next((t for t in tuples[1:] if (t[1].get("metadata") or {}).get("ntc_seam")), None)
    if seam_tuple is not None:
        # the cut's vertices, seam by seam (uv_map returns them in µm, exactly the mesh's vertices)
        cut_pts = seam_tuple[0]
        idx = uvm.closest_vertices(out, cut_pts, max_distance=1e-6 * _extent(out.vertices))
        sizes = seam_tuple[1]["metadata"].get("ntc_seam_sizes")
        paths = np.split(idx, np.cumsum(sizes)[:-1]) if sizes else [idx]
    meta["ntc_uv_seams"] = 0 if paths is None else len(paths)
    meta["ntc_uv_checker"] = bool(checker)
    if paths is not None:
        # the cut's vertices (red dots) would cover the seams' own colours: the paths show the cut
        seam_tuple[1]["visible"] = False
    if checker:
        tuples[0] = surface_preview_tuple(out, name, meta, checker=True)
    if paths is not None:
        tuples.append(seam_paths_tuple(out, paths, name, seam_ids))
    if beside:
        tuples.extend(uv_map_tuples(out, name, paths, texture=checker_texture() if checker else None,
                                    seam_ids=seam_ids))
    return tuples
