"""The UV widget's viewer side: the seam layers of a surface, the live preview of their paths
while they are picked, and the checker toggle (private helpers of :mod:`._uv_widget`)."""

from __future__ import annotations

from ..errors import InputError
from ._layers import add_layer_tuples, layer_kind, surface_to_mesh
from ._uv_steps import SEAM_ID_KEY, SEAM_POINTS_KEY, UV_MAP_KEY, checker_texture, seam_paths_tuple, surface_preview_tuple, uv_map_tuples


def seam_layers(viewer, surface_layer) -> list:
    """The seam Points layers made for ``surface_layer`` (``add_seam_points_layer(seam_id=)``),
    in seam order."""
    if surface_layer is None:
        return []
    out = [lay for lay in viewer.layers if layer_kind(lay) == "points"
           and (lay.metadata or {}).get(SEAM_POINTS_KEY) == surface_layer.name]
    return sorted(out, key=lambda lay: lay.metadata.get(SEAM_ID_KEY, 0))


def next_seam_id(viewer, surface_layer) -> int:
    ids = [lay.metadata.get(SEAM_ID_KEY, 0) for lay in seam_layers(viewer, surface_layer)]
    return max(ids) + 1 if ids else 0


def seam_id(layer, default: int = 0) -> int:
    return int((layer.metadata or {}).get(SEAM_ID_KEY, default))


def _replace(viewer, tup):
    name = tup[1]["name"]
    if name in viewer.layers:
        viewer.layers.remove(name)
    return add_layer_tuples(viewer, [tup])[0]


def preview_seams(viewer, surface_layer, layers, join: bool = True) -> str:
    """Show the edge paths the seams of ``layers`` (Points, world µm) will cut along, as the
    ``"<surface> seam paths"`` layer (a seam with fewer than 2 points is left out). Returns
    a short status: the number of seams shown, or why none could be."""
    from .. import uv as uvm
    from ._api import _points_world

    if surface_layer is None or surface_layer not in viewer.layers:
        return ""
    mesh = surface_to_mesh(surface_layer)
    seams, ids = [], []
    for k, lay in enumerate(layers):
        pts = _points_world(lay)
        if len(pts) >= 2:
            seams.append(pts)
            ids.append(seam_id(lay, k))
    name = f"{surface_layer.name} seam paths"
    if not seams:
        if name in viewer.layers:
            viewer.layers.remove(name)
        return "pick at least 2 points per seam on the surface"
    try:
        paths = uvm.seam_paths(mesh, seams, join=join)
    except InputError as exc:
        return f"seam preview: {exc}"
    _replace(viewer, seam_paths_tuple(mesh, paths, surface_layer.name, ids))
    n = len(paths)
    return f"{n} seam path{'s' if n != 1 else ''} shown" + (" (joined into one cut)" if join and n > 1 else "")


def show_checker(viewer, surface_layer, on: bool) -> bool:
    """Checker through the UV map (``on``) or the area distortion, on the surface and on its
    map beside it. Returns False when the surface has no UV map yet (nothing changed)."""
    if surface_layer is None or surface_layer not in viewer.layers:
        return False
    mesh = surface_to_mesh(surface_layer)
    if not mesh.has_uv:
        return False
    add_layer_tuples(viewer, [surface_preview_tuple(mesh, surface_layer.name, surface_layer.metadata, on)])
    map_name = f"{surface_layer.name} UV map"
    if map_name in viewer.layers and (viewer.layers[map_name].metadata or {}).get(UV_MAP_KEY) == surface_layer.name:
        tup = uv_map_tuples(mesh, surface_layer.name, texture=checker_texture() if on else None)[0]
        add_layer_tuples(viewer, [tup])
    return True


def frame_all(viewer) -> None:
    """Fit the camera to the visible layers (the surface and the map beside it) in 3D."""
    from napari.components import Camera

    viewer.dims.ndisplay = 3
    # napari's default 3D view (x right, y down, looking along z): the flat map faces the camera, v up
    viewer.camera.angles = Camera().angles
    viewer.reset_view()
