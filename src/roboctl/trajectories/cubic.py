"""Cubic polynomial motion between two joint states with given boundary velocities."""

from __future__ import annotations

import numpy as np

from roboctl._validation import ArrayLike, as_vector, broadcast_vector
from roboctl.models.limits import JointLimits
from roboctl.trajectories._arguments import finite_time, joint_vector, positive_duration
from roboctl.trajectories._piecewise_polynomial import PiecewisePolynomial


class CubicTrajectory(PiecewisePolynomial):
    """Move from ``q_start`` to ``q_goal`` [rad] in ``duration`` [s] along a cubic per joint,
    with velocities ``v_start`` and ``v_goal`` [rad/s] at the two ends.

    With ``u = t − t_start`` and ``T = duration``, each joint follows
    ``q(u) = q0 + v0 u + c2 u² + c3 u³`` with
    ``c2 = (3Δ − (2 v0 + v1) T) / T²`` and ``c3 = (−2Δ + (v0 + v1) T) / T³``, ``Δ = q1 − q0``.
    The acceleration jumps at both ends (a cubic has too few coefficients to fix it).

    Before ``t_start`` the trajectory holds ``q_start`` at rest and after the end ``q_goal``
    at rest; at ``t_start`` and at the end it returns the boundary velocities exactly, so
    non-zero boundary velocities are meant for chaining segments.

    Args:
        q_start: Initial joint positions [rad].
        q_goal: Final joint positions [rad].
        duration: Motion time [s], positive.
        t_start: Time [s] the motion starts.
        v_start: Initial joint velocities [rad/s] (a scalar applies to every joint).
        v_goal: Final joint velocities [rad/s] (a scalar applies to every joint).
        limits: Joint limits to enforce; ``None`` leaves the motion unchecked.

    Raises:
        TrajectoryLimitViolation: If the motion breaks a position, velocity or acceleration
            limit (checked exactly, from the roots of the derivative polynomials).
    """

    def __init__(
        self,
        q_start: ArrayLike,
        q_goal: ArrayLike,
        duration: float,
        t_start: float = 0.0,
        *,
        v_start: ArrayLike = 0.0,
        v_goal: ArrayLike = 0.0,
        limits: JointLimits | None = None,
    ) -> None:
        self.q_start = joint_vector("q_start", q_start)
        n = self.q_start.size
        self.q_goal = as_vector("q_goal", q_goal, n).copy()
        self.v_start = broadcast_vector("v_start", v_start, n).copy()
        self.v_goal = broadcast_vector("v_goal", v_goal, n).copy()
        T = positive_duration("duration", duration)
        start = finite_time("t_start", t_start)
        delta = self.q_goal - self.q_start
        v0, v1 = self.v_start, self.v_goal
        coefficients = np.stack(
            (
                self.q_start,
                v0,
                (3.0 * delta - (2.0 * v0 + v1) * T) / T**2,
                (-2.0 * delta + (v0 + v1) * T) / T**3,
            ),
            axis=-1,
        )
        super().__init__(
            np.array([start, start + T]),
            coefficients[None],
            q_before=self.q_start,
            q_after=self.q_goal,
        )
        if limits is not None:
            self.check_limits(limits, "lengthen the duration or lower the boundary velocities")
