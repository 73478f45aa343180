"""Volumes from files: tif (ImageJ / OME / plain), HDF5, ilastik exports, ``.npy``, OME-Zarr.

Every reader returns a :class:`~napari_tissue_cartography.types.Volume`: data ``(C, Z, Y, X)``
(channel first; a 2D image becomes ``Z = 1``), ``spacing`` in µm along (Z, Y, X).

Axes come from the file's metadata (tifffile's ``series.axes`` for ImageJ / OME / shaped tifs,
``axistags`` for ilastik); where a file has none, the layout is inferred only where it is
unambiguous, and otherwise the reader asks for ``axes=``. The spacing comes from ImageJ
(``spacing`` + ``unit`` + the X/Y resolution tags), OME (``PhysicalSize{X,Y,Z}`` and their
units), TIFF resolution tags in cm / inch, ilastik ``axistags`` resolutions or the HDF5
attribute ``element_size_um``; units are converted to µm. A file without a spacing gets 1 µm
per voxel and an :class:`~napari_tissue_cartography.io.obj.InputWarning`; an explicit
``spacing=`` always wins (and silences the warning).

Large files are not copied into memory: uncompressed tifs above :data:`MEMMAP_BYTES` are
memory-mapped (read-only numpy memmap), compressed tifs and HDF5 datasets above
:data:`LAZY_BYTES` become dask arrays that read on access (``lazy=True`` forces either). Truncated or corrupted files raise
:class:`~napari_tissue_cartography.types.InputError` instead of returning a partial image.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..types import Volume
from ..errors import InputFileNotFoundError, InputWarning
from ._files import _check_input_path
from ._axes import _MAGIC_H5, _MAGIC_NPY, _MAGIC_TIF, _axes_to_czyx, _check_axes, _volume, _warn, unit_to_um  # noqa: F401 -- unit_to_um is public here
from ._tif import _read_tif

# The error / warning types of the readers live in .obj (shared with the OBJ reader).
__all__ = ["read_volume", "read_ilastik", "n_frames", "unit_to_um", "InputFileNotFoundError", "InputWarning", "LAZY_BYTES", "MEMMAP_BYTES"]

#: Uncompressed tifs above this many bytes are memory-mapped (read-only) instead of read.
MEMMAP_BYTES = 1 << 28
#: Compressed tifs and HDF5 datasets above this many bytes are loaded lazily with dask.
LAZY_BYTES = 1 << 30


def _h5_datasets(f) -> list[str]:
    import h5py

    names: list[str] = []
    f.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
    return names


def _parse_axistags(raw, path, dset_name, ndim):
    """Axis letters (upper case, tifffile codes) and per-axis resolution from ilastik axistags."""
    if isinstance(raw, np.ndarray):
        raw = raw.reshape(-1)[0] if raw.size else ""
    if isinstance(raw, (bytes, np.bytes_)):
        raw = bytes(raw).decode("utf-8", "replace")
    try:
        tags = json.loads(str(raw))
        axes = tags["axes"]
        keys = [str(a["key"]).lower() for a in axes]
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(
            f"{path}: dataset {dset_name!r}: attribute 'axistags' is not ilastik axistags JSON ({exc})"
        ) from None
    if len(keys) != ndim:
        raise InputError(
            f"{path}: dataset {dset_name!r}: axistags name {len(keys)} axes ({''.join(keys)}) for {ndim}D data"
        )
    bad = [k for k in keys if k not in "tzyxc" or len(k) != 1]
    if bad:
        raise InputError(f"{path}: dataset {dset_name!r}: unknown axis key {bad[0]!r} in axistags")
    res = {}
    for k, a in zip(keys, axes):
        try:
            r = float(a.get("resolution", 0) or 0)
        except (TypeError, ValueError):
            r = 0.0
        if r > 0 and np.isfinite(r):
            res[k] = r
    return "".join(keys).upper(), res


def _infer_ilastik_axes(shape, path, dset_name) -> str:
    """Axes of an ilastik export without axistags: the last axis, when small, is classes."""
    nd = len(shape)
    spatial = shape[max(0, nd - 4) : nd - 1]  # the axes before the last, time excluded
    small_last = nd > 2 and shape[-1] <= 16 and shape[-1] < min(spatial)
    if nd == 5 and small_last:
        return "TZYXC"
    if nd == 4 and small_last:
        return "ZYXC"
    if nd == 4 and shape[0] <= 16 and shape[0] < min(shape[1:]):
        return "CZYX"
    if nd == 3 and small_last:
        return "YXC"
    if nd == 3:
        return "ZYX"
    if nd == 2:
        return "YX"
    raise InputError(
        f"{path}: dataset {dset_name!r} of shape {tuple(shape)} has no axistags and no small channel "
        "axis to infer the layout from; pass axes= (e.g. 'TZYXC')"
    )


def _maybe_lazy(dset, lazy, lazy_bytes):
    if lazy or (lazy is None and dset.size * dset.dtype.itemsize > lazy_bytes):
        import dask.array as da

        return da.from_array(dset, chunks=dset.chunks or "auto")
    return dset[()]


def _open_h5(path: Path):
    import h5py

    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise InputError(f"{path}: not a readable HDF5 file ({exc})") from None


def read_ilastik(
    path,
    spacing=None,
    *,
    t: int | None = None,
    dataset: str = "exported_data",
    axes: str | None = None,
    lazy: bool | None = None,
    split_labels: bool = True,
) -> Volume:
    """Read an ilastik export (HDF5 ``exported_data``): one channel per class.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.h5`` file ilastik wrote (pixel classification probabilities, simple
        segmentation, ...).
    spacing : float or (3,) float, optional
        µm per voxel (Z, Y, X); overrides the ``resolution`` entries of the axistags.
    t : int, optional
        Frame to read when the export has a time axis (required then).
    dataset : str, default "exported_data"
        Name of the dataset inside the file.
    axes : str, optional
        Axis letters of the dataset (e.g. ``"zyxc"``), overriding the axistags.
    lazy : bool, optional
        True: a dask array reading on access; False: load into memory; None (default):
        lazy above :data:`LAZY_BYTES`.
    split_labels : bool, default True
        A "simple segmentation" export (one integer channel, label ``k + 1`` = class ``k``)
        becomes one uint8 0/1 channel per class, like a probability export (in-memory data
        only; a lazily loaded label image stays one channel).

    Returns
    -------
    Volume
        ``data`` (C, Z, Y, X), one channel per class (``channel_names`` ``"class 0"``, ...);
        ``spacing`` from the axistags resolutions where they are > 0, else 1 µm with a warning.

    Notes
    -----
    The axis order comes from the dataset's ``axistags`` attribute (stored as str or bytes;
    any order such as zyxc, tzyxc, czyx). Without it: the last axis is the class axis when it
    is small (<= 16 and smaller than the others), so 5D is tzyxc, 4D zyxc, 3D yxc; a 4D array
    with a small first axis is czyx; a 3D one otherwise zyx.

    Raises
    ------
    InputError
        File missing (:class:`InputFileNotFoundError`) or not HDF5, no ``exported_data``
        (the message lists the datasets found), malformed axistags, a time axis without ``t``.
    """
    p = _check_input_path(path)
    axes = _check_axes(axes)
    f = _open_h5(p)
    close = True
    try:
        if dataset not in f:
            found = _h5_datasets(f)
            raise InputError(
                f"{p}: no dataset {dataset!r} (not an ilastik export?); datasets in the file: "
                f"{found[:10] if found else 'none'}"
            )
        dset = f[dataset]
        if not hasattr(dset, "shape") or not hasattr(dset, "dtype"):
            raise InputError(f"{p}: {dataset!r} is a group, not a dataset")
        if dset.ndim < 2:
            raise InputError(f"{p}: dataset {dataset!r} has shape {dset.shape}; expected an image")
        res: dict = {}
        if axes is not None:
            ax = axes.upper()
        elif "axistags" in dset.attrs:
            ax, res = _parse_axistags(dset.attrs["axistags"], p, dataset, dset.ndim)
        else:
            ax = _infer_ilastik_axes(dset.shape, p, dataset)
        data = _maybe_lazy(dset, lazy, LAZY_BYTES)
        close = not hasattr(data, "dask")  # a lazy array keeps the file open
        arr = _axes_to_czyx(data, ax, p, t, where=f"dataset {dataset!r}")
    finally:
        if close:
            f.close()
    names = [f"class {i}" for i in range(arr.shape[0])]
    is_labels = arr.shape[0] == 1 and np.issubdtype(arr.dtype, np.integer) and isinstance(arr, np.ndarray)
    if split_labels and is_labels:
        # "Simple segmentation" export: one label image (1 = class 0, 2 = class 1, ...);
        # split it into one 0/1 channel per class like a probability export.
        n_cls = int(arr.max(initial=0))
        if n_cls > 64:
            raise InputError(
                f"{p}: dataset {dataset!r} holds {n_cls} label values; not an ilastik class "
                "segmentation (pass split_labels=False to read it as one channel)"
            )
        arr = np.stack([(arr[0] == k + 1).astype(np.uint8) for k in range(max(n_cls, 1))])
        names = [f"class {i}" for i in range(arr.shape[0])]
    sp = _final_spacing(p, spacing, (res.get("z"), res.get("y"), res.get("x")), arr.shape)
    return _volume(p, arr, sp, names)


def _read_h5(path: Path, dataset, axes, t, lazy, lazy_bytes):
    f = _open_h5(path)
    close = True
    try:
        if dataset is None and "exported_data" in f:
            dataset = "exported_data"
        if dataset == "exported_data":
            return None  # the caller reads it as an ilastik export
        found = _h5_datasets(f)
        if dataset is None:
            img = [n for n in found if f[n].ndim >= 3]
            if len(img) != 1:
                raise InputError(
                    f"{path}: {'no' if not img else len(img)} 3D+ datasets; pass dataset= one of {found[:10]}"
                )
            dataset = img[0]
        if dataset not in f or not hasattr(f[dataset], "shape"):
            raise InputError(f"{path}: no dataset {dataset!r}; datasets in the file: {found[:10] if found else 'none'}")
        dset = f[dataset]
        res: dict = {}
        if axes is not None:
            ax = axes.upper()
        elif "axistags" in dset.attrs:
            ax, res = _parse_axistags(dset.attrs["axistags"], path, dataset, dset.ndim)
        elif dset.ndim == 3:
            ax = "ZYX"
        elif dset.ndim == 4:
            ax = "QQYX"
        else:
            ax = "Q" * (dset.ndim - 2) + "YX"
        sp = [res.get(k) for k in "zyx"]
        el = dset.attrs.get("element_size_um")
        if el is not None and np.size(el) == 3 and all(s is None for s in sp):
            sp = [float(v) if float(v) > 0 else None for v in np.ravel(el)]
        data = _maybe_lazy(dset, lazy, lazy_bytes)
        close = not hasattr(data, "dask")
        arr = _axes_to_czyx(data, ax, path, t, where=f"dataset {dataset!r}")
        return arr, tuple(sp), None
    finally:
        if close:
            f.close()


# -- entry point --------------------------------------------------------------------------------


def _final_spacing(path, spacing, found, shape):
    if spacing is not None:
        return spacing
    if all(s is not None for s in found):
        return found
    missing = "".join(a for a, s in zip("ZYX", found) if s is None)
    if shape[1] == 1 and missing == "Z":
        return (1.0,) + tuple(found[1:])  # a single plane: z spacing is irrelevant
    _warn(
        f"{path}: no voxel size for axis {', '.join(missing)} in the file; assuming 1 µm "
        "(pass spacing=(z, y, x) in µm to set it)"
    )
    return tuple(1.0 if s is None else s for s in found)


def _stored_axes(p: Path, axes, dataset) -> tuple[str, tuple]:
    """Axis letters and shape of the array a file stores (before any rearranging)."""
    with open(p, "rb") as fh:
        head = fh.read(8)
    if head[:4] in _MAGIC_TIF:
        import tifffile

        try:
            with tifffile.TiffFile(p) as tf:
                if not tf.series:
                    raise InputError(f"{p}: the tif contains no image")
                ax, shape = tf.series[0].axes, tuple(tf.series[0].shape)
        except InputError:
            raise
        except Exception as exc:  # tifffile raises several types for broken files
            raise InputError(f"{p}: not a readable tif ({type(exc).__name__}: {exc})") from None
    elif head == _MAGIC_H5:
        with _open_h5(p) as f:
            name = dataset
            if name is None:
                if "exported_data" in f:
                    name = "exported_data"
                else:
                    img = [n for n in _h5_datasets(f) if f[n].ndim >= 3]
                    name = img[0] if len(img) == 1 else None
            if name is None or name not in f or not hasattr(f[name], "shape"):
                return "", ()  # read_volume says what is missing
            dset = f[name]
            shape = tuple(dset.shape)
            if axes is None and "axistags" in dset.attrs:
                ax, _ = _parse_axistags(dset.attrs["axistags"], p, name, dset.ndim)
            elif axes is None and name == "exported_data":
                ax = _infer_ilastik_axes(shape, p, name)
            else:
                ax = ""
    elif head[:6] == _MAGIC_NPY:
        try:
            shape = tuple(np.load(p, mmap_mode="r", allow_pickle=False).shape)
        except (ValueError, OSError) as exc:
            raise InputError(f"{p}: not a readable .npy file ({exc})") from None
        ax = ""
    else:
        return "", ()
    if axes is not None:
        ax = axes
    return ax.upper(), shape


def n_frames(path, *, axes: str | None = None, dataset: str | None = None) -> int:
    """Number of time points of a volume file (1 when it has no time axis).

    Reads only the metadata. The time axis is the ``T`` of the file's axes (ImageJ / OME
    hyperstacks, ilastik ``axistags``, a 5D ilastik export without them) or of ``axes=``;
    the frames are read with ``read_volume(path, t=k)`` (or :func:`read_ilastik`).

    Parameters
    ----------
    path : str or os.PathLike
        A tif, HDF5 / ilastik file, ``.npy`` array or OME-Zarr folder, as :func:`read_volume` takes.
    axes : str, optional
        Axis letters of the stored array, overriding the metadata (as in :func:`read_volume`).
    dataset : str, optional
        HDF5 dataset name (default as in :func:`read_volume`).

    Returns
    -------
    int
        The length of the time axis; 1 for a file without one (or whose layout
        :func:`read_volume` would refuse: it says why when it reads the file).

    Raises
    ------
    InputError
        Missing file, a tif or HDF5 file that cannot be opened, malformed axistags.
    """
    from .zarr import is_ome_zarr, ome_zarr_n_frames

    if is_ome_zarr(path):
        return ome_zarr_n_frames(path, axes)
    p = _check_input_path(path)
    ax, shape = _stored_axes(p, _check_axes(axes), dataset)
    if "T" not in ax or len(ax) != len(shape):
        return 1
    return int(shape[ax.index("T")])


def read_volume(
    path,
    spacing=None,
    *,
    axes: str | None = None,
    t: int | None = None,
    dataset: str | None = None,
    lazy: bool | None = None,
) -> Volume:
    """Read a 3D (or 2D, multichannel, time-lapse frame) image into a ``(C, Z, Y, X)`` Volume.

    Parameters
    ----------
    path : str or os.PathLike
        A tif (ImageJ hyperstack, OME-TIFF or plain), an HDF5 file (an ilastik export is read
        with :func:`read_ilastik`), a ``.npy`` array, or an OME-Zarr image folder (NGFF 0.4 /
        0.5: level 0 of the multiscales, axes and µm scale from its metadata, only frame ``t``
        read). The format is recognised by content.
    spacing : float or (3,) float, optional
        µm per voxel along (Z, Y, X); overrides the file's metadata.
    axes : str, optional
        Axis letters of the stored array (``T``, ``Z``, ``C``, ``Y``, ``X``, ``S`` = RGB
        samples), e.g. ``"ZCYX"``; overrides the metadata. Needed for files whose layout
        cannot be inferred (e.g. a 5D/6D tif without axis metadata).
    t : int, optional
        Frame of a time-lapse file (required when the file has a time axis longer than 1).
    dataset : str, optional
        HDF5 dataset name (default: ``exported_data`` if present, else the only 3D+ dataset).
    lazy : bool, optional
        None (default): read small files into memory, memory-map uncompressed tifs above
        :data:`MEMMAP_BYTES` (256 MiB) and load compressed tifs and HDF5 datasets above
        :data:`LAZY_BYTES` (1 GiB) lazily with dask; True: always memory-map (read-only) or
        dask; False: always read into memory.

    Returns
    -------
    Volume
        ``data`` (C, Z, Y, X) numpy array, read-only numpy memmap or dask array;
        ``spacing`` µm (Z, Y, X); ``channel_names`` (OME channel names where present).

    Raises
    ------
    InputError
        Missing file (:class:`InputFileNotFoundError`, also a ``FileNotFoundError``), empty or
        unknown format, truncated or corrupted tif, ambiguous axes without ``axes=``, a time
        axis without ``t=``, HDF5 without a suitable dataset. Messages name the file.

    Examples
    --------
    The organoid of the reference data is stored (Z, C, Y, X) with ImageJ metadata::

        vol = read_volume("Neural_tube_organoid_DAPI_betaCat-small.tif")
        vol.shape    # (2, 31, 114, 114)
        vol.spacing  # array([3.3409..., 3.4125..., 3.4125...])
    """
    from .zarr import is_ome_zarr, read_ome_zarr

    if is_ome_zarr(path):  # an OME-Zarr image: level 0, only frame t is read
        p = Path(path)
        arr, found, names = read_ome_zarr(p, axes, t, lazy, LAZY_BYTES)
        sp = _final_spacing(p, spacing, found, arr.shape)
        if names is not None and len(names) != arr.shape[0]:
            names = None
        return Volume(arr, sp, names, path=str(p))
    p = _check_input_path(path)
    axes = _check_axes(axes)
    with open(p, "rb") as fh:
        head = fh.read(8)
    if not head:
        raise InputError(f"{p}: empty file")
    if head[:4] in _MAGIC_TIF:
        arr, found, names = _read_tif(p, axes, t, lazy, LAZY_BYTES, MEMMAP_BYTES)
    elif head == _MAGIC_H5:
        r = _read_h5(p, dataset, axes, t, lazy, LAZY_BYTES)
        if r is None:
            return read_ilastik(p, spacing, t=t, axes=axes, lazy=lazy)
        arr, found, names = r
    elif head[:6] == _MAGIC_NPY:
        try:
            data = np.load(p, mmap_mode="r" if lazy is not False else None, allow_pickle=False)
        except (ValueError, OSError) as exc:
            raise InputError(f"{p}: not a readable .npy file ({exc})") from None
        ax = axes or {2: "YX", 3: "ZYX", 4: "CZYX"}.get(data.ndim)
        if ax is None:
            raise InputError(f"{p}: {data.ndim}D array of shape {data.shape}; pass axes=")
        arr, found, names = _axes_to_czyx(data, ax, p, t), (None, None, None), None
    else:
        raise InputError(
            f"{p}: unknown file format (first bytes {head[:8]!r}); expected a tif, an HDF5 / ilastik "
            "file or a .npy array"
        )
    sp = _final_spacing(p, spacing, found, arr.shape)
    if names is not None and len(names) != arr.shape[0]:
        names = None
    return _volume(p, arr, sp, names)
