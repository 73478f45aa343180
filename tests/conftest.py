"""Shared fixtures.

Real-data tests use ``shared_data`` (../shared/data beside the repository, or
``$NTC_SHARED_DATA``). They skip with a reason when it is absent, except in CI (``CI=true``)
where a skip would hide a missing oracle, so they fail instead.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def _shared_data_dir() -> Path:
    env = os.environ.get("NTC_SHARED_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def _in_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Path of the btc reference data; skips (or fails in CI) when absent."""
    d = _shared_data_dir()
    if not (d / "btc").is_dir():
        msg = f"reference data not found at {d} (set NTC_SHARED_DATA or place shared/data beside the repo)"
        if _in_ci():
            pytest.fail(msg + " -- CI=true, so a missing oracle is a failure")
        pytest.skip(msg)
    return d / "btc"


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
