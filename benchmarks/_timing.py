"""Timing helper shared by the benchmark scripts (run as `python benchmarks/<script>.py`)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

#: Individually timed calls per measurement.
CALLS = 20_000


def per_call_us(function: Callable[[], object], calls: int = CALLS) -> tuple[float, float]:
    """Median and p99 [µs] of ``calls`` individually timed calls (after a warm-up)."""
    for _ in range(1000):
        function()
    clock = time.perf_counter_ns
    samples = np.empty(calls)
    for i in range(calls):
        start = clock()
        function()
        samples[i] = clock() - start
    return float(np.median(samples) / 1e3), float(np.percentile(samples, 99) / 1e3)
