"""Measuring layers of the viewer: the geometry behind a layer, label planes on the projection
grid, movie labels measured frame by frame, annotations mapped to 3D (no Qt: the Measure widget
and the viewer API both use these)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..measure import measure_labels, points_to_3d
from ..errors import InputError
from ..types import Projection
from ._layers import PROJECTION_KEY, layer_kind, projection_or_none
from ._movie import movie_frames, movie_source

__all__ = ["layer_geometry", "write_csv_atomic", "layer_to_pixels",
           "movie_labels", "measure_movie_labels", "annotations_to_3d",
           "CURVATURE_FIELDS", "curvature_step", "thickness_step", "attach_maps"]


def _is_projection_source(layer) -> bool:
    if layer_kind(layer) != "image":
        return False
    if isinstance((layer.metadata or {}).get(PROJECTION_KEY), Projection) or movie_frames(layer) is not None:
        return True
    shape = getattr(layer.data, "shape", ())
    return len(shape) == 3 and shape[0] == 3


def layer_geometry(layer):
    """The Projection of an Image layer, or its (3, H, W) positions array.

    Raises
    ------
    InputError
        The layer is not a projection layer nor a (3, H, W) positions image.
    """
    if layer is None:
        raise InputError("projection: no projection layer chosen")
    proj = projection_or_none(layer)  # a time-lapse result: the frame the time slider shows
    if isinstance(proj, Projection):
        return proj
    data = np.asarray(layer.data)
    if layer_kind(layer) == "image" and data.ndim == 3 and data.shape[0] == 3:
        return data.astype(np.float64)
    raise InputError(
        f"projection: layer {layer.name!r} carries no projection (metadata['{PROJECTION_KEY}']) and is not a "
        f"(3, H, W) positions image (shape {getattr(layer.data, 'shape', None)})"
    )


def _labels_plane(viewer, layer, hw: tuple[int, int]) -> np.ndarray:
    """The (H, W) labels of a Labels layer; a stack (…, H, W) drawn over an (L, H, W)
    projection gives the plane at the viewer's current slider position."""
    data = np.asarray(layer.data)
    if data.ndim > 2 and tuple(data.shape[-2:]) == tuple(hw):
        lead = data.shape[:-2]
        step = tuple(viewer.dims.current_step)[-data.ndim :][: len(lead)] if viewer is not None else ()
        idx = tuple(min(int(s), n - 1) for s, n in zip(step, lead)) if len(step) == len(lead) else (0,) * len(lead)
        plane = data[idx]
        if not plane.any():
            # the current plane is empty: use the only non-empty one, if there is one
            flat = data.reshape((-1,) + tuple(hw))
            nz = [i for i in range(len(flat)) if flat[i].any()]
            if len(nz) == 1:
                plane = flat[nz[0]]
        return plane
    return data


def layer_to_pixels(coords, layer, image_layer) -> np.ndarray:
    """(N, 2) (row, col) pixels of the image layer for (N, D) data coordinates of ``layer``.

    Applies both layers' scale and translate on the last two axes (world coordinates in
    between), so points drawn on a scaled projection land on the right pixels.
    """
    c = np.asarray(coords, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] < 2:
        raise InputError(f"{layer.name}: expected (N, 2+) coordinates, got shape {c.shape}")
    c = c[:, -2:]
    world = c * np.asarray(layer.scale, float)[-2:] + np.asarray(layer.translate, float)[-2:]
    return (world - np.asarray(image_layer.translate, float)[-2:]) / np.asarray(image_layer.scale, float)[-2:]


def write_csv_atomic(df, path, overwrite: bool = False) -> Path:
    """Write a DataFrame to CSV atomically (``.csv`` appended when missing; folders created).

    Raises ``FileExistsError`` (:class:`~napari_tissue_cartography.OutputExistsError`) when
    ``path`` exists and ``overwrite`` is False.
    """
    from ..io import write_table

    path = Path(path)
    if path.suffix.lower() != ".csv":
        path = path.with_suffix(".csv")
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_table(df, path, overwrite=overwrite)


def movie_labels(labels_layer, projection_layer) -> np.ndarray | None:
    """The ``(T, H, W)`` labels of a Labels layer drawn on a movie layer, or None when the
    projection layer is not a movie of T > 1 frames or the labels are not one plane per frame.

    Accepted: ``(T, H, W)`` and ``(T, 1, H, W)`` (the latter overlays the movie layer's time
    and single-Z axes in the viewer).
    """
    frames = movie_frames(projection_layer)
    if frames is None or len(frames) < 2 or labels_layer is None:
        return None
    proj = projection_or_none(projection_layer)
    if proj is None:
        return None
    hw = tuple(proj.shape)
    data = labels_layer.data
    shape = tuple(getattr(data, "shape", ()))
    n = len(frames)
    if len(shape) == 3 and shape == (n,) + hw:
        return np.asarray(data)
    if len(shape) == 4 and shape == (n, 1) + hw:
        return np.asarray(data)[:, 0]
    return None


