"""Build hook: compiles the projection kernels (src/napari_tissue_cartography/_ckernels.c).

hatchling runs it for every wheel, editable or not (``pip install .``, ``pip install -e .``,
``pip wheel .``); a source install therefore needs a C compiler, a wheel carries the library.
The C file is built as an extension module by setuptools' ``build_ext`` (the compiler and
flags of this Python on every platform) and loaded by ``_clib.py`` through ctypes.

``python hatch_build.py`` builds it in place, for a source checkout used without installing
(``PYTHONPATH=src``).
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent
SRC = ROOT / "src"
EXT_NAME = "napari_tissue_cartography._ckernels"
C_FILE = SRC / "napari_tissue_cartography" / "_ckernels.c"

# -ffp-contract=off: no fused multiply-add, so results are the same on every CPU (and equal to
# the numpy references); -fno-math-errno: sqrt is one instruction (no errno to set)
UNIX_FLAGS = ["-O3", "-g0", "-std=c99", "-ffp-contract=off", "-fno-math-errno", "-fvisibility=hidden"]
MSVC_FLAGS = ["/O2", "/fp:precise"]


def build_ckernels(build_lib: Path) -> Path:
    """Compile the kernels into ``build_lib/napari_tissue_cartography/``; returns the file."""
    from setuptools import Distribution, Extension
    from setuptools.command.build_ext import build_ext

    class _BuildExt(build_ext):
        def build_extensions(self):
            flags = MSVC_FLAGS if self.compiler.compiler_type == "msvc" else UNIX_FLAGS
            for ext in self.extensions:
                ext.extra_compile_args = list(flags)
            super().build_extensions()

    ext = Extension(EXT_NAME, sources=[str(C_FILE.relative_to(ROOT))])
    dist = Distribution({"name": "napari-tissue-cartography", "ext_modules": [ext], "script_name": "hatch_build.py"})
    dist.package_dir = {"": "src"}
    cmd = _BuildExt(dist)
    with tempfile.TemporaryDirectory() as tmp:
        cmd.build_lib = str(build_lib)
        cmd.build_temp = tmp
        cmd.force = True  # flags or sources changed: always rebuild
        cmd.ensure_finalized()
        cmd.run()
        out = Path(cmd.get_ext_fullpath(EXT_NAME))
    if not out.is_file():
        raise RuntimeError(f"building {C_FILE.name} produced no {out}")
    return out


try:
    from hatchling.builders.hooks.plugin.interface import BuildHookInterface
except ImportError:  # `python hatch_build.py` without hatchling
    BuildHookInterface = object


class CKernelsBuildHook(BuildHookInterface):
    PLUGIN_NAME = "custom"

    def initialize(self, version, build_data):
        if self.target_name != "wheel":
            return
        build_data["pure_python"] = False
        build_data["infer_tag"] = True
        if version == "editable":
            # the editable wheel points at src/: the library must be there
            build_ckernels(SRC)
            return
        # built outside the output folder (which holds only wheels); removed in finalize
        self._ckernels_tmp = tempfile.mkdtemp(prefix="ntc_ckernels_")
        lib = build_ckernels(Path(self._ckernels_tmp))
        build_data["force_include"][str(lib)] = f"napari_tissue_cartography/{lib.name}"

    def finalize(self, version, build_data, artifact_path):
        tmp = getattr(self, "_ckernels_tmp", None)
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
            self._ckernels_tmp = None


if __name__ == "__main__":
    print(build_ckernels(SRC))
    sys.exit(0)
