"""Timing helpers shared by the benchmark modules (not a benchmark itself: the name starts with _)."""
from __future__ import annotations

import time

import numpy as np


def median_call_us(f, n: int, warmup: int = 50) -> float:
    """Median wall time of one call ``f()``, in microseconds, over ``n`` calls after ``warmup``."""
    for _ in range(warmup):
        f()
    t = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        f()
        t[i] = time.perf_counter() - t0
    return float(1e6 * np.median(t))