def measure_movie_labels(labels_layer, projection_layer, *, intensity: bool = True):
    """Measure a movie's labels frame by frame (each frame with its own geometry): one table
    with a ``frame`` column (:func:`~napari_tissue_cartography.measure_labels` on the movie).

    Parameters
    ----------
    labels_layer : napari.layers.Labels
        ``(T, H, W)`` or ``(T, 1, H, W)`` on the movie's grid.
    projection_layer : napari.layers.Image
        A Time-lapse result or a movie store opened with the plugin's reader.
    intensity : bool
        Add the mean intensity of every channel and layer.

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    InputError
        The projection layer is not a movie, or the labels are not ``(T, H, W)`` /
        ``(T, 1, H, W)`` on its grid.
    """
    lab = movie_labels(labels_layer, projection_layer)
    if lab is None:
        raise InputError(
            f"labels: {getattr(labels_layer, 'name', None)!r} is not one (H, W) plane per frame of the movie "
            f"{getattr(projection_layer, 'name', None)!r}; expected (T, H, W) or (T, 1, H, W) labels"
        )
    return measure_labels(movie_source(projection_layer), lab, intensity=intensity)


def _frame_column(data: np.ndarray, kind: str) -> int | None:
    """The column of an annotation layer's data that is the movie's time axis, or None.

    Tracks: ``(id, t, ...)``: column 1. Points drawn on a movie layer (L, T, 1, H, W): with 4
    or more columns the time axis is the 4th from the end (``(..., t, z, row, col)``).
    """
    if kind == "tracks":
        return 1
    return data.shape[1] - 4 if data.shape[1] >= 4 else None


def annotations_to_3d(annotation_layer, projection_layer) -> np.ndarray:
    """Points or Tracks drawn on a projection (a movie: each on its own frame) → 3D, µm.

    Each point is mapped through the positions of the frame it lies on (a Time-lapse result
    or a movie store: the per-frame Projections, :func:`~napari_tissue_cartography.tracks_to_3d`);
    on a single projection, through that projection.

    Parameters
    ----------
    annotation_layer : napari.layers.Points or napari.layers.Tracks
    projection_layer : napari.layers.Image
        A projection layer (one projection or a movie).

    Returns
    -------
    Tracks: (N, 5) ``(track_id, t, z, y, x)``; Points on a movie: (N, 4) ``(t, z, y, x)``;
    Points on one projection: (N, 3) ``(z, y, x)``. NaN rows for points off the layout (or on
    a frame that failed).

    Raises
    ------
    InputError
        Not a Points or Tracks layer, no projection, a frame index out of range.
    """
    if annotation_layer is None:
        raise InputError("map to 3D: no Points or Tracks layer chosen")
    kind = layer_kind(annotation_layer)
    if kind not in ("points", "tracks"):
        raise InputError(f"map to 3D: {annotation_layer.name!r} is a {kind} layer; expected Points or Tracks")
    geom = layer_geometry(projection_layer)
    frames = movie_frames(projection_layer)
    data = np.asarray(annotation_layer.data, float)
    if data.ndim != 2 or data.shape[0] == 0:
        raise InputError(f"map to 3D: {annotation_layer.name!r} holds no points")
    rc = layer_to_pixels(data, annotation_layer, projection_layer)
    tcol = _frame_column(data, kind) if frames is not None else None
    if kind == "tracks":
        t = data[:, 1] if frames is not None else np.zeros(len(data))
    elif tcol is None:
        return points_to_3d(geom, rc)
    else:
        t = data[:, tcol]
    t = np.round(t).astype(int)
    n = len(frames) if frames is not None else 1
    bad = (t < 0) | (t >= n)
    if bad.any():
        raise InputError(f"map to 3D: frame {int(t[bad][0])} of {annotation_layer.name!r} is out of range for "
                         f"{n} frames")
    xyz = np.full((len(data), 3), np.nan)
    for ti in np.unique(t):
        sel = t == ti
        proj = frames[int(ti)] if frames is not None else geom
        if proj is None:
            continue  # the frame failed: no geometry, NaN
        xyz[sel] = points_to_3d(proj, rc[sel])
    if kind == "tracks":
        return np.column_stack([data[:, 0], t, xyz])
    return np.column_stack([t, xyz])


# -- curvature and thickness ---------------------------------------------------------------

#: the curvature fields shown, in this order: key of :func:`~napari_tissue_cartography.curvature`
#: → words of the layer name
CURVATURE_FIELDS = {"mean": "mean curvature", "gaussian": "Gaussian curvature",
                    "k1": "principal curvature k1", "k2": "principal curvature k2"}


def _symmetric_limits(v: np.ndarray) -> tuple[float, float]:
    fin = np.abs(v[np.isfinite(v)])
    m = float(np.percentile(fin, 98)) if fin.size else 1.0
    m = m if m > 0 else 1.0
    return (-m, m)


def _check_same_mesh(mesh, projection: Projection, what: str) -> None:
    """Warn when the maps would not lie over the projection (another mesh was projected)."""
    import warnings

    from ..errors import InputWarning
    from ..mesh import mesh_hash

    h = (projection.metadata or {}).get("mesh_hash")
    if h is not None and h != mesh_hash(mesh):
        warnings.warn(f"{what}: the surface is not the mesh this projection was made from; its UV map decides "
                      "where the map's pixels lie", InputWarning, stacklevel=3)


