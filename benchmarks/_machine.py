"""The machine line every benchmark prints (cores, CPU model, Python and numpy versions)."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def machine() -> str:
    import numpy as np

    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        usable = os.cpu_count()
    return (
        f"{os.cpu_count()} cores (nproc {usable}), {cpu_model()}, "
        f"Python {platform.python_version()}, numpy {np.__version__}, {platform.system()}"
    )
