"""Argument checks shared by the trajectory constructors."""

from __future__ import annotations

import math

import numpy as np

from roboctl._validation import ArrayLike, as_vector
from roboctl.types import FloatArray


def positive_duration(name: str, value: float) -> float:
    """``value`` as a float, or ValueError unless it is a finite positive time [s]."""
    if not (isinstance(value, int | float | np.floating | np.integer) and math.isfinite(value)):
        raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
    if value <= 0:
        raise ValueError(f"{name} must be a positive number of seconds, got {value}")
    return float(value)


def finite_time(name: str, value: float) -> float:
    """``value`` as a float, or ValueError unless it is a finite time [s]."""
    if not (isinstance(value, int | float | np.floating | np.integer) and math.isfinite(value)):
        raise ValueError(f"{name} must be a finite time in seconds, got {value!r}")
    return float(value)


def joint_vector(name: str, value: ArrayLike) -> FloatArray:
    """A finite 1-D float vector whose length sets the number of joints."""
    array = np.asarray(value, dtype=float)
    if array.ndim != 1 or array.size == 0:
        raise ValueError(
            f"{name} must be a 1-D array with one entry per joint, got shape {array.shape}"
        )
    return as_vector(name, array, array.size).copy()
