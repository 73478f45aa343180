"""Mesh-only transfer between Surface layers: the step of the *Align and transfer* widget and its
function for scripts (:func:`transfer_surfaces`), importable without Qt widgets.

The logic is the library's (:func:`~napari_tissue_cartography.transfer.transfer_to_each`,
:func:`~napari_tissue_cartography.transfer.propagate_uv`, :func:`~napari_tissue_cartography.transfer.qc_in_words`);
here the layers become meshes and landmarks, and the results Surface layer tuples.
"""

from __future__ import annotations

import numpy as np

from ..errors import Cancelled, InputError
from ._layers import layer_kind, surface_to_mesh

__all__ = ["mesh_transfer_step", "transfer_surfaces", "transfer_inputs", "TRANSFER_MODES", "DIRECTIONS",
           "landmark_layer_name", "split_time_surface", "uv_checker"]

TRANSFER_MODES = ("one-to-all", "chain")
DIRECTIONS = ("both", "forward", "backward")


def landmark_layer_name(surface_name: str) -> str:
    """The name of the Points layer holding the landmarks of a surface."""
    return f"{surface_name} landmarks"


def split_time_surface(vertices, faces):
    """A T-stack (vertices (N, 4) with the frame index first) → one (vertices (V, 3), faces)
    per frame, in frame order."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    out = []
    for t in np.unique(v[:, 0]):
        sel = v[:, 0] == t
        new = np.full(len(v), -1, np.int64)
        new[sel] = np.arange(int(sel.sum()))
        ff = f[sel[f].all(1)]
        out.append((v[sel, 1:], new[ff]))
    return out


def uv_checker(squares: int = 8, size: int = 256) -> np.ndarray:
    """An RGB checker texture (size, size, 3) in [0, 1] whose hue runs along u and brightness
    along v: on a surface it shows where the UV map lies, and which way round."""
    import colorsys

    u = (np.arange(size) + 0.5) / size
    cu = np.floor(u * squares).astype(int)
    hue = np.array([colorsys.hsv_to_rgb(k / squares, 0.65, 1.0) for k in range(squares)])[cu]  # (W, 3)
    on = ((cu[None, :] + cu[:, None]) % 2 == 0)[..., None]  # rows are v (row 0 at v = 1)
    shade = np.linspace(1.0, 0.55, size)[:, None, None]
    return np.where(on, hue[None] * shade, 0.15 + 0.1 * shade).astype(np.float32)


def mesh_transfer_step(reference, targets, *, names, mode="one-to-all", key_frame=0, direction="both",
                       method="affine", scale=True, reference_landmarks=None, landmarks=None, cancel=None,
                       checker=True):
    """Step generator of the widget: yields progress messages, returns ``(layer tuples, qc table, words)``.

    ``targets`` are Meshes named by ``names``; ``landmarks`` one (K, 3) array or None per
    target. One-to-all: :func:`~napari_tissue_cartography.transfer.transfer_to_each`; chain:
    :func:`~napari_tissue_cartography.transfer.propagate_uv` from ``targets[key_frame]``
    (the reference's own landmarks are those of the key frame when the key target has none).
    Each result is a Surface layer tuple ``"<name> (UV)"`` with ``metadata["ntc_qc_row"]``
    (and the mesh with its UV map in ``metadata["ntc_mesh"]``), textured with
    :func:`uv_checker` when ``checker``.

    Raises
    ------
    Cancelled
        ``cancel`` was set before the end (nothing is returned).
    """
    from ..transfer import propagate_uv, qc_in_words, transfer_to_each
    from ._layers import mesh_to_surface_tuple
    from ._timelapse_widget import _pump

    if mode not in TRANSFER_MODES:
        raise InputError(f"mode: expected one of {TRANSFER_MODES}, got {mode!r}")
    if direction not in DIRECTIONS:
        raise InputError(f"direction: expected one of {DIRECTIONS}, got {direction!r}")
    n = len(targets)
    yield f"transferring onto {n} surface{'s' if n != 1 else ''} ({mode}, {method})"

    def job(put):
        def tick(d, tot, row):
            i = int(row["frame"])
            put(f"transfer {d}/{tot}: {names[i]} ({'ok' if row.get('ok') else 'FAILED'})")

        if mode == "one-to-all":
            return transfer_to_each(reference, targets, method, reference_landmarks=reference_landmarks,
                                    landmarks=landmarks, progress=tick, cancel=cancel, scale=scale)
        lms = landmarks
        if lms is not None and reference_landmarks is not None and lms[key_frame] is None:
            lms = list(lms)
            lms[key_frame] = reference_landmarks
        return propagate_uv(reference, key_frame, targets, method, direction=direction, landmarks=lms,
                            progress=tick, cancel=cancel, scale=scale)

    meshes, table = yield from _pump(job, cancel)
    if (table["reason"].astype(str) == "cancelled").any():
        raise Cancelled("align & transfer: cancelled; nothing was added")
    yield "making layers"
    table.insert(1, "target", [names[int(i)] for i in table["frame"]])
    rows = table.to_dict("records")
    words = [qc_in_words(r, names[int(r["frame"])]) for r in rows]
    tuples = []
    for i, m in enumerate(meshes):
        if m is None or (mode == "chain" and i == key_frame):
            continue  # the key frame's map is the reference itself
        data, kw, lt = mesh_to_surface_tuple(m, f"{names[i]} (UV)", metadata={"ntc_qc_row": rows[i]},
                                             texture=uv_checker() if checker else None)
        kw["visible"] = True
        tuples.append((data, kw, lt))
    return tuples, table, words


def _landmarks_of(viewer, name, use_landmarks=True):
    """The landmark points (K, 3) µm of the surface ``name`` (its Points layer
    ``"<name> landmarks"``), or None."""
    from ._api import _points_world

    lname = landmark_layer_name(name)
    if not use_landmarks or lname not in viewer.layers:
        return None
    pts = _points_world(viewer.layers[lname])
    return pts if len(pts) else None


def transfer_inputs(viewer, reference_layer, target_layers, *, use_landmarks=True, mode="one-to-all", key_frame=0):
    """The meshes and landmarks of a transfer between layers: ``(reference, targets, names,
    landmarks per target or None, reference landmarks or None)``.

    A single target layer with 4D vertices (T, Z, Y, X) is a T-stack: one target per frame,
    named ``"<layer> t=<k>"``. Landmarks come from the Points layers ``"<surface> landmarks"``.

    Raises
    ------
    InputError
        No targets, no reference (or one without a UV map), a key frame out of range.
    """
    from ..types import Mesh

    lays = list(target_layers or [])
    if not lays:
        raise InputError("targets: select the Surface layers to transfer onto")
    if reference_layer is None:
        raise InputError("reference: choose the Surface layer with the UV map")
    ref = surface_to_mesh(reference_layer)
    if not ref.has_uv:  # in this step's words (the layer helper's message speaks of projecting)
        why = "no UV map" if ref.uv is None else "a partial UV map (faces without UV)"
        raise InputError(f"reference (UV): layer {reference_layer.name!r} has {why}; compute one with the UV map "
                         "widget (or open an OBJ with UVs) first: its map is what is transferred")
    targets, names, lms = [], [], []
    if len(lays) == 1 and np.asarray(lays[0].data[0]).shape[1] == 4:  # a T-stack of surfaces
        base = lays[0].name
        for t, (v, f) in enumerate(split_time_surface(lays[0].data[0], lays[0].data[1])):
            v = v * np.asarray(lays[0].scale)[-3:] + np.asarray(lays[0].translate)[-3:]
            targets.append(Mesh(v, f, name=f"{base} t={t}"))
            names.append(f"{base} t={t}")
            lms.append(_landmarks_of(viewer, f"{base} t={t}", use_landmarks))
    else:
        for lay in lays:
            if layer_kind(lay) != "surface":
                raise InputError(f"targets: layer {lay.name!r} is not a Surface layer")
            targets.append(surface_to_mesh(lay))
            names.append(lay.name)
            lms.append(_landmarks_of(viewer, lay.name, use_landmarks))
    ref_lm = _landmarks_of(viewer, reference_layer.name, use_landmarks)
    if all(lm is None for lm in lms):  # no target has landmarks: the reference's alone pair with nothing
        lms, ref_lm = None, None
    if mode == "chain" and not 0 <= int(key_frame) < len(targets):
        raise InputError(f"key frame: {key_frame} is out of range for {len(targets)} targets")
    return ref, targets, names, lms, ref_lm


def transfer_surfaces(viewer, reference_layer, target_layers, *, mode="one-to-all", method="affine", key_frame=0,
                      direction="both", scale=True, use_landmarks=True, checker=True):
    """Transfer the UV map of ``reference_layer`` onto Surface layers, without volumes (what the
    *Align and transfer* widget runs, for scripts).

    Parameters as the widget's (see :func:`mesh_transfer_step`); landmarks from the Points
    layers ``"<surface> landmarks"`` when ``use_landmarks``.

    Returns
    -------
    layers : list
        The Surface layers added (``"<target> (UV)"``), or their data tuples with ``viewer=None``
        (then the layers are napari layers or anything :func:`surface_to_mesh` reads).
    table : pandas.DataFrame
        The QC, one row per target.
    """
    from ._api import _add, _drain

    ref, targets, names, lms, ref_lm = transfer_inputs(viewer, reference_layer, target_layers,
                                                       use_landmarks=use_landmarks and viewer is not None,
                                                       mode=mode, key_frame=key_frame)
    tuples, table, _ = _drain(viewer, mesh_transfer_step(
        ref, targets, names=names, mode=mode, key_frame=int(key_frame), direction=direction, method=method,
        scale=scale, reference_landmarks=ref_lm, landmarks=lms, checker=checker))
    return _add(viewer, tuples), table
