"""Linear segments with parabolic blends (LSPB): the trapezoidal velocity profile."""

from __future__ import annotations

import math

import numpy as np

from roboctl._validation import ArrayLike, as_vector, broadcast_vector
from roboctl.models.limits import JointLimits
from roboctl.trajectories._arguments import finite_time, joint_vector
from roboctl.trajectories._limit_check import check_dof
from roboctl.trajectories._piecewise_polynomial import PiecewisePolynomial
from roboctl.types import FloatArray


class TrapezoidalTrajectory(PiecewisePolynomial):
    """Rest-to-rest motion with a trapezoidal velocity profile per joint, all joints starting
    and finishing together.

    Each joint accelerates at its ``acceleration_max`` [rad/s²], cruises, and decelerates at
    ``−acceleration_max`` to stop on ``q_goal``. The joint that needs the longest time on its
    own (cruising at ``velocity_max`` if its distance allows it, else a triangular profile
    that never reaches it) sets the duration ``T``; every other joint keeps its acceleration
    limit and lowers its cruise speed to ``v_c = 2D / (T + √(T² − 4D/a))`` (the root of
    ``D = v_c (T − v_c/a)``) so that it arrives at ``T`` too. This is time synchronisation:
    the joints start and stop together but do not follow a straight line in joint space.

    Before ``t_start`` the trajectory holds ``q_start`` and after the end ``q_goal``, at rest.

    Args:
        q_start: Initial joint positions [rad].
        q_goal: Final joint positions [rad].
        velocity_max: Cruise speed limit per joint [rad/s], positive and finite (a scalar
            applies to every joint).
        acceleration_max: Acceleration magnitude per joint [rad/s²], positive and finite.
        t_start: Time [s] the motion starts.
        limits: Joint limits to enforce; ``None`` leaves the motion unchecked.

    Attributes:
        limiting_joint: Index of the joint whose own minimum time sets the duration.
        cruise_velocity: Peak speed per joint [rad/s] (0 for joints that do not move).
        blend_time: Length of each joint's acceleration (and deceleration) phase [s].

    Raises:
        TrajectoryLimitViolation: If the motion breaks a joint limit (checked exactly).
    """

    def __init__(
        self,
        q_start: ArrayLike,
        q_goal: ArrayLike,
        velocity_max: ArrayLike,
        acceleration_max: ArrayLike,
        t_start: float = 0.0,
        *,
        limits: JointLimits | None = None,
    ) -> None:
        self.q_start = joint_vector("q_start", q_start)
        n = self.q_start.size
        self.q_goal = as_vector("q_goal", q_goal, n).copy()
        self.velocity_max = _positive_finite("velocity_max", velocity_max, n)
        self.acceleration_max = _positive_finite("acceleration_max", acceleration_max, n)
        start = finite_time("t_start", t_start)
        delta = self.q_goal - self.q_start
        distance = np.abs(delta)
        sign = np.sign(delta)
        v, a = self.velocity_max, self.acceleration_max
        cruises = distance >= v * v / a
        alone = np.where(cruises, distance / v + v / a, 2.0 * np.sqrt(distance / a))
        T = float(alone.max())
        if T <= 0.0:
            raise ValueError("q_goal equals q_start; use Setpoint to hold a pose")
        self.limiting_joint = int(alone.argmax())
        root = np.sqrt(np.maximum(T * T - 4.0 * distance / a, 0.0))
        cruise = 2.0 * distance / (T + root)
        j = self.limiting_joint
        # The limiting joint runs its own time-optimal profile; set it exactly rather than
        # through the root formula, so its peak speed is the limit to the last bit.
        cruise[j] = v[j] if cruises[j] else math.sqrt(distance[j] * a[j])
        self.cruise_velocity = cruise
        self.blend_time = np.minimum(cruise / a, T / 2.0)
        breaks, coefficients = _segments(
            self.q_start, self.q_goal, sign, cruise, a, T, self.blend_time
        )
        super().__init__(start + breaks, coefficients, q_before=self.q_start, q_after=self.q_goal)
        if limits is not None:
            self.check_limits(limits, "lower velocity_max and acceleration_max to the limits")

    @classmethod
    def within_limits(
        cls,
        q_start: ArrayLike,
        q_goal: ArrayLike,
        limits: JointLimits,
        t_start: float = 0.0,
        *,
        fraction: float = 1.0,
    ) -> TrapezoidalTrajectory:
        """The fastest synchronised profile using ``fraction`` of each joint's velocity and
        acceleration limits (positions are checked against ``limits`` too).

        Args:
            q_start: Initial joint positions [rad].
            q_goal: Final joint positions [rad].
            limits: The robot's joint limits; velocity and acceleration limits must be
                finite (pass ``velocity_max``/``acceleration_max`` to the constructor where
                they are not published).
            t_start: Time [s] the motion starts.
            fraction: Share of the velocity and acceleration limits to use, in (0, 1].
        """
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f"fraction must be in (0, 1], got {fraction}")
        start = joint_vector("q_start", q_start)
        check_dof(limits, start.size)
        return cls(
            start,
            q_goal,
            fraction * limits.velocity_max,
            fraction * limits.acceleration_max,
            t_start,
            limits=limits,
        )


def _positive_finite(name: str, value: ArrayLike, n: int) -> FloatArray:
    raw = np.asarray(value, dtype=float)
    if not (np.isfinite(raw).all() and (raw > 0).all()):
        raise ValueError(
            f"{name} must be positive and finite for every joint, got {raw.tolist()}; "
            "pass a finite limit where the robot publishes none"
        )
    return broadcast_vector(name, raw, n).copy()


def _segments(
    q_start: FloatArray,
    q_goal: FloatArray,
    sign: FloatArray,
    cruise: FloatArray,
    a: FloatArray,
    T: float,
    blend: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Common breaks (relative to the start) and per-joint quadratic coefficients."""
    moving = cruise > 0
    breaks = np.unique(np.concatenate(([0.0, T], blend[moving], T - blend[moving])))
    n = q_start.size
    coefficients = np.zeros((breaks.size - 1, n, 3))
    for k in range(breaks.size - 1):
        s, middle = breaks[k], 0.5 * (breaks[k] + breaks[k + 1])
        accelerating = middle < blend
        decelerating = middle > T - blend
        # Position and velocity at the segment start from the phase the segment lies in.
        q_acc = q_start + sign * 0.5 * a * s * s
        q_cruise = q_start + sign * (0.5 * a * blend * blend + cruise * (s - blend))
        q_dec = q_goal - sign * 0.5 * a * (T - s) ** 2
        coefficients[k, :, 0] = np.where(
            accelerating, q_acc, np.where(decelerating, q_dec, q_cruise)
        )
        coefficients[k, :, 1] = sign * np.where(
            accelerating, a * s, np.where(decelerating, a * (T - s), cruise)
        )
        coefficients[k, :, 2] = (
            sign * 0.5 * a * np.where(accelerating, 1.0, np.where(decelerating, -1.0, 0.0))
        )
    coefficients[:, ~moving, :] = 0.0
    coefficients[:, ~moving, 0] = q_start[~moving]
    return breaks, coefficients
