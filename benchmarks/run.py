"""Run every benchmark (``benchmarks/bench_*.py``) one after the other.

    python benchmarks/run.py              # all
    python benchmarks/run.py project io   # a selection

Each benchmark prints a markdown table (ours vs btc 0.0.5 where it applies, same run). btc is
looked up in ``$BTC_PYTHON`` (a virtual environment with ``blender-tissue-cartography==0.0.5``;
``python -m venv btcvenv && btcvenv/bin/pip install blender-tissue-cartography==0.0.5``);
without it the btc columns are left out. Reference data: ``../shared/data`` or
``$NTC_SHARED_DATA``. Results are recorded in docs/benchmarks.md.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from _machine import machine

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    names = (argv if argv is not None else sys.argv[1:]) or None
    scripts = sorted(HERE.glob("bench_*.py"))
    if names:
        scripts = [s for s in scripts if s.stem.removeprefix("bench_") in names]
    print(f"# benchmarks ({machine()})\n")
    rc = 0
    for s in scripts:
        print(f"## {s.stem}\n", flush=True)
        r = subprocess.run([sys.executable, str(s)], cwd=HERE.parent)
        rc = rc or r.returncode
        print(flush=True)
    return rc


if __name__ == "__main__":
    sys.exit(main())
