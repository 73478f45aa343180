"""The three data types every stage shares: :class:`Mesh`, :class:`Volume`, :class:`Projection`.

One coordinate convention everywhere (``docs/conventions.md``):

* volumes are ``(C, Z, Y, X)``, channel first; ``spacing`` is µm per voxel along (Z, Y, X);
* mesh vertices are µm in the same (Z, Y, X) order, voxel ``i`` at ``i * spacing``;
* UV coordinates live in the unit square, ``u`` along image columns, ``v`` going up.

The classes validate their arrays on construction, so that a malformed mesh fails where it
is made, not three stages later.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._validate import as_spacing as _as_spacing
from ._validate import volume_array as _volume_array
from .errors import (  # noqa: F401 -- re-exported: ``from .types import InputError`` keeps working
    InputError,
    InputFileNotFoundError,
    InputWarning,
    OutputExistsError,
    TissueCartographyError,
)

__all__ = [
    "Mesh",
    "Volume",
    "Projection",
    "TissueCartographyError",
    "InputError",
    "InputFileNotFoundError",
    "OutputExistsError",
    "InputWarning",
]


def _as_float_array(a, name: str, shape_tail: tuple[int, ...], dtype=np.float64) -> np.ndarray:
    try:
        arr = np.asarray(a, dtype=dtype)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an array of numbers of shape (N, {', '.join(map(str, shape_tail))})") from None
    if arr.ndim != 1 + len(shape_tail) or tuple(arr.shape[1:]) != shape_tail:
        raise InputError(f"{name}: expected shape (N, {', '.join(map(str, shape_tail))}), got {arr.shape}")
    return arr


def _as_index_array(a, name: str, n_targets: int, allow_missing: bool = False) -> np.ndarray:
    arr = np.asarray(a)
    if arr.size == 0:
        arr = arr.reshape(0, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name}: expected shape (F, 3), got {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        if arr.size and (not np.all(np.isfinite(arr)) or not np.all(np.mod(arr, 1) == 0)):
            raise InputError(f"{name}: expected integer indices, got dtype {arr.dtype}")
    arr = arr.astype(np.int64, copy=False)
    if arr.size:
        lo = -1 if allow_missing else 0
        if arr.min() < lo or arr.max() >= n_targets:
            bad = np.argwhere((arr < lo) | (arr >= n_targets))[0]
            raise InputError(
                f"{name}: index {arr[tuple(bad)]} at face {bad[0]} is out of range "
                f"[{lo}, {n_targets}) "
            )
        if allow_missing:
            # A face either has UVs on all three corners or on none.
            part = (arr < 0).any(axis=1) & (arr >= 0).any(axis=1)
            if part.any():
                raise InputError(f"{name}: face {int(np.argmax(part))} has UVs on only some corners")
    return arr


class Mesh:
    """A triangle mesh in µm, (Z, Y, X) axis order, with an optional (seamed) UV map.

    Parameters
    ----------
    vertices : (V, 3) array_like of float
        Vertex positions in µm, axis order (Z, Y, X).
    faces : (F, 3) array_like of int
        Triangles as vertex indices. Orientation is the right-hand rule of the cross product
        in the stored (Z, Y, X) order; meshes made by this package are counter-clockwise seen
        from outside (outward normals).
    uv : (T, 2) array_like of float, optional
        UV coordinates (unit square; ``v`` goes up).
    uv_faces : (F, 3) array_like of int, optional
        Corner ``k`` of face ``f`` uses ``uv[uv_faces[f, k]]``; ``-1`` marks faces without UVs
        (partial maps). Defaults to ``faces`` when ``uv`` has one row per vertex.
    normals : (V, 3) array_like of float, optional
        Per-vertex unit normals. When omitted they are computed from the faces (area
        weighted) on first access.
    corner_normals, normal_faces : optional
        The file's own normals (``vn``) and per-corner indices into them (-1: none), kept so
        that :func:`write_obj` writes them back unchanged.
    face_polygon : (F,) array_like of int, optional
        Index of the original polygon each triangle came from (fan triangulation, triangles of
        one polygon consecutive); lets the OBJ writer restore quads and n-gons.
    objects : list of (str, int), optional
        ``(name, first_face)`` of each ``o`` / ``g`` block of the file.
    name : str, optional
    """

    __slots__ = (
        "vertices",
        "faces",
        "uv",
        "uv_faces",
        "_normals",
        "corner_normals",
        "normal_faces",
        "face_polygon",
        "objects",
        "name",
        "_cache",
    )

    def __init__(
        self,
        vertices,
        faces,
        uv=None,
        uv_faces=None,
        normals=None,
        *,
        corner_normals=None,
        normal_faces=None,
        face_polygon=None,
        objects=None,
        name: str | None = None,
    ):
        self.vertices = _as_float_array(vertices, "vertices", (3,))
        if not np.all(np.isfinite(self.vertices)):
            bad = int(np.argwhere(~np.isfinite(self.vertices))[0, 0])
            raise InputError(f"vertices: vertex {bad} has a non-finite coordinate")
        nv = len(self.vertices)
        self.faces = _as_index_array(faces, "faces", nv)
        nf = len(self.faces)
        if uv is not None:
            self.uv = _as_float_array(uv, "uv", (2,))
            if not np.all(np.isfinite(self.uv)):
                raise InputError("uv: non-finite UV coordinate")
            if uv_faces is None:
                if len(self.uv) != nv:
                    raise InputError(
                        f"uv_faces: required when uv has {len(self.uv)} rows for {nv} vertices"
                    )
                uv_faces = self.faces
            self.uv_faces = _as_index_array(uv_faces, "uv_faces", len(self.uv), allow_missing=True)
            if len(self.uv_faces) != nf:
                raise InputError(f"uv_faces: expected {nf} rows (one per face), got {len(self.uv_faces)}")
        else:
            if uv_faces is not None:
                raise InputError("uv_faces given without uv")
            self.uv = None
            self.uv_faces = None
        if normals is not None:
            n = _as_float_array(normals, "normals", (3,))
            if len(n) != nv:
                raise InputError(f"normals: expected {nv} rows (one per vertex), got {len(n)}")
            norm = np.linalg.norm(n, axis=1, keepdims=True)
            with np.errstate(invalid="ignore", divide="ignore"):
                n = np.where(norm > 0, n / norm, 0.0)
            self._normals = n
        else:
            self._normals = None
        if corner_normals is not None:
            self.corner_normals = _as_float_array(corner_normals, "corner_normals", (3,))
            if normal_faces is None:
                raise InputError("normal_faces required with corner_normals")
            self.normal_faces = _as_index_array(
                normal_faces, "normal_faces", len(self.corner_normals), allow_missing=True
            )
            if len(self.normal_faces) != nf:
                raise InputError(f"normal_faces: expected {nf} rows, got {len(self.normal_faces)}")
        else:
            self.corner_normals = None
            self.normal_faces = None
        if face_polygon is not None:
            fp = np.asarray(face_polygon, dtype=np.int64)
            if fp.shape != (nf,):
                raise InputError(f"face_polygon: expected shape ({nf},), got {fp.shape}")
            self.face_polygon = fp
        else:
            self.face_polygon = None
        self.objects = list(objects) if objects else []
        self.name = name
        self._cache: dict[str, Any] = {}

    # -- derived quantities ------------------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    @property
    def has_uv(self) -> bool:
        """True when every face has UV coordinates."""
        return self.uv is not None and bool(np.all(self.uv_faces >= 0))

    @property
    def normals(self) -> np.ndarray:
        """(V, 3) unit vertex normals: the file's (btc's averaging rule) or area weighted."""
        if self._normals is None:
            if "normals" not in self._cache:
                from ._geometry import vertex_normals

                self._cache["normals"] = vertex_normals(self.vertices, self.faces)
            return self._cache["normals"]
        return self._normals

    @property
    def has_file_normals(self) -> bool:
        return self._normals is not None

    def copy(self, **changes) -> "Mesh":
        """A deep copy, with the given attributes replaced.

        Replacing ``vertices`` or ``faces`` drops the stored normals (they would be stale);
        replacing ``faces`` also drops polygon structure and file normals.
        """
        kw: dict[str, Any] = dict(
            vertices=self.vertices.copy(),
            faces=self.faces.copy(),
            uv=None if self.uv is None else self.uv.copy(),
            uv_faces=None if self.uv_faces is None else self.uv_faces.copy(),
            normals=None if self._normals is None else self._normals.copy(),
            corner_normals=None if self.corner_normals is None else self.corner_normals.copy(),
            normal_faces=None if self.normal_faces is None else self.normal_faces.copy(),
            face_polygon=None if self.face_polygon is None else self.face_polygon.copy(),
            objects=list(self.objects),
            name=self.name,
        )
        if "vertices" in changes or "faces" in changes:
            kw["normals"] = None
            kw["corner_normals"] = None
            kw["normal_faces"] = None
        if "faces" in changes:
            kw["face_polygon"] = None
            kw["objects"] = []
            if "uv_faces" not in changes and not ("uv" in changes and changes["uv"] is None):
                kw["uv"] = None
                kw["uv_faces"] = None
        if "uv" in changes and "uv_faces" not in changes and changes["uv"] is not None:
            u = np.asarray(changes["uv"])
            if self.uv is None or len(u) != len(self.uv):
                kw["uv_faces"] = None
        if changes.get("uv", 0) is None:
            kw["uv_faces"] = None
        kw.update(changes)
        return Mesh(**kw)

    def __repr__(self) -> str:
        uv = "no UV" if self.uv is None else f"{len(self.uv)} UVs"
        return f"Mesh({self.n_vertices} vertices, {self.n_faces} faces, {uv})"


class Volume:
    """A multichannel 3D image, ``(C, Z, Y, X)``, with µm voxel size.

    Parameters
    ----------
    data : array_like, (C, Z, Y, X) or (Z, Y, X)
        numpy or dask array; a 3D array becomes one channel.
    spacing : (3,) float
        µm per voxel along (Z, Y, X).
    channel_names : list of str, optional
    """

    __slots__ = ("data", "spacing", "channel_names", "path")

    def __init__(self, data, spacing=(1.0, 1.0, 1.0), channel_names=None, *, path=None):
        if not hasattr(data, "ndim") or not hasattr(data, "shape"):
            data = np.asarray(data)
        if data.ndim == 3:
            data = data[None]
        if data.ndim != 4:
            raise InputError(f"volume data: expected (C, Z, Y, X) or (Z, Y, X), got shape {tuple(data.shape)}")
        _volume_array(data, "volume data")
        self.data = data
        self.spacing = _as_spacing(spacing)
        if channel_names is None:
            channel_names = [f"channel {i}" for i in range(data.shape[0])]
        channel_names = [str(c) for c in channel_names]
        if len(channel_names) != data.shape[0]:
            raise InputError(
                f"channel_names: expected {data.shape[0]} names (one per channel), got {len(channel_names)}"
            )
        self.channel_names = channel_names
        self.path = path

    @property
    def shape(self) -> tuple[int, int, int, int]:
        return tuple(self.data.shape)

    @property
    def n_channels(self) -> int:
        return self.data.shape[0]

    @property
    def extent(self) -> np.ndarray:
        """(3,) µm position of the last voxel centre (the first is at 0)."""
        return (np.asarray(self.data.shape[1:]) - 1) * self.spacing

    def channel(self, c) -> np.ndarray:
        """One channel as a numpy array (by index or name)."""
        if isinstance(c, str):
            if c not in self.channel_names:
                raise InputError(f"channel: {c!r} is not one of {self.channel_names}")
            c = self.channel_names.index(c)
        if not -self.n_channels <= c < self.n_channels:
            raise InputError(f"channel: index {c} out of range for {self.n_channels} channels")
        return np.asarray(self.data[c])

    def __repr__(self) -> str:
        return f"Volume(shape={self.shape}, spacing={tuple(self.spacing.tolist())}, dtype={self.data.dtype})"


def as_volume(volume_or_array, spacing=None) -> Volume:
    """Accept a :class:`Volume` or a plain array (with ``spacing=``), return a :class:`Volume`.

    An explicit ``spacing`` overrides the volume's own.
    """
    if isinstance(volume_or_array, Volume):
        if spacing is None:
            return volume_or_array
        return Volume(volume_or_array.data, spacing, volume_or_array.channel_names, path=volume_or_array.path)
    return Volume(volume_or_array, (1.0, 1.0, 1.0) if spacing is None else spacing)


@dataclass(eq=False)
class Projection:
    """A cartographic projection on an (H, W) UV grid.

    Attributes
    ----------
    data : (C, L, H, W) float32
        Intensity per channel and layer; NaN outside the UV layout or the volume.
    positions : (3, H, W) float32
        µm (Z, Y, X) of each pixel's surface point; NaN outside the layout.
    normals : (3, H, W) float32
        Surface normal per pixel (unit with the default grid; btc's un-normalised mix with
        ``grid="btc"``); NaN outside.
    offsets : (L,) float
        µm along the normal of each layer.
    grid : str
        UV grid convention, ``"center"`` or ``"btc"``.
    spacing : (3,) float, optional
        Voxel size of the projected volume, µm (Z, Y, X).
    channel_names : list of str, optional
    metadata : dict
        Free-form provenance (mesh hash, software version, ...).
    """

    data: np.ndarray
    positions: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    grid: str = "center"
    spacing: np.ndarray | None = None
    channel_names: list[str] | None = None
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        self.data = np.asarray(self.data, dtype=np.float32)
        if self.data.ndim != 4:
            raise InputError(f"projection data: expected (C, L, H, W), got shape {self.data.shape}")
        c, nl, h, w = self.data.shape
        if min(c, nl, h, w) == 0:
            raise InputError(
                f"projection data: expected at least one channel, layer and pixel, got shape {self.data.shape}"
            )
        self.positions = np.asarray(self.positions, dtype=np.float32)
        self.normals = np.asarray(self.normals, dtype=np.float32)
        for nm, a in (("positions", self.positions), ("normals", self.normals)):
            if a.shape != (3, h, w):
                raise InputError(f"projection {nm}: expected shape (3, {h}, {w}), got {a.shape}")
        self.offsets = np.asarray(self.offsets, dtype=np.float64).reshape(-1)
        if len(self.offsets) != nl:
            raise InputError(f"projection offsets: expected {nl} values (one per layer), got {len(self.offsets)}")
        if self.grid not in ("center", "btc"):
            raise InputError(f"projection grid: expected 'center' or 'btc', got {self.grid!r}")
        if self.spacing is not None:
            self.spacing = _as_spacing(self.spacing)
        if self.channel_names is None:
            self.channel_names = [f"channel {i}" for i in range(c)]

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the UV grid."""
        return tuple(self.data.shape[2:])

    @property
    def mask(self) -> np.ndarray:
        """(H, W) bool: pixels inside the UV layout."""
        return np.isfinite(self.positions[0])

    def __repr__(self) -> str:
        return (
            f"Projection(channels={self.data.shape[0]}, layers={self.data.shape[1]}, "
            f"size={self.shape}, grid={self.grid!r})"
        )
