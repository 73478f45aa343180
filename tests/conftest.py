"""Shared fixtures.

Real-data tests use ``shared_data`` (../shared/data beside the repository, or
``$NTC_SHARED_DATA``). They skip with a reason when it is absent, except in CI (``CI=true``)
where a skip would hide a missing oracle, so they fail instead.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _shared import in_ci as _in_ci  # noqa: E402
from _shared import shared_data_dir as _shared_data_dir  # noqa: E402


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
