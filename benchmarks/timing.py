"""What every benchmark here measures with: the one timing rule (the fastest of a few timed calls),
the process's resident memory, and one profiled call's time per function."""

from __future__ import annotations

import cProfile
import pstats
import time


def fastest(run, repeats: int) -> float:
    """Seconds of the fastest of ``repeats`` calls of ``run()``: on a shared machine the fastest
    is the one least slowed by other jobs (as ``timeit`` reports the minimum)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)


def resident_mib() -> tuple[float, float]:
    """(now, peak so far) resident memory of this process in MiB: VmRSS and VmHWM (Linux)."""
    with open("/proc/self/status") as fh:
        kib = {line.split(":")[0]: float(line.split()[1]) for line in fh if line.startswith(("VmRSS:", "VmHWM:"))}
    return kib["VmRSS"] / 1024, kib["VmHWM"] / 1024


def profiled(call, *args) -> tuple[float, dict]:
    """(wall seconds, cProfile's table) of one ``call(*args)``: the table maps each function's
    (path, first line, name) to (calls, primitive calls, own seconds, inclusive seconds, callers)."""
    profiler = cProfile.Profile()
    start = time.perf_counter()
    profiler.runcall(call, *args)
    total = time.perf_counter() - start
    return total, pstats.Stats(profiler).stats  # type: ignore[attr-defined]
