"""What every example shares: where the data and the figure go, and skipping without data.

Each example runs as ``python examples/NAME.py [--data DIR] [--out DIR]``:

* ``--data``: the btc reference data (default ``$NTC_SHARED_DATA`` or ``../shared/data``
  beside the repository); an example that needs it and does not find it prints why and
  exits 0 -- or 1 when ``CI=true``, as the tests do (tests/_shared.py);
* ``--out``: the folder the figure is written to (default ``docs/images``, where the docs
  show it).

Figures are drawn with matplotlib's Agg backend: no display needed.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

REPO = Path(__file__).resolve().parents[1]


def default_data() -> Path:
    env = os.environ.get("NTC_SHARED_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def arguments(doc: str, argv=None, positional=None, **extra) -> argparse.Namespace:
    """``--data`` and ``--out`` (plus ``extra``: name -> (type, default, help)).

    ``positional``: (name, help) of an optional path argument (None when not given).
    """
    ap = argparse.ArgumentParser(description=doc.strip().splitlines()[0])
    if positional is not None:
        ap.add_argument(positional[0], type=Path, nargs="?", default=None, help=positional[1])
    ap.add_argument("--data", type=Path, default=default_data(), help="btc reference data folder")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "images", help="folder of the figure")
    for name, (typ, default, text) in extra.items():
        ap.add_argument(f"--{name.replace('_', '-')}", type=typ, default=default, help=text)
    return ap.parse_args(argv)


def need(path: Path) -> Path:
    """``path``, or exit: 0 with a message when it is absent, 1 under ``CI=true``."""
    if path.exists():
        return path
    ci = os.environ.get("CI", "").lower() in ("1", "true", "yes")
    print(f"{'error' if ci else 'skipped'}: {path} not found (the btc reference data: pass --data DIR "
          "or set NTC_SHARED_DATA)", file=sys.stderr)
    sys.exit(1 if ci else 0)


def save(fig, args, name: str, dpi: int = 110) -> Path:
    """Write ``fig`` to ``args.out / name`` and say so."""
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / name
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    print("wrote", path)
    return path
