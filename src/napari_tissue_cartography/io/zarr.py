"""OME-Zarr: volumes and movies in, the projected movie store out.

Reading (:func:`read_ome_zarr`, used by :func:`~napari_tissue_cartography.read_volume` and
:func:`~napari_tissue_cartography.n_frames` for a ``.zarr`` folder). Level 0 of the first
``multiscales`` entry of an OME-Zarr image (NGFF 0.4 on zarr v2, NGFF 0.5 on zarr v3) is
opened lazily: the axes come from the metadata (``t``/time, ``c``/channel, ``z``/``y``/``x``
space), the voxel size from the ``scale`` transforms (dataset and multiscales level, converted
from the axes' units to µm; a space axis without a unit is read as µm). Only the requested
frame is read.

The movie store (:class:`MovieStore`, written by :func:`~napari_tissue_cartography.batch_project`
with ``out="name.ome.zarr"``) is one OME-Zarr image plus side arrays::

    name.ome.zarr/
        0/               (T, C, L, H, W) float32 projection, the multiscales level 0;
                         axes t, c, z, y, x: z is the layer (µm along the normal), y, x
                         the UV grid (row 0 is v = 1) with the nominal pixel size in µm
        positions/       (T, 3, H, W) float32, µm (Z, Y, X) of each pixel's surface point
        normals/         (T, 3, H, W) float32
        status/          (T,) uint8: 0 not done, 1 complete, 2 failed (written last)
        frames/0007/     the transferred mesh of frame 7 (vertices, faces, uv, uv_faces
                         arrays) and its attributes: QC row, projection metadata

    name.ome.zarr.lock   beside the store: held (``flock``) by the run writing it; the kernel
                         drops the lock when that process ends, however it ends

The root attributes carry the NGFF metadata (written with ome-zarr-py) and ``ntc``: the format,
the parameters that made the store, the channel names, offsets, grid and, once the run ends,
the QC table. A frame's ``status`` is written only after all its arrays (atomic chunk writes:
zarr writes each chunk to a temporary file and renames it), so a run killed at any moment
leaves every frame either complete or to be redone.

Chunks: the projection is chunked ``(1, 1, 1, tile, tile)`` (``tile`` = :data:`TILE` px) and the
geometry ``(1, 3, tile, tile)``: one frame is ``C * L * ceil(H/tile) * ceil(W/tile)`` chunk
files, a pixel's time course ``T`` small chunk reads (docs/benchmarks.md measures both).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import InputError, OutputExistsError
from ..types import Mesh, Projection

__all__ = ["is_ome_zarr", "read_ome_zarr", "ome_zarr_n_frames", "MovieStore", "open_movie", "lock_store", "StoreBusyError", "TILE", "STORE_FORMAT"]

#: Tile size (pixels) of the store's chunks along the UV grid.
TILE = 128
STORE_FORMAT = "napari-tissue-cartography movie"
STORE_VERSION = 1
NOT_DONE, COMPLETE, FAILED = 0, 1, 2


# -- reading OME-Zarr images --------------------------------------------------------------------


def is_ome_zarr(path) -> bool:
    """Whether ``path`` is a zarr folder (v2 ``.zattrs``/``.zgroup`` or v3 ``zarr.json``)."""
    try:
        p = Path(os.fspath(path))
    except TypeError:
        return False
    return p.is_dir() and any((p / n).is_file() for n in ("zarr.json", ".zgroup", ".zattrs", ".zarray"))


def _ome_attrs(group) -> dict:
    attrs = dict(group.attrs)
    return dict(attrs.get("ome", attrs))  # NGFF 0.5 nests everything under "ome"


def _open_group(path):
    import zarr

    p = Path(os.fspath(path))
    try:
        return zarr.open_group(str(p), mode="r")
    except (FileNotFoundError, ValueError, KeyError, TypeError) as e:
        raise InputError(f"{p}: not a readable zarr group ({type(e).__name__}: {e})") from None


def _image_level0(path):
    """(zarr array of level 0, axis letters, scale in µm per axis (None: no unit), names)."""
    from ._axes import unit_to_um

    p = Path(os.fspath(path))
    g = _open_group(p)
    ome = _ome_attrs(g)
    ms = ome.get("multiscales")
    if not ms:
        raise InputError(f"{p}: a zarr folder without OME-Zarr 'multiscales' metadata (not an OME-Zarr image)")
    m = ms[0]
    try:
        ds = m["datasets"][0]
        arr = g[ds["path"]]
    except (KeyError, IndexError, TypeError) as e:
        raise InputError(f"{p}: multiscales level 0 is missing ({type(e).__name__}: {e})") from None
    axes = m.get("axes")
    if axes is None:  # NGFF 0.1 / 0.2: always 5D tczyx
        axes = ["t", "c", "z", "y", "x"][-arr.ndim:]
    letters, units = [], []
    for a in axes:
        if isinstance(a, str):
            a = {"name": a}
        name = str(a.get("name", "")).lower()
        typ = str(a.get("type", "")).lower()
        if typ == "time" or name == "t":
            letters.append("T")
        elif typ == "channel" or name == "c":
            letters.append("C")
        elif name in ("z", "y", "x"):
            letters.append(name.upper())
        else:
            raise InputError(f"{p}: unsupported OME-Zarr axis {a!r} (expected t, c, z, y, x)")
        units.append(a.get("unit"))
    if len(letters) != arr.ndim:
        raise InputError(f"{p}: {len(letters)} axes in the metadata for a {arr.ndim}D array")
    scale = np.ones(arr.ndim)
    for ct in list(ds.get("coordinateTransformations") or []) + list(m.get("coordinateTransformations") or []):
        if ct.get("type") == "scale" and "scale" in ct:
            scale = scale * np.asarray(ct["scale"], dtype=float)
    um = []
    space = [i for i, a in enumerate(letters) if a in "ZYX"]
    # a space axis without a unit: read its scale as µm, unless every space scale is the
    # default 1 (no calibration at all: read_volume warns and assumes 1 µm)
    unitless_um = any(scale[i] != 1.0 for i in space)
    for s, u, a in zip(scale, units, letters):
        f = unit_to_um(u) if u else (1.0 if unitless_um else None)
        um.append(None if a in "TC" or f is None else float(s) * f)
    names = None
    omero = ome.get("omero") or {}
    if omero.get("channels"):
        names = [str(c.get("label", f"channel {i}")) for i, c in enumerate(omero["channels"])]
    return arr, "".join(letters), um, names


def read_ome_zarr(path, axes=None, t=None, lazy=None, lazy_bytes=1 << 30):
    """Level 0 of an OME-Zarr image as ``(C, Z, Y, X)`` (frame ``t`` of a time-lapse).

    Returns ``(array, spacing_found, channel_names)`` as the other readers of
    :mod:`~napari_tissue_cartography.io.volume` do; ``spacing_found`` holds None for an axis
    without a length unit. The array is a dask array with ``lazy=True`` (or a frame above
    ``lazy_bytes``), else numpy: only the frame's chunks are read.
    """
    import dask.array as da

    from ._axes import _axes_to_czyx

    arr, letters, um, names = _image_level0(path)
    if axes is not None:
        letters = axes.upper()
    czyx = _axes_to_czyx(da.from_zarr(arr), letters, path, t)
    found = tuple(um[letters.index(a)] if a in letters and len(um) == len(letters) else None for a in "ZYX")
    nbytes = int(np.prod(czyx.shape)) * czyx.dtype.itemsize
    if not (lazy or (lazy is None and nbytes > lazy_bytes)):
        czyx = np.asarray(czyx.compute())
    return czyx, found, names


def ome_zarr_n_frames(path, axes=None) -> int:
    arr, letters, _, _ = _image_level0(path)
    if axes is not None:
        letters = axes.upper()
    return int(arr.shape[letters.index("T")]) if "T" in letters and len(letters) == arr.ndim else 1


# -- the movie store ----------------------------------------------------------------------------


def _json_safe(x):
    from .projection import _json_safe as js

    return js(x)


class StoreBusyError(InputError):
    """Another run holds the store's lock."""


