"""Trapezoidal-velocity (LSPB: linear segment with parabolic blends) time scaling."""

from __future__ import annotations

import math


class TrapezoidalScaling:
    """Constant acceleration for ``t_b``, cruise at ``ṡ = V``, constant deceleration for ``t_b``.

    With ``V = 1 / (T − t_b)`` and acceleration ``V / t_b``, ``s`` reaches 1 exactly at ``T``.
    ``ṡ`` is continuous and zero at both ends; ``s̈`` jumps at ``0, t_b, T − t_b, T`` (infinite
    jerk there), which is the price of the shortest time for a given peak acceleration.

    Args:
        duration: Time ``T`` [s] from ``s = 0`` to ``s = 1``, positive and finite.
        blend_time: Duration ``t_b`` [s] of each parabolic blend, in ``(0, T/2]``; ``T/2`` is
            the bang-bang (triangular) profile. Default ``T/3``, which gives peak
            ``ṡ = 1.5 / T``.
    """

    def __init__(self, duration: float, blend_time: float | None = None) -> None:
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be a positive number of seconds, got {duration}")
        T = float(duration)
        t_b = T / 3.0 if blend_time is None else float(blend_time)
        if not (0.0 < t_b <= 0.5 * T):
            raise ValueError(
                f"blend_time must lie in (0, duration/2] = (0, {0.5 * T}] s, got {blend_time}"
            )
        self._duration = T
        self.blend_time = t_b
        self.peak_rate = 1.0 / (T - t_b)
        self.peak_acceleration = self.peak_rate / t_b

    @property
    def duration(self) -> float:
        """Time ``T`` [s] from ``s = 0`` to ``s = 1``."""
        return self._duration

    def evaluate(self, t: float) -> tuple[float, float, float]:
        """``(s, ṡ [1/s], s̈ [1/s²])`` at time ``t`` [s]; held at rest outside ``[0, T]``."""
        T, t_b, V, A = self._duration, self.blend_time, self.peak_rate, self.peak_acceleration
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t >= T:
            return 1.0, 0.0, 0.0
        if t < t_b:
            return 0.5 * A * t * t, A * t, A
        remaining = T - t
        if remaining < t_b:
            return 1.0 - 0.5 * A * remaining * remaining, A * remaining, -A
        return 0.5 * V * t_b + V * (t - t_b), V, 0.0
