"""The bad-input corpus harness: case registry, expectations and the child-side runner.

A case is a small function that builds its own input and calls one public function. It is
registered with :func:`case` and one expectation:

* ``raises=(ErrorType, "regex")``: the call must raise ``ErrorType`` (the library's own type)
  with a message matching ``regex`` (the parameter or file name and what was expected);
* ``ok=True``: the call must return; the case function's own ``assert`` statements check the
  documented result;
* ``warns="regex"`` (with either): a warning whose message matches must be emitted.

Every case runs in a child process forked from a warmed parent (numpy, scipy, the package and
its compiled kernels already loaded) with an address-space limit (``RLIMIT_AS``) and a wall-clock
limit, so a blow-up, a hang or a crash fails the case instead of the test session. The runner
is :mod:`_runner`; the pytest side is ``test_corpus.py``.
"""

from __future__ import annotations

import contextlib
import inspect
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

STAGES = (
    "io", "segmentation", "meshing", "cleanup", "uv", "projection", "transfer", "batch",
    "measurement", "calculus", "writers", "cli", "mesh_utils", "types", "viewer", "flow",
)


@dataclass
class Case:
    name: str
    stage: str
    fn: Callable
    raises: tuple | None = None
    ok: bool = False
    warns: str | None = None
    xfail: str | None = None
    timeout: float | None = None


CASES: dict[str, Case] = {}


def case(stage: str, *, raises=None, ok: bool = False, warns: str | None = None,
         xfail: str | None = None, timeout: float | None = None):
    """Register the decorated function as a corpus case (see the module docstring)."""
    if stage not in STAGES:
        raise ValueError(f"unknown stage {stage!r}")
    if (raises is None) == (not ok):
        raise ValueError("give exactly one of raises=... or ok=True")

    def deco(fn):
        name = f"{stage}.{fn.__name__}"
        if name in CASES:
            raise ValueError(f"duplicate case {name}")
        CASES[name] = Case(name, stage, fn, raises, ok, warns, xfail, timeout)
        return fn

    return deco


def stage_xfail(stage: str) -> str:
    return f"stage {stage}: fixed on the {stage} branch"


# --- helpers the cases use (run in the child) ----------------------------------------------------

def _snapshot(root: Path) -> dict:
    out = {}
    for p in sorted(Path(root).rglob("*")):
        rel = str(p.relative_to(root))
        out[rel] = p.read_bytes() if p.is_file() else None
    return out


@contextlib.contextmanager
def unchanged(root):
    """Assert that a failing call leaves ``root`` exactly as it was (no new, changed or removed file).

    The exception of the call propagates, so the case's ``raises=`` expectation still applies.
    """
    root = Path(root)
    before = _snapshot(root)
    try:
        yield root
    except BaseException:
        after = _snapshot(root)
        if after != before:
            new = sorted(set(after) - set(before))
            gone = sorted(set(before) - set(after))
            changed = sorted(k for k in set(after) & set(before) if after[k] != before[k])
            raise AssertionError(f"a failed write touched files: new={new} removed={gone} changed={changed}")
        raise


def run_case(c: Case, tmp: Path) -> dict:
    """Run one case in the current (child) process; return a JSON-able outcome."""
    caught: list[warnings.WarningMessage] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            params = inspect.signature(c.fn).parameters
            result = c.fn(tmp) if params else c.fn()
            exc = None
        except AssertionError as e:  # the case's own result check (or unchanged()) failed
            return {"status": "fail", "detail": f"check failed: {e}"}
        except MemoryError as e:
            return {"status": "fail", "detail": f"MemoryError (a blow-up): {e}"}
        except BaseException as e:  # noqa: BLE001 - the outcome is reported, not swallowed
            exc = e
    msgs = [f"{w.category.__name__}: {w.message}" for w in caught]
    if c.warns is not None and not any(re.search(c.warns, str(w.message), flags=re.I) for w in caught):
        detail = f"expected a warning matching {c.warns!r}; got {msgs or 'none'}"
        if exc is not None:
            detail += f"; and raised {type(exc).__name__}: {exc}"
        return {"status": "fail", "detail": detail}
    if c.raises is not None:
        etype, pattern = c.raises
        if exc is None:
            return {"status": "fail", "detail": f"expected {etype.__name__} matching {pattern!r}; returned {_short(result)}"}
        if not isinstance(exc, etype):
            return {"status": "fail", "detail": f"expected {etype.__name__} matching {pattern!r}; raised {_describe(exc)}"}
        if not re.search(pattern, str(exc), flags=re.S | re.I):
            return {"status": "fail", "detail": f"{etype.__name__} raised but message does not match {pattern!r}: {exc}"}
        return {"status": "pass", "detail": f"{type(exc).__name__}: {exc}"}
    if exc is not None:
        return {"status": "fail", "detail": f"expected a result; raised {_describe(exc)}"}
    return {"status": "pass", "detail": f"returned {_short(result)}" + (f"; warnings {msgs}" if msgs else "")}


def _describe(exc: BaseException) -> str:
    import traceback

    tb = traceback.extract_tb(exc.__traceback__)
    where = f" at {Path(tb[-1].filename).name}:{tb[-1].lineno}" if tb else ""
    return f"{type(exc).__module__}.{type(exc).__name__}: {str(exc)[:400]}{where}"


def _short(obj) -> str:
    s = repr(obj)
    return s if len(s) < 200 else s[:200] + "..."
