"""``ntc doctor``: what a bug report needs to know about this installation.

Versions of the package and its dependencies, the Qt binding, whether OpenGL works (what napari
draws with), where numba caches the compiled kernels and whether they are cached, the data
paths, the platform, CPUs and memory. Nothing here raises: a probe that fails says why.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from importlib import metadata, util
from pathlib import Path

__all__ = ["collect", "format_report"]

#: distributions reported (the dependencies, the optional back-ends, the Qt bindings)
PACKAGES = (
    "napari-tissue-cartography", "numpy", "scipy", "scikit-image", "tifffile", "h5py", "libigl",
    "trimesh", "xatlas", "numba", "llvmlite", "matplotlib", "pandas", "dask", "distributed", "zarr",
    "ome-zarr", "scikit-learn", "lazy_loader", "magicgui", "napari", "npe2", "vispy", "qtpy",
    "superqt", "PyQt5", "PyQt6", "PySide2", "PySide6", "pymeshlab", "gpytoolbox",
    "fast-simplification",
)

# Run in a child process: a broken OpenGL driver can crash the process that tries it.
_GL_PROBE = r"""
import json, sys
from qtpy.QtGui import QOffscreenSurface, QOpenGLContext
from qtpy.QtWidgets import QApplication
app = QApplication.instance() or QApplication(sys.argv[:1])
ctx = QOpenGLContext()
if not ctx.create():
    print(json.dumps({"status": "failed: no OpenGL context could be created"})); sys.exit()
surf = QOffscreenSurface()
surf.setFormat(ctx.format())
surf.create()
if not ctx.makeCurrent(surf):
    print(json.dumps({"status": "failed: the OpenGL context could not be made current"})); sys.exit()
out = {"status": "ok", "version": "%d.%d" % (ctx.format().majorVersion(), ctx.format().minorVersion())}
try:
    from vispy.gloo import gl
    out.update(renderer=gl.glGetParameter(gl.GL_RENDERER), vendor=gl.glGetParameter(gl.GL_VENDOR),
               version=gl.glGetParameter(gl.GL_VERSION))
except Exception as exc:
    out["note"] = "vispy could not read the driver strings: %s" % exc
print(json.dumps(out))
"""


def has_display() -> bool:
    """A screen to open windows on: X11/Wayland on Linux, always on macOS and Windows."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def package_versions() -> dict:
    """``{distribution: version or None}`` for :data:`PACKAGES` (None: not installed)."""
    out = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def qt_binding() -> dict:
    """The binding qtpy picks and the Qt version, without creating an application."""
    try:
        import qtpy
    except Exception as exc:
        return {"binding": None, "qt": None, "status": f"qtpy unavailable: {exc}"}
    return {"binding": qtpy.API_NAME, "qt": qtpy.QT_VERSION, "status": "ok"}


def opengl(timeout: float = 30.0) -> dict:
    """OpenGL through Qt (an offscreen context): renderer, vendor and version, or why not."""
    if not has_display():
        return {"status": "no display"}
    try:
        res = subprocess.run([sys.executable, "-c", _GL_PROBE], capture_output=True, text=True,
                             timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"status": f"failed: the OpenGL probe took more than {timeout:g} s"}
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith("{")]
    if res.returncode != 0 or not lines:
        last = (res.stderr.strip().splitlines() or ["no output"])[-1]
        return {"status": f"failed (exit {res.returncode}): {last}"}
    return json.loads(lines[-1])


def _numba_modules() -> dict[str, int]:
    """The package's modules that keep numba kernels on disk: ``{path: number of kernels}``."""
    root = Path(util.find_spec("napari_tissue_cartography").origin).parent
    out = {}
    for src in sorted(root.rglob("*.py")):
        n = src.read_text(encoding="utf-8").count("@njit(cache=True")
        if n and src.name != "_doctor.py":
            out[str(src)] = n
    return out


