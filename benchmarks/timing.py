"""The one timing rule of every benchmark here: the fastest of a few timed calls."""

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
