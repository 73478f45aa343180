"""Reading tif volumes (ImageJ hyperstacks, OME-TIFF, plain tifs) for :func:`.volume.read_volume`:
spacing from the metadata, memory maps and dask for large files, truncation detected."""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import InputError
from ._axes import _axes_to_czyx, unit_to_um


@contextmanager
def _tifffile_errors(path):
    """Turn tifffile's logged parse errors (it logs, then returns a partial series) into one
    :class:`InputError`."""
    records: list[logging.LogRecord] = []

    class _H(logging.Handler):
        def emit(self, record):
            records.append(record)

    h = _H(level=logging.WARNING)
    log = logging.getLogger("tifffile")
    log.addHandler(h)
    try:
        yield records
    finally:
        log.removeHandler(h)


def _tif_spacing(tf, series, path):
    """(z, y, x) µm with None where the file says nothing, and channel names (or None)."""
    sz = sy = sx = None
    names = None
    page = series.pages[0] if len(series.pages) else tf.pages[0]
    if tf.is_ome and tf.ome_metadata:
        try:
            root = ET.fromstring(tf.ome_metadata)
        except ET.ParseError as exc:
            raise InputError(f"{path}: OME-XML metadata does not parse ({exc})") from None
        pix = next((el for el in root.iter() if el.tag.endswith("}Pixels") or el.tag == "Pixels"), None)
        if pix is not None:
            vals = []
            for ax in "ZYX":
                v = pix.get(f"PhysicalSize{ax}")
                f = unit_to_um(pix.get(f"PhysicalSize{ax}Unit", "µm"))
                vals.append(float(v) * f if v is not None and f is not None and float(v) > 0 else None)
            sz, sy, sx = vals
            chans = [el for el in pix if el.tag.endswith("Channel")]
            if chans and all(c.get("Name") for c in chans):
                names = [c.get("Name").strip() for c in chans]
    if tf.is_imagej and tf.imagej_metadata is not None:
        md = tf.imagej_metadata
        f = unit_to_um(md.get("unit"))
        if f is not None:  # ImageJ keeps the unit in its description, ResolutionUnit is NONE
            if sz is None and md.get("spacing"):
                sz = float(md["spacing"]) * f
            ry, rx = _resolution(page)
            if sy is None and ry is not None:
                sy = f / ry
            if sx is None and rx is not None:
                sx = f / rx
    if sy is None and sx is None:
        # Plain TIFF: resolution tags with a real unit (2 = inch, 3 = centimeter).
        unit = page.tags.get("ResolutionUnit")
        unit = None if unit is None else int(unit.value)
        f = {2: 25400.0, 3: 1e4}.get(unit)
        if f is not None:
            ry, rx = _resolution(page)
            sy = None if ry is None else f / ry
            sx = None if rx is None else f / rx
    return (sz, sy, sx), names


def _resolution(page):
    """(pixels per unit along Y, along X) from the TIFF tags, None where absent or zero."""
    out = []
    for tag in ("YResolution", "XResolution"):
        t = page.tags.get(tag)
        if t is None:
            out.append(None)
            continue
        v = t.value
        if isinstance(v, tuple):
            r = v[0] / v[1] if len(v) == 2 and v[1] else 0.0
        else:
            r = float(v)
        out.append(r if r and np.isfinite(r) and r > 0 else None)
    return tuple(out)


def _check_tif_extent(tf, series, path, size):
    """The image data must lie inside the file (a truncated file fails here, also when the
    data are memory-mapped or read lazily)."""
    end = 0
    if series.dataoffset is not None:
        end = series.dataoffset + series.nbytes
    else:
        for pg in series.pages:
            if pg is None:
                raise InputError(f"{path}: missing image page (truncated or corrupted file)")
            offs = getattr(pg, "dataoffsets", ())
            cnts = getattr(pg, "databytecounts", ())
            if len(offs) and len(cnts):
                end = max(end, max(o + c for o, c in zip(offs, cnts)))
    if end > size:
        raise InputError(
            f"{path}: truncated file: the image data end at byte {end}, the file has {size} bytes"
        )


