"""Run corpus cases, each in a forked child with a memory and a time limit.

Usage: ``python _runner.py RESULTS.jsonl [CASE ...]`` (no case names: all cases).

The parent imports numpy, scipy, the package and the cases, warms the compiled kernels on a tiny
pipeline, then forks one child per case (up to ``NTC_CORPUS_JOBS`` at a time, default the CPU
count). Each child sets ``RLIMIT_AS`` to the parent's address space plus
``NTC_CORPUS_MEM_MB`` (default 1536 MiB), works in a fresh temporary folder and reports its
outcome as one JSON line. A child that runs past its time limit is killed; a child that dies by
a signal (a segfault, an abort) or exits without a report is a failure with the tail of its
output.
"""

from __future__ import annotations

import json
import os
import resource
import select
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

DEFAULT_TIMEOUT = float(os.environ.get("NTC_CORPUS_TIMEOUT", "20"))
MEM_HEADROOM = int(os.environ.get("NTC_CORPUS_MEM_MB", "1536")) * 2**20


def _vm_size() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    return 0


def _warm() -> None:
    """Load the heavy modules and load the compiled kernels (C and numba) once, in the parent."""
    import warnings

    import numpy as np

    import napari_tissue_cartography as ntc

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        vol = np.zeros((1, 16, 16, 16), np.float32)
        vol[0, 4:12, 4:12, 4:12] = 1.0
        mask = ntc.segment(vol, threshold=0.5)
        mesh = ntc.marching_cubes(mask.astype(np.float32), level=0.5)
        mesh = ntc.smooth_taubin(mesh, iterations=2)
        ntc.mesh_quality(mesh)
        uvm = ntc.uv_spherical(mesh)
        proj = ntc.project(vol, uvm, 16, offsets=(0.0, 1.0))
        ntc.area_factor(proj)
        ntc.angle_distortion(proj)
        ntc.surface_gradient(uvm, uvm.vertices[:, 0])
        ntc.transfer_uv(uvm, mesh)
        import napari_tissue_cartography.cli  # noqa: F401


def _load_cases():
    import bad_cases  # noqa: F401  (registers every case)
    from _harness import CASES

    return CASES


def _child(c, wfd: int, log_path: str, limit: int, tmp: Path) -> None:
    from _harness import run_case

    try:
        logfd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        os.dup2(logfd, 1)
        os.dup2(logfd, 2)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        os.chdir(tmp)
        t0 = time.perf_counter()
        out = run_case(c, tmp)
        out["seconds"] = round(time.perf_counter() - t0, 3)
        data = json.dumps(out).encode()
    except BaseException as e:  # noqa: BLE001 - report, then exit
        data = json.dumps({"status": "fail", "detail": f"harness error in child: {type(e).__name__}: {e}"}).encode()
    try:
        os.write(wfd, data)
    finally:
        os._exit(0)


def main(argv: list[str]) -> int:
    results_path = Path(argv[0])
    t_start = time.perf_counter()
    _warm()
    cases = _load_cases()
    names = argv[1:] or list(cases)
    unknown = [n for n in names if n not in cases]
    if unknown:
        print(f"unknown cases: {unknown}", file=sys.stderr)
        return 2
    warm_s = time.perf_counter() - t_start
    limit = _vm_size() + MEM_HEADROOM
    jobs = int(os.environ.get("NTC_CORPUS_JOBS", str(os.cpu_count() or 1)))
    logdir = Path(tempfile.mkdtemp(prefix="ntc_corpus_logs_"))
    pending = list(names)
    running: dict[int, tuple] = {}  # read fd -> (pid, name, start, chunks, deadline)
    results = {}
    while pending or running:
        while pending and len(running) < jobs:
            name = pending.pop(0)
            c = cases[name]
            r, w = os.pipe()
            log = str(logdir / f"{name}.log")
            tmp = logdir / f"{name}.d"
            tmp.mkdir()
            pid = os.fork()
            if pid == 0:
                os.close(r)
                _child(c, w, log, limit, tmp)
            os.close(w)
            running[r] = (pid, name, time.monotonic(), [], c.timeout or DEFAULT_TIMEOUT, log)
        ready, _, _ = select.select(list(running), [], [], 0.05)
        for r in ready:
            chunk = os.read(r, 1 << 16)
            if chunk:
                running[r][3].append(chunk)
                continue
            pid, name, t0, chunks, tmo, log = running.pop(r)
            os.close(r)
            _, status = os.waitpid(pid, 0)
            results[name] = _outcome(status, b"".join(chunks), log, time.monotonic() - t0)
        now = time.monotonic()
        for r, (pid, name, t0, chunks, tmo, log) in list(running.items()):
            if now - t0 > tmo:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                os.close(r)
                running.pop(r)
                results[name] = {"status": "fail", "detail": f"hang: killed after the time limit of {tmo:.0f} s",
                                 "seconds": round(now - t0, 3), "log": _tail(log)}
    _rmtree(logdir)
    total = time.perf_counter() - t_start
    with open(results_path, "w") as f:
        f.write(json.dumps({"_meta": {"warm_s": round(warm_s, 2), "total_s": round(total, 2),
                                      "mem_limit_bytes": limit, "jobs": jobs}}) + "\n")
        for name in names:
            f.write(json.dumps({"name": name, **results[name]}) + "\n")
    return 0


def _rmtree(path: Path) -> None:
    # cases may leave read-only folders behind (permission cases): make them writable first
    for p in sorted(path.rglob("*"), reverse=True):
        try:
            os.chmod(p, 0o700 if p.is_dir() else 0o600)
        except OSError:
            pass
    shutil.rmtree(path, ignore_errors=True)


def _tail(path: str, n: int = 1500) -> str:
    try:
        return Path(path).read_bytes()[-n:].decode(errors="replace")
    except OSError:
        return ""


def _outcome(status: int, data: bytes, log: str, seconds: float) -> dict:
    if os.WIFSIGNALED(status):
        sig = signal.Signals(os.WTERMSIG(status)).name
        return {"status": "fail", "detail": f"crash: the child died by {sig}", "seconds": round(seconds, 3), "log": _tail(log)}
    try:
        out = json.loads(data.decode())
    except ValueError:
        return {"status": "fail", "detail": f"the child exited (status {status}) without a report",
                "seconds": round(seconds, 3), "log": _tail(log)}
    if out["status"] != "pass":
        out["log"] = _tail(log)
    return out


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
