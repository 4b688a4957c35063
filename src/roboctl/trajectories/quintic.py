"""Quintic polynomial motion between two joint states with given boundary velocity and
acceleration."""

from __future__ import annotations

import numpy as np

from roboctl._validation import ArrayLike, as_vector, broadcast_vector
from roboctl.models.limits import JointLimits
from roboctl.trajectories._arguments import finite_time, joint_vector, positive_duration
from roboctl.trajectories._piecewise_polynomial import PiecewisePolynomial


class QuinticTrajectory(PiecewisePolynomial):
    """Move from ``q_start`` to ``q_goal`` [rad] in ``duration`` [s] along a quintic per joint,
    with given velocities [rad/s] and accelerations [rad/s²] at both ends.

    In normalised time ``τ = (t − t_start) / T`` with ``V = v T`` and ``A = a T²``, each joint
    follows ``q = Σ γ_i τ^i`` with ``γ0 = q0``, ``γ1 = V0``, ``γ2 = A0 / 2`` and
    ``γ3 = 10Δ − 6V0 − 4V1 − (3A0 − A1)/2``, ``γ4 = −15Δ + 8V0 + 7V1 + (3A0 − 2A1)/2``,
    ``γ5 = 6Δ − 3V0 − 3V1 − (A0 − A1)/2``, ``Δ = q1 − q0``.

    By default it starts and ends at rest with zero acceleration, and then
    ``q = q0 + Δ (10τ³ − 15τ⁴ + 6τ⁵)``: peak speed ``1.875 |Δ| / T``, peak acceleration
    ``5.7735 |Δ| / T²`` (the minimum-jerk shape; see
    :class:`~roboctl.trajectories.minimum_jerk.MinimumJerkTrajectory`).

    Before ``t_start`` the trajectory holds ``q_start`` at rest and after the end ``q_goal``
    at rest; at ``t_start`` and at the end it returns the boundary values exactly, so
    non-zero boundary velocities or accelerations are meant for chaining segments.

    Args:
        q_start: Initial joint positions [rad].
        q_goal: Final joint positions [rad].
        duration: Motion time [s], positive.
        t_start: Time [s] the motion starts.
        v_start: Initial joint velocities [rad/s] (a scalar applies to every joint).
        v_goal: Final joint velocities [rad/s].
        a_start: Initial joint accelerations [rad/s²].
        a_goal: Final joint accelerations [rad/s²].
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
        a_start: ArrayLike = 0.0,
        a_goal: ArrayLike = 0.0,
        limits: JointLimits | None = None,
    ) -> None:
        self.q_start = joint_vector("q_start", q_start)
        n = self.q_start.size
        self.q_goal = as_vector("q_goal", q_goal, n).copy()
        self.v_start = broadcast_vector("v_start", v_start, n).copy()
        self.v_goal = broadcast_vector("v_goal", v_goal, n).copy()
        self.a_start = broadcast_vector("a_start", a_start, n).copy()
        self.a_goal = broadcast_vector("a_goal", a_goal, n).copy()
        T = positive_duration("duration", duration)
        start = finite_time("t_start", t_start)
        delta = self.q_goal - self.q_start
        V0, V1 = self.v_start * T, self.v_goal * T
        A0, A1 = self.a_start * T**2, self.a_goal * T**2
        normalised = (
            self.q_start,
            V0,
            A0 / 2.0,
            10.0 * delta - 6.0 * V0 - 4.0 * V1 - (3.0 * A0 - A1) / 2.0,
            -15.0 * delta + 8.0 * V0 + 7.0 * V1 + (3.0 * A0 - 2.0 * A1) / 2.0,
            6.0 * delta - 3.0 * V0 - 3.0 * V1 - (A0 - A1) / 2.0,
        )
        coefficients = np.stack([g / T**i for i, g in enumerate(normalised)], axis=-1)
        super().__init__(
            np.array([start, start + T]),
            coefficients[None],
            q_before=self.q_start,
            q_after=self.q_goal,
        )
        if limits is not None:
            self.check_limits(
                limits, "lengthen the duration or lower the boundary velocities/accelerations"
            )
