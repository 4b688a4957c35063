"""Minimum-jerk (quintic) rest-to-rest time scaling."""

from __future__ import annotations

import math


class QuinticScaling:
    """``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` with ``τ = t / T``: the minimum-jerk law from rest to rest.

    ``ṡ`` and ``s̈`` are zero at both ends, so a path driven by it starts and stops with zero
    velocity and acceleration. Peak ``ṡ = 1.875 / T`` at ``τ = ½``, peak
    ``|s̈| = 5.7735 / T²`` at ``τ = ½ ∓ √3/6``.

    Args:
        duration: Time ``T`` [s] from ``s = 0`` to ``s = 1``, positive and finite.
    """

    def __init__(self, duration: float) -> None:
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be a positive number of seconds, got {duration}")
        self._duration = float(duration)

    @property
    def duration(self) -> float:
        """Time ``T`` [s] from ``s = 0`` to ``s = 1``."""
        return self._duration

    def evaluate(self, t: float) -> tuple[float, float, float]:
        """``(s, ṡ [1/s], s̈ [1/s²])`` at time ``t`` [s]; held at rest outside ``[0, T]``."""
        T = self._duration
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t >= T:
            return 1.0, 0.0, 0.0
        tau = t / T
        # Horner forms, in Python floats (cheaper than NumPy for scalars).
        s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
        s_dot = tau * tau * (30.0 + tau * (-60.0 + 30.0 * tau)) / T
        s_ddot = tau * (60.0 + tau * (-180.0 + 120.0 * tau)) / (T * T)
        return s, s_dot, s_ddot
