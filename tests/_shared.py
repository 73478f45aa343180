"""Where the btc reference data lives (importable from test modules at collection time)."""

from __future__ import annotations

import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path:
    """``$NTC_SHARED_DATA`` or ``../shared/data`` beside the repository."""
    env = os.environ.get("NTC_SHARED_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def in_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")
