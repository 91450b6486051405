"""Small timing helpers shared by the benchmark scripts: medians of repeated runs."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def per_call_us(
    fn: Callable[[], object], calls: int = 2000, repeats: int = 7
) -> tuple[float, list[float]]:
    """Median (and all runs) of the mean time per call [us] over ``repeats`` batches."""
    fn()  # warm up caches and lazy initialisation
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        runs.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(runs), runs
