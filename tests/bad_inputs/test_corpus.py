"""The bad-input corpus: every case runs in a child with a memory and a time limit.

All selected cases run once per session (in parallel, see ``_runner.py``); each test reports
one case's outcome. ``NTC_CORPUS_JOBS``, ``NTC_CORPUS_TIMEOUT`` (s) and ``NTC_CORPUS_MEM_MB``
(address space above the warmed parent) tune the runner. docs/reliability.md lists the classes.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bad_cases  # noqa: E402,F401
from _harness import CASES  # noqa: E402

_PARAMS = [
    pytest.param(name, id=name, marks=[pytest.mark.xfail(reason=c.xfail, strict=False)] if c.xfail else [])
    for name, c in CASES.items()
]


@pytest.fixture(scope="session")
def corpus_results(request, tmp_path_factory):
    selected = [item.callspec.params["name"] for item in request.session.items
                if getattr(item, "originalname", None) == "test_case" and hasattr(item, "callspec")]
    out = tmp_path_factory.mktemp("corpus") / "results.jsonl"
    env = dict(os.environ)
    # one thread per child keeps the address space small and the children independent
    env.update({"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                "NUMBA_NUM_THREADS": "1", "MALLOC_ARENA_MAX": "2", "MPLBACKEND": "Agg",
                "QT_QPA_PLATFORM": "offscreen"})
    src = HERE.parents[1] / "src"
    env["PYTHONPATH"] = os.pathsep.join([str(src), env.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, str(HERE / "_runner.py"), str(out), *selected],
                          env=env, capture_output=True, text=True, timeout=900)
    if proc.returncode != 0 or not out.exists():
        pytest.fail(f"corpus runner failed (exit {proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    meta = lines[0]["_meta"]
    print(f"\ncorpus: {len(lines) - 1} cases in {meta['total_s']} s (warm-up {meta['warm_s']} s, "
          f"{meta['jobs']} jobs, RLIMIT_AS {meta['mem_limit_bytes'] / 2**30:.2f} GiB)")
    return {d["name"]: d for d in lines[1:]}


@pytest.mark.parametrize("name", _PARAMS)
def test_case(name, corpus_results):
    r = corpus_results[name]
    if r["status"] != "pass":
        log = f"\n--- child output ---\n{r['log']}" if r.get("log") else ""
        pytest.fail(f"{name}: {r['detail']}{log}", pytrace=False)


def test_corpus_size():
    """The deliverable: at least 250 cases over every stage."""
    from _harness import STAGES

    assert len(CASES) >= 250
    stages = {c.stage for c in CASES.values()}
    assert stages == set(STAGES)