def _map_tuples(mesh, values: dict, projection: Projection, base: str, units: dict) -> list[tuple]:
    """Image layer tuples of per-vertex fields on the projection's UV grid (over its positions layer)."""
    from .._project import vertex_field_to_uv
    from ._layers import projection_placement

    keys = list(values)
    imgs = vertex_field_to_uv(mesh, np.column_stack([values[k] for k in keys]), projection.shape, projection.grid)
    px, y0, x0 = projection_placement(projection)
    out = []
    for key, img in zip(keys, imgs):
        img = img.astype(np.float32)
        diverging = key.startswith("curvature")
        if diverging:
            lim, cmap = _symmetric_limits(img), "PiYG"
        else:
            fin = img[np.isfinite(img)]
            lim = (float(np.percentile(fin, 1)), float(np.percentile(fin, 99))) if fin.size else (0.0, 1.0)
            lim = lim if lim[1] > lim[0] else (lim[0], lim[0] + 1e-6)
            cmap = "viridis"
        out.append((img, dict(name=f"{base} {key.replace('_', ' ')} map", colormap=cmap, contrast_limits=lim,
                              scale=(px, px), translate=(y0, x0), visible=False,
                              metadata={"ntc_map": key, "units": units[key], PROJECTION_KEY: projection,
                                        "ntc_field": key}), "image"))
    if out:
        out[0][1]["visible"] = True
    return out


def curvature_step(mesh, *, radius: int = 3, projection: Projection | None = None, name: str = "surface"):
    """Step: per-vertex curvature (:func:`~napari_tissue_cartography.curvature`) → a Surface layer
    coloured by the mean curvature (1/µm; all four fields in ``metadata["ntc_curvature"]``) and,
    given a ``projection`` of a mesh with UV, one Image layer per field on its grid
    (``metadata["ntc_map"] = "curvature_mean"`` …, see :func:`attach_maps`)."""
    from .._curvature import curvature
    from ._layers import mesh_to_surface_tuple

    yield f"curvature of {mesh.n_vertices} vertices"
    k = curvature(mesh, radius=radius)
    fields = {f: np.asarray(k[f], float) for f in CURVATURE_FIELDS}
    tuples = [mesh_to_surface_tuple(mesh, f"{name} mean curvature", vertex_values=fields["mean"], colormap="PiYG",
                                    contrast_limits=_symmetric_limits(fields["mean"]), shading="none",
                                    metadata={"ntc_curvature": fields, "units": "1/µm"})]
    if projection is not None and mesh.has_uv:
        yield "curvature maps"
        _check_same_mesh(mesh, projection, "curvature")
        vals = {f"curvature_{f}": v for f, v in fields.items()}
        units = {f"curvature_{f}": ("1/µm²" if f == "gaussian" else "1/µm") for f in fields}
        tuples += _map_tuples(mesh, vals, projection, name, units)
    return tuples


def thickness_step(inner, outer, *, projection: Projection | None = None, name: str = "surface",
                   outer_name: str = "outer"):
    """Step: distance from each vertex of ``inner`` to ``outer`` (:func:`~napari_tissue_cartography.thickness`,
    µm) → a Surface layer of ``inner`` coloured by it and, given a ``projection`` of ``inner``
    (with UV), the ``"thickness"`` map on its grid."""
    from .._curvature import thickness
    from ._layers import mesh_to_surface_tuple

    yield f"thickness from {inner.n_vertices} vertices to {outer_name!r}"
    d = np.asarray(thickness(inner, outer), float)
    fin = d[np.isfinite(d)]
    lim = (float(np.percentile(fin, 1)), float(np.percentile(fin, 99))) if fin.size else (0.0, 1.0)
    lim = lim if lim[1] > lim[0] else (lim[0], lim[0] + 1e-6)
    tuples = [mesh_to_surface_tuple(inner, f"{name} thickness", vertex_values=d, colormap="viridis",
                                    contrast_limits=lim, shading="none",
                                    metadata={"ntc_thickness": d, "units": "µm", "ntc_thickness_to": outer_name})]
    if projection is not None and inner.has_uv:
        yield "thickness map"
        _check_same_mesh(inner, projection, "thickness")
        tuples += _map_tuples(inner, {"thickness": d}, projection, name, {"thickness": "µm"})
    return tuples


def attach_maps(projection: Projection, tuples) -> list[str]:
    """Put the map layers of :func:`curvature_step` / :func:`thickness_step` into
    ``projection.metadata["maps"]``, so that saving the projection writes each as its own tif
    (:func:`~napari_tissue_cartography.io.write_projection`). Returns the map names."""
    maps = projection.metadata.setdefault("maps", {})
    names = []
    for data, kw, lt in tuples:
        key = (kw.get("metadata") or {}).get("ntc_map")
        if lt == "image" and key:
            maps[key] = np.asarray(data, np.float32)
            names.append(key)
    return names