class MovieStore:
    """A projected movie on disk (see the module docstring for the layout).

    Open an existing store with :func:`open_movie`; :func:`~napari_tissue_cartography.batch_project`
    creates them. Reading never loads more than the frame asked for.

    Attributes
    ----------
    path : Path
    n_frames : int
    shape : (T, C, L, H, W)
    parameters : dict
        What made the store (JSON).
    """

    def __init__(self, path, mode: str = "r"):
        import zarr

        self.path = Path(os.fspath(path))
        if not is_ome_zarr(self.path):
            raise InputError(f"{self.path}: not a zarr folder (expected a movie store written by batch_project)")
        self._group = zarr.open_group(str(self.path), mode=mode)
        self._ntc = dict(self._group.attrs.get("ntc") or {})
        if self._ntc.get("format") != STORE_FORMAT:
            raise InputError(f"{self.path}: not a movie store of napari-tissue-cartography (no 'ntc' attributes)")

    # ---- creation / locking
    @classmethod
    def create(cls, path, shape, *, parameters: dict, offsets, grid, channel_names, ngff: str = "0.5",
               tile: int = TILE) -> "MovieStore":
        """A new, empty store for a (T, C, L, H, W) movie (fill NaN, every frame not done)."""
        import zarr
        from ome_zarr.format import FormatV04, FormatV05

        if ngff not in ("0.4", "0.5"):
            raise InputError(f"ngff: expected '0.4' or '0.5', got {ngff!r}")
        fmt = FormatV05() if ngff == "0.5" else FormatV04()
        zf = 3 if ngff == "0.5" else 2
        p = Path(os.fspath(path))
        g = zarr.open_group(str(p), mode="w", zarr_format=zf)
        t, c, nl, h, w = (int(s) for s in shape)
        th, tw = min(tile, h), min(tile, w)
        kw = dict(fill_value=np.nan, dtype="float32")
        if zf == 2:
            kw["chunk_key_encoding"] = {"name": "v2", "separator": "/"}
        else:
            kw["dimension_names"] = ["t", "c", "z", "y", "x"]
        g.create_array("0", shape=(t, c, nl, h, w), chunks=(1, 1, 1, th, tw), **kw)
        for nm in ("positions", "normals"):
            kw2 = dict(kw)
            if zf == 3:
                kw2["dimension_names"] = ["t", "axis", "y", "x"]
            g.create_array(nm, shape=(t, 3, h, w), chunks=(1, 3, th, tw), **kw2)
        g.create_array("status", shape=(t,), chunks=(1,), dtype="uint8", fill_value=0)
        g.create_group("frames")
        store = cls.__new__(cls)
        store.path, store._group = p, g
        store._ntc = {
            "format": STORE_FORMAT, "version": STORE_VERSION, "ngff": ngff, "parameters": _json_safe(parameters),
            "offsets_um": [float(o) for o in np.asarray(offsets, float).reshape(-1)], "grid": grid,
            "channel_names": list(channel_names), "qc": None,
        }
        g.attrs["ntc"] = store._ntc
        store._write_ngff(fmt, pixel_um=1.0)
        return store

    def _write_ngff(self, fmt=None, pixel_um: float = 1.0) -> None:
        from ome_zarr.format import FormatV04, FormatV05
        from ome_zarr.writer import write_multiscales_metadata

        from .projection import _layer_step

        if fmt is None:
            fmt = FormatV05() if self._ntc.get("ngff") == "0.5" else FormatV04()
        z = _layer_step(np.asarray(self._ntc["offsets_um"])) or 1.0
        axes = [{"name": "t", "type": "time"}, {"name": "c", "type": "channel"},
                {"name": "z", "type": "space", "unit": "micrometer"},
                {"name": "y", "type": "space", "unit": "micrometer"},
                {"name": "x", "type": "space", "unit": "micrometer"}]
        datasets = [{"path": "0", "coordinateTransformations": [
            {"type": "scale", "scale": [1.0, 1.0, float(z), float(pixel_um), float(pixel_um)]}]}]
        write_multiscales_metadata(self._group, datasets, fmt=fmt, axes=axes, name="projection")
        omero = {"channels": [{"label": n, "active": True} for n in self._ntc["channel_names"]]}
        attrs = dict(self._group.attrs)
        if "ome" in attrs:
            attrs["ome"] = dict(attrs["ome"], omero=omero)
        else:
            attrs["omero"] = omero
        self._group.attrs.update(attrs)

    # ---- frames
    @property
    def shape(self) -> tuple:
        return tuple(self._group["0"].shape)

    @property
    def n_frames(self) -> int:
        return self.shape[0]

    @property
    def parameters(self) -> dict:
        return dict(self._ntc.get("parameters") or {})

    def status(self) -> np.ndarray:
        """(T,) uint8: 0 not done, 1 complete, 2 failed."""
        return np.asarray(self._group["status"][:])

    def write_frame(self, t: int, projection: Projection | None, mesh: Mesh | None, qc: dict) -> int:
        """Write every array of frame ``t``, then its status (complete, or failed without a projection)."""
        import zarr

        t = int(t)
        self._group["status"][t] = NOT_DONE  # a rewrite: not complete until everything is written
        if projection is not None:
            self._group["0"][t] = projection.data
            self._group["positions"][t] = projection.positions
            self._group["normals"][t] = projection.normals
        else:
            for nm in ("0", "positions", "normals"):
                a = self._group[nm]
                a[t] = np.full(a.shape[1:], np.nan, np.float32)
        fg = zarr.open_group(str(self.path / "frames" / f"{t:04d}"), mode="w",
                             zarr_format=self._group.metadata.zarr_format)
        if mesh is not None:
            arrays = {"vertices": mesh.vertices, "faces": mesh.faces}
            if mesh.uv is not None:
                arrays.update(uv=mesh.uv, uv_faces=mesh.uv_faces)
            for nm, a in arrays.items():
                a = np.ascontiguousarray(a)
                fg.create_array(nm, shape=a.shape, dtype=a.dtype, chunks=a.shape or (1,))[...] = a
        meta = {}
        if projection is not None:
            from .projection import nominal_pixel_size

            meta = {"spacing_um_zyx": None if projection.spacing is None else [float(s) for s in projection.spacing],
                    "pixel_um": nominal_pixel_size(projection.positions),
                    "metadata": _json_safe(projection.metadata)}
        fg.attrs.update({"qc": _json_safe(qc), "projection": meta, "has_mesh": mesh is not None})
        status = COMPLETE if projection is not None else FAILED
        self._group["status"][t] = status  # last: the frame counts only now
        return status

    def _frame_attrs(self, t: int) -> dict:
        import zarr

        try:
            return dict(zarr.open_group(str(self.path / "frames" / f"{t:04d}"), mode="r").attrs)
        except FileNotFoundError:
            return {}

    def _check_t(self, t) -> int:
        n = self.n_frames
        if t is None:
            if n != 1:
                raise InputError(f"{self.path}: a movie of {n} frames; pass t= (0 to {n - 1}) to choose one")
            t = 0
        t = int(t)
        if not -n <= t < n:
            raise InputError(f"{self.path}: t={t} out of range for {n} frames")
        return t % n

    def projection(self, t=None) -> Projection:
        """Frame ``t`` as a :class:`Projection` with its own positions and normals."""
        t = self._check_t(t)
        st = int(self._group["status"][t])
        if st != COMPLETE:
            why = "failed" if st == FAILED else "is not complete (run batch_project again with resume=True)"
            raise InputError(f"{self.path}: frame {t} {why}")
        fa = self._frame_attrs(t)
        pm = fa.get("projection") or {}
        meta = dict(pm.get("metadata") or {})
        meta["qc"] = fa.get("qc")
        return Projection(
            data=self._group["0"][t], positions=self._group["positions"][t], normals=self._group["normals"][t],
            offsets=np.asarray(self._ntc["offsets_um"]), grid=self._ntc["grid"],
            spacing=pm.get("spacing_um_zyx"), channel_names=list(self._ntc["channel_names"]), metadata=meta,
        )

    def mesh(self, t) -> Mesh | None:
        """The transferred mesh of frame ``t`` (with its UV map), None where the frame has none."""
        import zarr

        t = self._check_t(t)
        try:
            fg = zarr.open_group(str(self.path / "frames" / f"{t:04d}"), mode="r")
        except FileNotFoundError:
            return None
        if not fg.attrs.get("has_mesh"):
            return None
        kw = {nm: np.asarray(fg[nm][...]) for nm in ("vertices", "faces", "uv", "uv_faces") if nm in fg}
        return Mesh(**kw)

    def qc(self):
        """The QC table (one row per frame written so far), a pandas DataFrame."""
        from ..transfer import qc_table

        rows = [self._frame_attrs(t).get("qc") for t in range(self.n_frames)]
        return qc_table([r for r in rows if r])

    def data(self):
        """The (T, C, L, H, W) projection as a lazy dask array."""
        import dask.array as da

        return da.from_zarr(self._group["0"])

    def finish(self) -> None:
        """Write the QC table and the median nominal pixel size once every frame is done."""
        sizes = [((self._frame_attrs(t).get("projection") or {}).get("pixel_um")) for t in range(self.n_frames)]
        sizes = [s for s in sizes if s]
        self._write_ngff(pixel_um=float(np.median(sizes)) if sizes else 1.0)
        table = self.qc()
        self._ntc["qc"] = _json_safe(table.to_dict("list"))
        self._group.attrs["ntc"] = self._ntc

    # ---- tissue flow (written by flow_movie): one entry per frame pair t -> t+1
    def write_flow(self, k: int, maps: dict, *, n_pairs: int, parameters: dict, summary: dict) -> None:
        """Write the flow maps of frame pair ``k`` (``velocity`` (3, H, W), the others (H, W)),
        then ``flow_status[k]`` = complete; the arrays are made on the first call."""
        k = int(k)
        g = self._group
        _, _, _, h, w = self.shape
        zf = g.metadata.zarr_format
        th, tw = min(TILE, h), min(TILE, w)
        if "flow_status" not in g or g["flow_status"].shape[0] != n_pairs:
            kw = dict(fill_value=np.nan, dtype="float32", overwrite=True)
            if zf == 2:
                kw["chunk_key_encoding"] = {"name": "v2", "separator": "/"}
            for nm, a in maps.items():
                a = np.asarray(a)
                shape = (n_pairs,) + a.shape
                chunks = (1,) + a.shape[:-2] + (th, tw)
                kw2 = dict(kw)
                if zf == 3:
                    kw2["dimension_names"] = ["t", "axis", "y", "x"] if a.ndim == 3 else ["t", "y", "x"]
                g.create_array(nm, shape=shape, chunks=chunks, **kw2)
            g.create_array("flow_status", shape=(n_pairs,), chunks=(1,), dtype="uint8", fill_value=0, overwrite=True)
            self._ntc["flow"] = {"parameters": _json_safe(parameters), "arrays": sorted(maps), "summary": []}
        g["flow_status"][k] = NOT_DONE
        for nm, a in maps.items():
            g[nm][k] = np.asarray(a, dtype=np.float32)
        flow = dict(self._ntc.get("flow") or {})
        rows = [r for r in flow.get("summary", []) if r.get("pair") != k] + [_json_safe(summary)]
        flow["summary"] = sorted(rows, key=lambda r: r.get("pair", 0))
        self._ntc["flow"] = flow
        g.attrs["ntc"] = self._ntc
        g["flow_status"][k] = COMPLETE  # last: the pair counts only now

    def clear_flow_status(self) -> None:
        """Mark every frame pair's flow not done (a new flow run starts)."""
        if "flow_status" in self._group:
            self._group["flow_status"][:] = NOT_DONE

    def flow_status(self) -> np.ndarray:
        """(T-1,) uint8 per frame pair: 0 not done, 1 complete; empty without flow."""
        if "flow_status" not in self._group:
            return np.zeros(0, np.uint8)
        return np.asarray(self._group["flow_status"][:])

    def flow_arrays(self) -> dict:
        """name -> the store's (T-1, ...) flow array (zarr, lazy)."""
        names = (self._ntc.get("flow") or {}).get("arrays", [])
        return {nm: self._group[nm] for nm in names if nm in self._group}

    def flow_table(self):
        """The per-pair flow summary (pandas DataFrame) written by flow_movie."""
        import pandas as pd

        return pd.DataFrame((self._ntc.get("flow") or {}).get("summary", []))

    def remove_partial_files(self) -> None:
        """Temporary chunk files a killed writer left behind (zarr renames them into place)."""
        for q in self.path.rglob("*.partial"):
            q.unlink(missing_ok=True)


