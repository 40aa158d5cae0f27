"""What every benchmark here measures with: the one timing rule (the fastest of a few timed calls)
and the process's resident memory."""

from __future__ import annotations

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