def _read_tif(path: Path, axes, t, lazy, lazy_bytes, memmap_bytes):
    import tifffile

    size = path.stat().st_size
    with _tifffile_errors(path) as logged:
        try:
            tf = tifffile.TiffFile(path)
        except Exception as exc:  # tifffile raises several types for broken files
            raise InputError(f"{path}: not a readable tif ({type(exc).__name__}: {exc})") from None
    try:
        with _tifffile_errors(path) as logged2:
            if not tf.series:
                raise InputError(f"{path}: the tif contains no image")
            series = tf.series[0]
            s_axes, s_shape = series.axes, tuple(series.shape)
            if logged or logged2:
                msg = "; ".join(r.getMessage() for r in (logged + logged2))[:300]
                raise InputError(f"{path}: truncated or corrupted tif ({msg})")
            if tf.is_imagej and tf.imagej_metadata and tf.imagej_metadata.get("images"):
                planes = int(np.prod(s_shape)) // max(1, int(np.prod(series.keyframe.shape)))
                if planes < int(tf.imagej_metadata["images"]):
                    raise InputError(
                        f"{path}: truncated tif: {planes} of the {tf.imagej_metadata['images']} images "
                        "its ImageJ metadata announce"
                    )
            _check_tif_extent(tf, series, path, size)
            spacing, names = _tif_spacing(tf, series, path)
            imagej_labels = (tf.imagej_metadata or {}).get("Labels") if tf.is_imagej else None
            data = None
            want_map = lazy or (lazy is None and series.nbytes > memmap_bytes)
            if want_map and _is_memmappable(series):
                try:
                    data = tifffile.memmap(path, series=0, mode="r")
                except (ValueError, OSError):
                    data = None  # e.g. non-native layouts tifffile cannot map: read instead
                if data is not None and tuple(data.shape) != s_shape:
                    data = data.reshape(s_shape)
                if data is not None and not data.dtype.isnative:
                    # ImageJ writes big-endian; downstream kernels want native numbers.
                    native = data.dtype.newbyteorder("=")
                    if lazy or (lazy is None and series.nbytes > lazy_bytes):
                        import dask.array as da

                        data = da.from_array(data, chunks=(1,) * (data.ndim - 2) + data.shape[-2:]).astype(native)
                    else:
                        data = np.asarray(data).astype(native)
            if data is None:
                if lazy or (lazy is None and series.nbytes > lazy_bytes):
                    data = _lazy_tif(path, series)
                else:
                    try:
                        data = series.asarray()
                    except Exception as exc:
                        raise InputError(
                            f"{path}: could not read the image data ({type(exc).__name__}: {exc})"
                        ) from None
            if logged2:
                msg = "; ".join(r.getMessage() for r in logged2)[:300]
                raise InputError(f"{path}: truncated or corrupted tif ({msg})")
    finally:
        tf.close()
    if tuple(data.shape) != s_shape:
        raise InputError(f"{path}: read shape {tuple(data.shape)}, expected {s_shape} (corrupted file?)")
    src_axes = s_axes if axes is None else axes
    if axes is not None and len(axes) != len(s_shape):
        raise InputError(f"{path}: axes={axes!r} has {len(axes)} letters for the {len(s_shape)}D image {s_shape}")
    out = _axes_to_czyx(data, src_axes, path, t)
    if names is None and "C" in src_axes.upper():
        names = _imagej_channel_names(imagej_labels, out.shape[0])
    return out, spacing, names


def _imagej_channel_names(labels, n: int) -> list[str] | None:
    """Channel names from ImageJ's ``Labels`` (one label per plane, channels fastest), or None.

    ImageJ (and tifffile's ``metadata={"Labels": [...]}``) stores one label per image plane;
    they name the channels when there is one label per channel, or when the labels repeat
    with the channel period (the same names on every Z plane). Per-plane labels that differ
    between planes (slice names) are not channel names.
    """
    if not labels or isinstance(labels, (str, bytes)) or n < 1:
        return None
    labels = [str(x).strip() for x in labels]
    if len(labels) < n or len(labels) % n:
        return None
    names = labels[:n]
    if any(labels[k] != names[k % n] for k in range(len(labels))):
        return None
    if not all(names) or len(set(names)) != n:
        return None
    return names


def _is_memmappable(series) -> bool:
    try:
        return bool(series.keyframe.is_memmappable) and series.dataoffset is not None
    except AttributeError:
        return False


def _lazy_tif(path: Path, series):
    """A dask array reading one tif page at a time (for compressed files)."""
    import dask
    import dask.array as da
    import tifffile

    page_shape = tuple(series.keyframe.shape)
    n = int(np.prod(series.shape)) // max(1, int(np.prod(page_shape)))

    def load(i):
        return tifffile.imread(path, series=0, key=i)

    blocks = [da.from_delayed(dask.delayed(load)(i), shape=page_shape, dtype=series.dtype) for i in range(n)]
    return da.stack(blocks).reshape(tuple(series.shape))


# -- h5 / ilastik -------------------------------------------------------------------------------