def lock_path(path) -> Path:
    p = Path(os.fspath(path))
    return p.with_name(p.name + ".lock")


def lock_store(path) -> int:
    """Take the exclusive lock of the store at ``path``; returns the file descriptor to close.

    A second run on the same store gets :class:`StoreBusyError`. The lock file lies beside the
    store so that ``overwrite=True`` can replace the store while holding it.
    """
    import fcntl

    lp = lock_path(path)
    fd = os.open(lp, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        try:
            who = lp.read_text().strip()
        except OSError:
            who = "?"
        raise StoreBusyError(
            f"out: {Path(os.fspath(path))} is being written by another run ({who}); wait for it to end or stop it"
        ) from None
    os.ftruncate(fd, 0)
    os.write(fd, f"pid {os.getpid()} on {os.uname().nodename}".encode())
    return fd


def open_movie(path) -> MovieStore:
    """Open a movie store written by :func:`~napari_tissue_cartography.batch_project` (read only).

    ``store.projection(t)``, ``store.mesh(t)``, ``store.qc()``, ``store.status()``,
    ``store.data()`` (lazy), ``store.parameters``.
    """
    p = Path(os.fspath(path))
    if not p.exists():
        from ..errors import InputFileNotFoundError

        raise InputFileNotFoundError(f"{p}: no such movie store", p)
    return MovieStore(p, "r")


def remove_store(path) -> None:
    """Delete a movie store (``overwrite=True``); refuses a folder that is not one."""
    import shutil

    p = Path(os.fspath(path))
    if not p.exists():
        return
    try:
        MovieStore(p, "r")
    except InputError:
        raise OutputExistsError(f"out: {p} exists and is not a movie store; remove it yourself", p) from None
    shutil.rmtree(p)
