"""The timing every benchmark shares: the median wall time of repeated calls."""

import statistics
import time


def median_time(fn, repeats: int) -> tuple[float, object]:
    """(median seconds of ``repeats`` calls of ``fn``, the last call's result)."""
    walls, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), out
