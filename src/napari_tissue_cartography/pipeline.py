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
        for name in ("fill_holes", "largest_component", "largest_mesh_component"):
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
        mesh = srf.marching_cubes(mask, level=recipe.level, spacing=vol.spacing, step_size=recipe.step_size)
    else:
        mesh = srf.mesh_thin_shell(mask, vol.spacing, closing=recipe.closing, step_size=recipe.step_size,
                                   surface="middle" if recipe.surface == "shell middle" else "outer")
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
