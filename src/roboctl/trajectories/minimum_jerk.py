"""Minimum-jerk rest-to-rest motion (Flash & Hogan, 1985)."""

from __future__ import annotations

import math

import numpy as np

from roboctl._validation import ArrayLike, as_vector, broadcast_vector
from roboctl.models.limits import JointLimits
from roboctl.trajectories._arguments import joint_vector
from roboctl.trajectories._limit_check import check_dof
from roboctl.trajectories.quintic import QuinticTrajectory

#: Peak of ds/dτ for s = 10τ³ − 15τ⁴ + 6τ⁵ (at τ = 1/2).
PEAK_VELOCITY_FACTOR = 1.875
#: Peak of |d²s/dτ²| (at τ = (3 ∓ √3)/6): 10/√3.
PEAK_ACCELERATION_FACTOR = 10.0 / math.sqrt(3.0)


class MinimumJerkTrajectory(QuinticTrajectory):
    """The motion from rest to rest that minimises ∫ jerk² dt (Flash & Hogan, J. Neurosci.
    1985): ``q = q0 + Δ s(τ)``, ``s = 10τ³ − 15τ⁴ + 6τ⁵``, ``τ = (t − t_start) / T``.

    It is the rest-to-rest :class:`QuinticTrajectory` (same polynomial, same code); this class
    adds ways to choose the duration: from a peak velocity (:meth:`with_peak_velocity`) or as
    the shortest one within a robot's limits (:meth:`within_limits`). Peak speed is
    ``1.875 |Δ| / T`` at mid-motion, peak acceleration ``(10/√3) |Δ| / T²``.

    Args:
        q_start: Initial joint positions [rad].
        q_goal: Final joint positions [rad].
        duration: Motion time [s], positive.
        t_start: Time [s] the motion starts; ``q_start`` is held at rest before it.
        limits: Joint limits to enforce; ``None`` leaves the motion unchecked.

    Raises:
        TrajectoryLimitViolation: If the motion breaks a joint limit.
    """

    def __init__(
        self,
        q_start: ArrayLike,
        q_goal: ArrayLike,
        duration: float,
        t_start: float = 0.0,
        *,
        limits: JointLimits | None = None,
    ) -> None:
        super().__init__(q_start, q_goal, duration, t_start, limits=limits)

    @classmethod
    def with_peak_velocity(
        cls,
        q_start: ArrayLike,
        q_goal: ArrayLike,
        peak_velocity: ArrayLike,
        t_start: float = 0.0,
        *,
        limits: JointLimits | None = None,
    ) -> MinimumJerkTrajectory:
        """The motion whose fastest joint, relative to its ``peak_velocity``, just reaches it.

        Args:
            q_start: Initial joint positions [rad].
            q_goal: Final joint positions [rad].
            peak_velocity: Highest allowed speed per joint [rad/s], positive (a scalar
                applies to every joint).
            t_start: Time [s] the motion starts.
            limits: Joint limits to enforce; ``None`` leaves the motion unchecked.
        """
        start = joint_vector("q_start", q_start)
        distance = np.abs(as_vector("q_goal", q_goal, start.size) - start)
        speed = broadcast_vector("peak_velocity", peak_velocity, start.size)
        if not (speed > 0).all():
            raise ValueError(f"peak_velocity must be positive, got {speed.tolist()}")
        duration = float(np.max(PEAK_VELOCITY_FACTOR * distance / speed))
        _require_motion(duration)
        return cls(start, q_goal, duration, t_start, limits=limits)

    @classmethod
    def within_limits(
        cls,
        q_start: ArrayLike,
        q_goal: ArrayLike,
        limits: JointLimits,
        t_start: float = 0.0,
        *,
        fraction: float = 1.0,
    ) -> MinimumJerkTrajectory:
        """The shortest motion keeping every joint within ``fraction`` of its velocity and
        acceleration limits (positions are checked against ``limits`` too).

        Args:
            q_start: Initial joint positions [rad].
            q_goal: Final joint positions [rad].
            limits: The robot's joint limits; infinite velocity and acceleration limits
                cannot set a duration.
            t_start: Time [s] the motion starts.
            fraction: Share of the velocity and acceleration limits to use, in (0, 1].
        """
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f"fraction must be in (0, 1], got {fraction}")
        start = joint_vector("q_start", q_start)
        distance = np.abs(as_vector("q_goal", q_goal, start.size) - start)
        check_dof(limits, start.size)
        by_velocity = PEAK_VELOCITY_FACTOR * distance / (fraction * limits.velocity_max)
        by_acceleration = np.sqrt(
            PEAK_ACCELERATION_FACTOR * distance / (fraction * limits.acceleration_max)
        )
        duration = float(np.max(np.maximum(by_velocity, by_acceleration)))
        _require_motion(duration)
        return cls(start, q_goal, duration, t_start, limits=limits)


def _require_motion(duration: float) -> None:
    if duration <= 0.0:
        raise ValueError(
            "q_goal equals q_start (or every limit is infinite), so no duration follows; "
            "use Setpoint to hold a pose or pass a duration"
        )
