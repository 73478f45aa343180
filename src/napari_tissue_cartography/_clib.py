"""Loads the compiled projection kernels (``_ckernels.c``) and runs them on a thread pool.

The C library is built when the package is installed (``hatch_build.py``: ``pip install .``,
``pip install -e .`` or a wheel); it is a valid extension module, imported here only to find
its file, whose plain C functions are then called through :mod:`ctypes`. ctypes releases the
GIL during each call, so bands of one image run in parallel on :func:`pool`'s threads.

A source checkout used without installing (``PYTHONPATH=src``) has no library until
``python hatch_build.py`` builds it in place; the error says so.
"""

from __future__ import annotations

import ctypes
import os
import threading

from .errors import TissueCartographyError

__all__ = ["lib", "n_threads", "pool", "run_bands"]

_ABI_VERSION = 2
_lock = threading.Lock()
_lib = None
_pool = None

_P = ctypes.c_void_p
_I = ctypes.c_int64
_D = ctypes.c_double
_C = ctypes.c_int
_SIGNATURES = {
    "ntc_abi_version": (_I, []),
    "ntc_raster_boxes": (None, [_I, _P, _P, _D, _D, _D, _D, _I, _I, _I, _P, _P, _P]),
    "ntc_raster_fill": (None, [_I, _P, _P, _P, _P]),
    "ntc_raster_band": (_I, [_I, _I, _P, _P, _I, _P, _P, _P, _D, _D, _D, _D, _P, _C, _P, _I, _I, _I, _D, _D]),
    "ntc_boundary_band": (_I, [_I, _P, _P, _I, _D, _D, _D, _D, _D, _P, _C, _P, _P, _I, _I]),
    "ntc_sample_rows": (_C, [_I, _I, _P, _C, _I, _I, _I, _P, _P, _C, _I, _I, _P, _I, _P, _C, _P, _C]),
}


def lib() -> ctypes.CDLL:
    """The C library, loaded once, with its function signatures declared."""
    global _lib
    if _lib is None:
        with _lock:
            if _lib is None:
                _lib = _load()
    return _lib


def _load() -> ctypes.CDLL:
    try:
        from . import _ckernels
    except ImportError as e:
        raise TissueCartographyError(
            "the compiled projection kernels (napari_tissue_cartography._ckernels) are missing: "
            "install the package (pip install . / pip install -e ., which needs a C compiler for a "
            "source install) or, in a source checkout, run `python hatch_build.py`"
        ) from e
    cdll = ctypes.CDLL(_ckernels.__file__)
    for name, (res, args) in _SIGNATURES.items():
        fn = getattr(cdll, name)
        fn.restype = res
        fn.argtypes = args
    if cdll.ntc_abi_version() != _ABI_VERSION:
        raise TissueCartographyError(
            f"napari_tissue_cartography._ckernels ({_ckernels.__file__}) was built from another version "
            "of the package: reinstall it (or run `python hatch_build.py` in a source checkout)"
        )
    return cdll


def n_threads() -> int:
    """Threads the kernels use: ``NTC_NUM_THREADS`` if set, else ``NUMBA_NUM_THREADS`` (which
    set it when these kernels were numba's), else the CPUs this process may use."""
    for var in ("NTC_NUM_THREADS", "NUMBA_NUM_THREADS"):
        env = os.environ.get(var, "").strip()
        if env.isdigit() and int(env) > 0:
            return int(env)
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def pool():
    """The shared thread pool (started on first use, ``n_threads()`` workers)."""
    global _pool
    if _pool is None:
        with _lock:
            if _pool is None:
                from concurrent.futures import ThreadPoolExecutor

                _pool = ThreadPoolExecutor(max_workers=n_threads(), thread_name_prefix="ntc-kernels")
    return _pool


def _after_fork_in_child() -> None:
    # a forked child has none of the parent's pool threads (work queued there would wait
    # forever) and may have copied the lock held: start both afresh
    global _pool, _lock
    _pool = None
    _lock = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)


def run_bands(fn, n_bands: int, threads: bool) -> list:
    """``[fn(band) for band in range(n_bands)]``, on the pool when ``threads``."""
    if not threads or n_bands < 2:
        return [fn(b) for b in range(n_bands)]
    return list(pool().map(fn, range(n_bands)))
