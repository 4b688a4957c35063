"""Rest-to-rest quintic polynomial motion."""

from __future__ import annotations

import numpy as np

from roboctl._validation import ArrayLike, as_vector
from roboctl.types import Reference


class QuinticTrajectory:
    """Move from ``q_start`` to ``q_goal`` [rad] in ``duration`` [s], starting and ending at
    rest with zero acceleration: ``q(t) = q0 + (q1 − q0) s(τ)``,
    ``s = 10τ³ − 15τ⁴ + 6τ⁵``, ``τ = (t − t_start) / duration``.

    Peak speed is ``1.875 |q1 − q0| / duration`` and peak acceleration
    ``5.7735 |q1 − q0| / duration²``.

    Args:
        q_start: Initial joint positions [rad].
        q_goal: Final joint positions [rad].
        duration: Motion time [s], positive.
        t_start: Time [s] the motion starts; the start pose is held before it.
    """

    def __init__(
        self, q_start: ArrayLike, q_goal: ArrayLike, duration: float, t_start: float = 0.0
    ) -> None:
        start = np.asarray(q_start, dtype=float)
        self.q_start = as_vector("q_start", start, start.size)
        self.q_goal = as_vector("q_goal", q_goal, start.size)
        if not (np.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be a positive number of seconds, got {duration}")
        if not np.isfinite(t_start):
            raise ValueError(f"t_start must be finite, got {t_start}")
        self._duration = float(duration)
        self.t_start = float(t_start)
        self._delta = self.q_goal - self.q_start

    @property
    def dof(self) -> int:
        """Number of joints."""
        return int(self.q_start.size)

    @property
    def duration(self) -> float:
        """End time of the motion [s] (``t_start + duration``)."""
        return self.t_start + self._duration

    def sample(self, t: float) -> Reference:
        """Reference at time ``t`` [s]."""
        T = self._duration
        tau = min(max((t - self.t_start) / T, 0.0), 1.0)
        # Horner forms of s(τ), ds/dt and d²s/dt², in Python floats (cheaper than NumPy here).
        s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
        ds = tau * tau * (30.0 + tau * (-60.0 + 30.0 * tau)) / T
        dds = tau * (60.0 + tau * (-180.0 + 120.0 * tau)) / (T * T)
        d = self._delta
        return Reference(t=t, q=self.q_start + s * d, v=ds * d, a=dds * d)
