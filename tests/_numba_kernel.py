"""A kernel for tests/test_numba_cache.py (Numba caches kernels by their source file)."""

from __future__ import annotations

import numpy as np

from roboctl._numba import kernel


@kernel
def total(values: np.ndarray) -> float:
    """Sum of ``values``, compiled."""
    result = 0.0
    for value in values:
        result += value
    return result