def numba_cache() -> dict:
    """Where numba keeps the package's compiled kernels (the classifier's and the polyline
    simplification's; projection uses the C library, see :func:`compiled_kernels`), and how
    many of them are cached."""
    modules = _numba_modules()
    n_kernels = sum(modules.values())
    try:
        from numba.core.config import CACHE_DIR
        from numba.misc.appdirs import AppDirs
    except Exception as exc:
        return {"status": f"numba unavailable: {exc}", "kernels": n_kernels, "cached": 0, "dirs": []}
    # numba's own order: $NUMBA_CACHE_DIR, else __pycache__ beside the source when writable,
    # else a user-wide cache directory (its path mirrors the source's folder)
    user = Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)
    dirs = ([Path(CACHE_DIR)] if CACHE_DIR else []) + sorted({Path(m).parent / "__pycache__" for m in modules}) + [user]
    found = set()
    for d in dirs:
        if not d.is_dir():
            continue
        for m in modules:
            pattern = f"{Path(m).stem}.*.nbi"
            hits = d.glob(pattern) if d.name == "__pycache__" else d.rglob(pattern)
            found.update(p.name for p in hits)
    where = next((d for d in dirs if d.is_dir() and os.access(d, os.W_OK)), dirs[0])
    return {"status": "ok", "kernels": n_kernels, "cached": len(found), "dir": str(where),
            "dirs": [str(d) for d in dirs], "modules": modules}


def compiled_kernels() -> dict:
    """The projection's C library (``_ckernels``): its file, or why it does not load."""
    try:
        from . import _clib

        cdll = _clib.lib()
        return {"status": "ok", "path": str(cdll._name), "threads": _clib.n_threads()}
    except Exception as exc:
        return {"status": f"missing: {exc}"}


def data_paths() -> dict:
    """The reference data the tests and examples read, and where the package is installed."""
    import napari_tissue_cartography as pkg

    env = os.environ.get("NTC_SHARED_DATA")
    checkout = Path(pkg.__file__).resolve().parents[2]
    shared = Path(env) if env else checkout.parent / "shared" / "data"
    return {
        "package": str(Path(pkg.__file__).resolve().parent),
        "NTC_SHARED_DATA": env,
        "shared_data": str(shared),
        "shared_data_exists": shared.is_dir(),
        "sample": "built in (napari_tissue_cartography.datasets.synthetic_embryo)",
    }


def memory_bytes() -> dict:
    """Total and available memory in bytes (None where the platform does not say)."""
    total = avail = None
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        pass
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = int(line.split()[1]) * 1024
    except OSError:
        pass
    return {"total": total, "available": avail}


def collect(gl_timeout: float = 30.0) -> dict:
    """Everything ``ntc doctor`` reports, as a JSON-serialisable dict."""
    from ._version import __version__

    return {
        "version": __version__,
        "python": sys.version.split()[0],
        "executable": sys.executable,
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "memory": memory_bytes(),
        "packages": package_versions(),
        "qt": qt_binding(),
        "display": has_display(),
        "opengl": opengl(gl_timeout),
        "numba_cache": numba_cache(),
        "compiled_kernels": compiled_kernels(),
        "data": data_paths(),
    }


def _gib(n) -> str:
    return "unknown" if n is None else f"{n / 2**30:.1f} GiB"


def format_report(info: dict) -> str:
    """The text ``ntc doctor`` prints: one ``name: value`` line per fact."""
    gl = info["opengl"]
    if gl.get("status") == "ok":
        gl_text = f"{gl.get('version')} ({gl.get('renderer', '?')}, {gl.get('vendor', '?')})"
    else:
        gl_text = gl["status"]
    qt = info["qt"]
    nc = info["numba_cache"]
    if nc["status"] == "ok":
        cached = f"{nc['cached']} of {nc['kernels']} kernels cached in {nc['dir']}"
        if nc["cached"] == 0:
            cached += " (the first classifier / polyline call compiles them)"
    else:
        cached = nc["status"]
    ck = info["compiled_kernels"]
    data = info["data"]
    lines = [
        f"napari-tissue-cartography: {info['version']}",
        f"python: {info['python']} ({info['executable']})",
        f"platform: {info['platform']} ({info['machine']})",
        f"cpus: {info['cpu_count']}",
        f"memory: {_gib(info['memory']['total'])} total, {_gib(info['memory']['available'])} available",
        f"qt binding: {qt['binding'] or qt['status']}" + (f" (Qt {qt['qt']})" if qt["qt"] else ""),
        f"opengl: {gl_text}",
        f"numba cache: {cached}",
        "compiled projection kernels: " + (f"{ck['path']} ({ck['threads']} threads)" if ck["status"] == "ok"
                                           else ck["status"]),
        f"package: {data['package']}",
        f"shared data: {data['shared_data']} ({'found' if data['shared_data_exists'] else 'absent'};"
        f" set NTC_SHARED_DATA to move it)",
        f"sample data: {data['sample']}",
        "packages:",
    ]
    width = max(len(k) for k in info["packages"])
    lines += [f"  {k:<{width}}  {v or 'not installed'}" for k, v in info["packages"].items()]
    return "\n".join(lines)
