"""The one meshing recipe: volume → segmentation → marching cubes → cleanup → smoothing → remeshing.

The napari mesh widget, ``ntc batch`` (``recipe=``) and ``ntc demo`` all run
:func:`mesh_from_volume`, so the same volume and the same :class:`MeshRecipe` give the same mesh
(vertices and faces equal) everywhere. Coordinates follow docs/conventions.md: vertices in µm,
(Z, Y, X), voxel ``i`` at ``i * spacing``, faces counter-clockwise seen from outside.

Example::

    recipe = MeshRecipe(sigma=2.0, target_edge_length=3.0)
    mesh = mesh_from_volume(volume, recipe)
    result = mesh_from_volume_with_quality(volume, recipe)  # result.mesh, result.quality
    MeshRecipe.from_dict(json.loads(text))                  # a recipe file
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from ._validate import as_finite_real, as_int, is_int
from .errors import Cancelled, InputError
from .types import Mesh, Volume

__all__ = ["MeshRecipe", "MeshResult", "mesh_from_volume", "mesh_from_volume_with_quality", "segment_volume",
           "uv_map", "UV_METHODS", "UV_SOLVERS", "UV_BOUNDARIES", "replay_session",
           "iter_mesh_from_volume", "SEGMENT_METHODS", "SURFACE_KINDS"]

SEGMENT_METHODS = ("threshold", "chan_vese", "geodesic", "mask")
SURFACE_KINDS = ("solid", "shell middle", "shell outer")


def _down(x):
    """Downsampling factor: an int >= 1 or three of them (Z, Y, X)."""
    if isinstance(x, (list, tuple, np.ndarray)):
        if len(x) != 3:
            raise InputError(f"downsample: expected an integer >= 1 or three of them (Z, Y, X), got {x!r}")
        return tuple(as_int(v, "downsample", lo=1) for v in x)
    return as_int(1 if x is None else x, "downsample", lo=1)


@dataclass(frozen=True)
class MeshRecipe:
    """Every setting of the meshing recipe, with the napari mesh widget's defaults.

    Segmentation (see :func:`~napari_tissue_cartography.segment`)
        method : {"threshold", "chan_vese", "geodesic", "mask"}
            ``"mask"``: the channel is already a segmentation (meshed where > 0).
        threshold : "otsu" or float (None is read as "otsu")
        sigma : float, µm (Gaussian smoothing before thresholding)
        channel : int or str
        downsample : int or (3,) int
        inside : {"bright", "dark"}
        opening, closing : float, µm (radii; 0 off). For the shell kinds ``closing`` bridges
            gaps in the sheet before its cavity is filled (:func:`~.surface.mesh_thin_shell`).
        fill_holes, largest_component : bool (solid surfaces; shells are never filled)
        level_set_iterations, level_set_smoothing, balloon : the level-set refinement's options
    Surface
        surface : {"solid", "shell middle", "shell outer"}
        level : float (marching cubes iso-value of the mask, 0.5)
        step_size : int (marching cubes voxel step)
        open_at_border : bool (leave the surface open where the volume ends: no lid on the
            border planes, for a tissue cut by the field of view; see
            :func:`~napari_tissue_cartography.surface.marching_cubes`)
    Cleanup (right after marching cubes)
        largest_mesh_component : bool (keep the largest connected piece of the mesh)
        min_component_faces : int (drop pieces with fewer faces; 0 off)
    Smoothing and remeshing
        smooth_iterations : int (Taubin, lamb 0.5, mu -0.53; 0 off)
        target_edge_length : float, µm, or None (isotropic remeshing; None or 0 off)

    Raises
    ------
    InputError
        A field out of its range, naming it.
    """

    method: str = "threshold"
    threshold: Any = "otsu"
    sigma: float = 2.0
    channel: Any = 0
    downsample: Any = 1
    inside: str = "bright"
    opening: float = 0.0
    closing: float = 0.0
    fill_holes: bool = True
    largest_component: bool = True
    level_set_iterations: int = 20
    level_set_smoothing: int = 1
    balloon: float = 0.0
    surface: str = "solid"
    level: float = 0.5
    step_size: int = 1
    open_at_border: bool = False
    largest_mesh_component: bool = False
    min_component_faces: int = 0
    smooth_iterations: int = 10
    target_edge_length: Any = field(default=None)

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        if self.method not in SEGMENT_METHODS:
            raise InputError(f"method: expected one of {SEGMENT_METHODS}, got {self.method!r}")
        if self.surface not in SURFACE_KINDS:
            raise InputError(f"surface: expected one of {SURFACE_KINDS}, got {self.surface!r}")
        if self.inside not in ("bright", "dark"):
            raise InputError(f"inside: expected 'bright' or 'dark', got {self.inside!r}")
        thr = self.threshold
        if thr is None or (isinstance(thr, str) and thr.lower() == "otsu"):
            put("threshold", "otsu")
        else:
            put("threshold", as_finite_real(thr, "threshold", "'otsu' or a finite number"))
        if not (is_int(self.channel) or isinstance(self.channel, str)):
            raise InputError(f"channel: expected a channel index or name, got {self.channel!r}")
        put("channel", int(self.channel) if is_int(self.channel) else self.channel)
        put("downsample", _down(self.downsample))
        for name in ("sigma", "opening", "closing"):
            put(name, as_finite_real(getattr(self, name), name, "a finite µm value >= 0", lo=0.0))
        put("balloon", as_finite_real(self.balloon, "balloon", "a finite number"))
        put("level", as_finite_real(self.level, "level", "a number in (0, 1) (the mask's iso-value)", lo=0.0,
                                    lo_open=True, hi=1.0))
        if self.level == 1.0:
            raise InputError("level: expected a number in (0, 1) (the mask's iso-value), got 1.0")
        for name, lo in (("level_set_iterations", 0), ("level_set_smoothing", 0), ("step_size", 1),
                         ("min_component_faces", 0), ("smooth_iterations", 0)):
            put(name, as_int(getattr(self, name), name, lo=lo))
        for name in ("fill_holes", "largest_component", "largest_mesh_component", "open_at_border"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise InputError(f"{name}: expected True or False, got {getattr(self, name)!r}")
            put(name, bool(getattr(self, name)))
        t = self.target_edge_length
        if t is None or (not isinstance(t, (bool, np.bool_)) and np.ndim(t) == 0 and t == 0):
            put("target_edge_length", None)
        else:
            put("target_edge_length", as_finite_real(t, "target_edge_length", "a positive µm value or None",
                                                     lo=0.0, lo_open=True))

    @classmethod
    def from_dict(cls, d: dict) -> "MeshRecipe":
        """A recipe from :meth:`to_dict`'s form (missing keys take the defaults).

        Raises
        ------
        InputError
            Not a dict, or keys that are no field (named in the message).
        """
        if isinstance(d, MeshRecipe):
            return d
        if not isinstance(d, dict):
            raise InputError(f"recipe: expected a dict of MeshRecipe fields, got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names, key=str)
        if unknown:
            raise InputError(f"recipe: unknown keys {unknown}; expected some of {sorted(names)}")
        return cls(**d)

    def to_dict(self) -> dict:
        """The fields as a JSON-able dict (tuples as lists)."""
        out = dataclasses.asdict(self)
        if isinstance(out["downsample"], tuple):
            out["downsample"] = list(out["downsample"])
        return out

    def replace(self, **changes) -> "MeshRecipe":
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


class MeshResult(NamedTuple):
    """What :func:`mesh_from_volume_with_quality` returns.

    Attributes
    ----------
    mesh : Mesh
    quality : dict
        :func:`~napari_tissue_cartography.surface.mesh_quality` of ``mesh``, computed once.
    """

    mesh: Mesh
    quality: dict


def _as_volume(volume) -> Volume:
    if isinstance(volume, Volume):
        return volume
    from .types import as_volume

    return as_volume(np.asarray(volume) if not hasattr(volume, "ndim") else volume, None)


def segment_volume(volume, recipe: MeshRecipe = MeshRecipe()) -> np.ndarray:
    """The recipe's segmentation: a full-resolution (Z, Y, X) bool mask.

    Solid surfaces fill holes and close as the recipe says; the shell kinds keep the voxels of
    the sheet (no filling; their ``closing`` is applied by the meshing step).
    """
    recipe = MeshRecipe.from_dict(recipe)
    vol = _as_volume(volume)
    if recipe.method == "mask":
        return np.asarray(vol.channel(recipe.channel)) > 0
    from .segmentation import segment

    solid = recipe.surface == "solid"
    return segment(
        vol, recipe.channel, threshold=recipe.threshold, sigma=recipe.sigma, inside=recipe.inside,
        fill_holes=recipe.fill_holes and solid, largest_component=recipe.largest_component,
        opening=recipe.opening, closing=recipe.closing if solid else 0.0, method=recipe.method,
        iterations=recipe.level_set_iterations, smoothing=recipe.level_set_smoothing, balloon=recipe.balloon,
        downsample=recipe.downsample,
    )


def iter_mesh_from_volume(volume, recipe: MeshRecipe = MeshRecipe(), *, quality: bool = True, mask=None):
    """The recipe as a step generator: yields a message before each stage, returns a
    :class:`MeshResult` (``quality`` None with ``quality=False``). The napari widget drives it;
    :func:`mesh_from_volume` drains it. ``mask``: a segmentation already made by
    :func:`segment_volume` with this recipe (skips that stage)."""
    from . import surface as srf

    recipe = MeshRecipe.from_dict(recipe)
    vol = _as_volume(volume)
    if mask is None:
        yield "segmenting"
        mask = segment_volume(vol, recipe)
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != tuple(vol.shape[1:]):
        raise InputError(f"mask: shape {mask.shape} differs from the volume's {tuple(vol.shape[1:])}")
    if not mask.any():
        raise InputError("mesh: the segmentation is empty; nothing to mesh (lower the threshold)")
    yield "marching cubes"
    if recipe.surface == "solid":
        mesh = srf.marching_cubes(mask, level=recipe.level, spacing=vol.spacing, step_size=recipe.step_size,
                                  open_at_border=recipe.open_at_border)
    else:
        mesh = srf.mesh_thin_shell(mask, vol.spacing, closing=recipe.closing, step_size=recipe.step_size,
                                   surface="middle" if recipe.surface == "shell middle" else "outer",
                                   open_at_border=recipe.open_at_border)
    if recipe.largest_mesh_component or recipe.min_component_faces:
        yield "removing small components"
        if recipe.largest_mesh_component:
            from .mesh import largest_component

            mesh = largest_component(mesh)
        if recipe.min_component_faces:
            mesh = srf.remove_small_components(mesh, min_faces=recipe.min_component_faces)
    if recipe.smooth_iterations > 0:
        yield "smoothing"
        mesh = srf.smooth_taubin(mesh, iterations=recipe.smooth_iterations)
    if recipe.target_edge_length:
        yield "remeshing"
        mesh = srf.remesh_isotropic(mesh, recipe.target_edge_length)
    q = None
    if quality:
        yield "checking quality"
        q = srf.mesh_quality(mesh)
    return MeshResult(mesh, q)


def _drain(gen, progress, cancel):
    done = 0
    while True:
        if cancel is not None and (cancel.is_set() if hasattr(cancel, "is_set") else cancel()):
            gen.close()
            raise Cancelled("mesh_from_volume: cancelled")
        try:
            msg = next(gen)
        except StopIteration as stop:
            if progress is not None:
                progress(done, done, "done")
            return stop.value
        if progress is not None:
            progress(done, None, msg)
        done += 1


def mesh_from_volume_with_quality(volume, recipe: MeshRecipe = MeshRecipe(), *, progress=None,
                                  cancel=None, mask=None) -> MeshResult:
    """:func:`mesh_from_volume` and the mesh's quality report (computed once): a
    :class:`MeshResult` ``(mesh, quality)``."""
    return _drain(iter_mesh_from_volume(volume, recipe, quality=True, mask=mask), progress, cancel)


def mesh_from_volume(volume, recipe: MeshRecipe = MeshRecipe(), *, progress=None, cancel=None, mask=None) -> Mesh:
    """Mesh a volume with a recipe: segment, march, clean up, smooth, remesh.

    Parameters
    ----------
    volume : Volume or (Z, Y, X) / (C, Z, Y, X) array
        Spacing from the Volume (1 µm for an array).
    recipe : MeshRecipe or dict
        A dict is read by :meth:`MeshRecipe.from_dict`.
    progress : callable, optional
        ``progress(done, total, message)`` before each stage (``total`` None while running).
    cancel : callable or threading.Event, optional
        Checked between stages; when it returns True (is set) the run stops with
        :class:`~napari_tissue_cartography.errors.Cancelled`.
    mask : (Z, Y, X) bool, optional
        The recipe's segmentation when already made (:func:`segment_volume`): skips that stage.

    Returns
    -------
    Mesh
        µm, (Z, Y, X), outward. For the quality report as well use
        :func:`mesh_from_volume_with_quality`.

    Raises
    ------
    InputError
        A bad recipe field, an empty segmentation, and the stages' own input errors.
    Cancelled
        When ``cancel`` asked for it.
    """
    return _drain(iter_mesh_from_volume(volume, recipe, quality=False, mask=mask), progress, cancel).mesh


# ---------------------------------------------------------------------------------------------
# UV maps: the methods the UV widget offers, one dispatch
# ---------------------------------------------------------------------------------------------
#: UV methods of :func:`uv_map` (the UV widget's choices are the same words)
UV_METHODS = ("import OBJ", "automatic", "disk", "tube", "cylinder", "sphere", "axis", "seam from points")


#: solvers of the disk maps ("disk", "seam from points"): :data:`uv.DISK_METHODS`
UV_SOLVERS = ("harmonic", "lscm", "arap", "slim")
#: boundaries of the disk maps: "free" (not for harmonic), "circle", "square"
UV_BOUNDARIES = ("free", "circle", "square")


def uv_map(mesh: Mesh, method: str, *, obj_path=None, axis: int = 1, points=None, seams=None,
           solver: str | None = None, boundary: str | None = None, join: bool = True):
    """The mesh with a UV map by one of :data:`UV_METHODS`, and the seam(s) for
    ``"seam from points"`` (else None).

    ``"import OBJ"`` takes the UV map of ``obj_path``: onto this mesh when the file has the same
    vertices and faces, else the file's mesh (same vertices, other faces) or, with a warning,
    the file's own mesh. ``axis`` (0 = Z, 1 = Y, 2 = X) is the axis of the cylinder, sphere and
    axis maps.

    ``"seam from points"``: ``points`` (K, 3) µm are one seam's points picked on the surface
    (the second value returned is then the (N, 3) µm vertices along the cut), or ``seams`` a
    list of such arrays, one per seam (:func:`uv.seam_paths`, joined into one tree with
    ``join``; :func:`uv.uv_from_seams`; the second value is then the list of (N_i, 3) µm cut
    paths). ``solver`` (:data:`UV_SOLVERS`) and ``boundary`` (:data:`UV_BOUNDARIES`) choose the
    disk map of "disk" and "seam from points" (defaults: LSCM free for "disk", harmonic on a
    circle for seams); for the other methods they must stay None.
    """
    import warnings
    from pathlib import Path

    from . import uv as uvm

    if (solver is not None or boundary is not None) and method not in ("disk", "seam from points"):
        raise InputError(f"solver/boundary: choose a solver and boundary for 'disk' or 'seam from points' only, "
                         f"not for method {method!r}")
    if seams is not None and method != "seam from points":
        raise InputError(f"seams: seams apply to method 'seam from points', not {method!r}")
    disk_kw = dict(method=solver or "harmonic", boundary=boundary)

    if method == "import OBJ":
        from .io import read_obj

        if not obj_path:
            raise InputError("obj_path: choose the OBJ file whose UV map to import")
        other = read_obj(obj_path)
        if other.uv is None:
            raise InputError(f"obj_path: {obj_path} has no UV map (no vt lines)")
        same = other.n_vertices == mesh.n_vertices and np.allclose(other.vertices, mesh.vertices, atol=1e-3)
        if same and np.array_equal(other.faces, mesh.faces):
            return mesh.copy(uv=other.uv, uv_faces=other.uv_faces), None  # this mesh, the file's UVs
        if same:
            return other, None
        warnings.warn(
            f"import OBJ: {Path(obj_path).name} has other vertices than the chosen surface; "
            "the file's mesh (with its UV map) replaces it",
            stacklevel=2,
        )
        return other, None
    if method == "automatic":
        return uvm.uv_atlas(mesh), None
    if method == "disk":
        return uvm.uv_disk(mesh, method=solver or "lscm", boundary=boundary), None
    if method == "tube":
        return uvm.uv_tube(mesh), None
    if method == "cylinder":
        return uvm.uv_cylindrical(mesh, axis=axis), None
    if method == "sphere":
        return uvm.uv_spherical(mesh, axis=axis), None
    if method == "axis":
        return uvm.uv_axis(mesh, axis=axis), None
    if method == "seam from points" and seams is not None:
        if points is not None:
            raise InputError("points/seams: give one seam as points= or several as seams=, not both")
        paths = uvm.seam_paths(mesh, seams, join=join)
        return uvm.uv_from_seams(mesh, paths, **disk_kw), [mesh.vertices[p] for p in paths]
    if method == "seam from points":
        try:
            pts = np.asarray(points, dtype=float) if points is not None else np.zeros((0, 3))
        except (TypeError, ValueError):
            raise InputError(f"points: expected (K, 3) µm points (Z, Y, X) picked on the surface, got {points!r}") from None
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
            raise InputError(
                "points: pick at least 2 points on the surface (3D Points layer) to draw a seam; "
                f"got {len(pts) if pts.ndim == 2 else 0}"
            )
        idx = uvm.closest_vertices(mesh, pts)
        path = uvm.geodesic_path(mesh, idx)
        return uvm.uv_from_seam(mesh, path, **disk_kw), mesh.vertices[path]
    raise InputError(f"method: expected one of {UV_METHODS}, got {method!r}")


# ---------------------------------------------------------------------------------------------
# session replay: redo a GUI session headless
# ---------------------------------------------------------------------------------------------
def _session_volume(objects: dict, names, step: str) -> Volume:
    """The Volume made of the named channels (layers) of earlier steps."""
    names = [names] if isinstance(names, str) else list(names)
    if not names:
        raise InputError(f"{step}: the step names no input layer")
    parts = []
    for nm in names:
        if nm not in objects:
            raise InputError(f"{step}: input {nm!r} is not made by an earlier step of the session")
        parts.append(objects[nm])
    vols = []
    for p in parts:
        if isinstance(p, tuple):  # (Volume, channel) of a load step
            vol, k = p
            vols.append(Volume(np.asarray(vol.data[k])[None], vol.spacing, [vol.channel_names[k]]))
        elif isinstance(p, Volume):
            vols.append(p)
        else:
            raise InputError(f"{step}: input is a {type(p).__name__}, expected an image (volume) layer")
    if len(vols) == 1:
        return vols[0]
    data = np.concatenate([np.asarray(v.data) for v in vols])
    return Volume(data, vols[0].spacing, sum((list(v.channel_names) for v in vols), []))


def replay_session(session, *, base_dir=None, progress=None, cancel=None) -> dict:
    """Redo the steps of a session file (or record) without a viewer.

    Parameters
    ----------
    session : path-like or dict
        A session file written by the Save widget / ``viewer.save_results``, or its record
        (:func:`napari_tissue_cartography.io.session.read_session`).
    base_dir : path-like, optional
        Folder that relative input paths are taken from (default: the session file's folder).
    progress : callable(done, total, message), optional
    cancel : callable or threading.Event, optional
        Checked between steps (raises :class:`~napari_tissue_cartography.errors.Cancelled`).

    Returns
    -------
    dict
        Every object the session made, by layer name: Volumes (loaded channels, segmentations),
        Meshes (surfaces, with their UV maps), Projections. Edits made by hand in the viewer
        (painting a segmentation, moving seam points after the cut) are not in the session.
    """
    import os
    from pathlib import Path

    from ._project import project
    from .io.movie import read_frames
    from .io.session import read_session

    if isinstance(session, dict):
        rec = session
        base = Path(base_dir) if base_dir is not None else Path.cwd()
    else:
        rec = read_session(session)
        base = Path(base_dir) if base_dir is not None else Path(os.fspath(session)).resolve().parent
    steps = rec.get("steps", [])
    objects: dict = {}
    for i, st in enumerate(steps):
        if cancel is not None and (cancel() if callable(cancel) else cancel.is_set()):
            raise Cancelled(f"replay: cancelled before step {i} ({st['step']})")
        if progress is not None:
            progress(i, len(steps), st["step"])
        kind = st["step"]
        where = f"steps[{i}] ({kind})"
        try:
            if kind == "load_sample":
                from . import datasets

                names = list(st.get("names") or [])
                if st.get("dataset") == "synthetic_embryo":
                    vol = datasets.synthetic_embryo()
                    if len(names) != vol.n_channels:
                        raise InputError(f"{where}: {len(names)} layer names for {vol.n_channels} channels")
                    for k, nm in enumerate(names):
                        objects[nm] = (vol, k)
                elif st.get("dataset") == "embryo_mesh" and len(names) == 1:
                    objects[names[0]] = datasets.embryo_mesh()
                else:
                    raise InputError(f"{where}: dataset {st.get('dataset')!r} with names {names}: expected "
                                     "'synthetic_embryo' (two names) or 'embryo_mesh' (one name)")
            elif kind == "load_volume":
                p = Path(st["path"])
                p = p if p.is_absolute() else base / p
                frames = read_frames(p, spacing=st.get("spacing"), axes=st.get("axes"), kind=st.get("kind", "auto"))
                vol = frames[int(st.get("frame", 0))]
                names = st.get("names") or [st.get("name")]
                if len(names) != vol.n_channels:
                    raise InputError(f"{where}: {len(names)} layer names for {vol.n_channels} channels")
                for k, nm in enumerate(names):
                    objects[nm] = (vol, k)
            elif kind in ("segment", "mesh_volume"):
                vol = _session_volume(objects, st["input"], where)
                recipe = MeshRecipe.from_dict(st.get("recipe", {}))
                if kind == "segment":
                    mask = segment_volume(vol, recipe)
                    objects[st["name"]] = Volume(np.asarray(mask, np.uint8)[None], vol.spacing, [st["name"]])
                else:
                    mesh = mesh_from_volume(vol, recipe)
                    mesh.name = st["name"]
                    objects[st["name"]] = mesh
            elif kind == "height_map":
                from .surface import height_map

                vol = _session_volume(objects, st["input"], where)
                params = {k: st[k] for k in ("axis", "method", "channel", "sigma_um", "bin", "median", "smoothness",
                                             "threshold", "from_end", "min_contrast", "facing") if k in st}
                mesh = height_map(vol, **params)
                mesh.name = st["name"]
                objects[st["name"]] = mesh
            elif kind == "refine_to_signal":
                from .surface import refine_to_signal

                mesh = objects.get(st["input"])
                if not isinstance(mesh, Mesh):
                    raise InputError(f"{where}: input {st['input']!r} is not a surface made by an earlier step")
                vol = _session_volume(objects, st["images"], where)
                params = {k: st[k] for k in ("search_um", "target", "smoothness", "iterations", "sigma_um",
                                             "channel", "min_contrast") if k in st}
                out = refine_to_signal(mesh, vol, **params)
                out.name = st["name"]
                objects[st["name"]] = out
            elif kind == "compute_uv":
                mesh = objects.get(st["input"])
                if not isinstance(mesh, Mesh):
                    raise InputError(f"{where}: input {st['input']!r} is not a surface made by an earlier step")
                obj = st.get("obj_path")
                if obj and not Path(obj).is_absolute():
                    obj = str(base / obj)
                out, _ = uv_map(mesh, st["method"], obj_path=obj, axis=int(st.get("axis", 1)), points=st.get("points"),
                                seams=st.get("seams"), solver=st.get("solver"), boundary=st.get("boundary"),
                                join=bool(st.get("join", True)))
                out.name = st.get("name", st["input"])
                objects[out.name] = out
            elif kind == "project":
                vol = _session_volume(objects, st["images"], where)
                mesh = objects.get(st["surface"])
                if not isinstance(mesh, Mesh):
                    raise InputError(f"{where}: surface {st['surface']!r} is not made by an earlier step")
                size = st["size"]
                size = int(size) if np.ndim(size) == 0 else tuple(int(s) for s in size)
                objects[st["name"]] = project(vol, mesh, size, offsets=tuple(st.get("offsets", (0.0,))),
                                              grid=st.get("grid", "center"), reduce=st.get("reduce"))
        except KeyError as e:
            raise InputError(f"{where}: missing field {e.args[0]!r}") from None
    if progress is not None:
        progress(len(steps), len(steps), "done")
    # a loaded channel is kept as (Volume, channel) while replaying; hand it back as a Volume
    return {nm: (_session_volume(objects, [nm], nm) if isinstance(o, tuple) else o) for nm, o in objects.items()}
