"""Cubic spline through timed via points."""

from __future__ import annotations

from enum import Enum

import numpy as np
from scipy.interpolate import CubicSpline

from roboctl._validation import ArrayLike
from roboctl.errors import NonFiniteValue
from roboctl.models.limits import JointLimits
from roboctl.trajectories._piecewise_polynomial import PiecewisePolynomial
from roboctl.types import FloatArray


class SplineEndCondition(Enum):
    """What a :class:`SplineTrajectory` fixes at its first and last via point."""

    #: Zero velocity at both ends: the motion starts and ends at rest.
    CLAMPED = "clamped"
    #: Zero acceleration at both ends; the end velocities are whatever the fit gives.
    NATURAL = "natural"


class SplineTrajectory(PiecewisePolynomial):
    """A C² cubic spline per joint through via points ``positions[k]`` [rad] at
    ``times[k]`` [s], fitted by :class:`scipy.interpolate.CubicSpline`.

    The fit runs once, at construction; ``sample`` evaluates the resulting cubics itself
    (bisection on the knots and one matrix–vector product), because asking
    ``CubicSpline`` for q, q̇ and q̈ costs about three times as much per tick.

    Before ``times[0]`` the trajectory holds ``positions[0]`` and after ``times[-1]`` it holds
    ``positions[-1]``, at rest. With :attr:`SplineEndCondition.NATURAL` the velocity at the
    ends is in general not zero, so the held pose is reached with a velocity step.

    Args:
        times: Via-point times [s], shape (K+1,), K ≥ 1, strictly increasing.
        positions: Via-point joint positions [rad], shape (K+1, n).
        end_condition: Boundary condition at both ends.
        limits: Joint limits to enforce; ``None`` leaves the motion unchecked.

    Raises:
        TrajectoryLimitViolation: If the spline breaks a joint limit (checked exactly, from
            the roots of each cubic's derivatives).
    """

    def __init__(
        self,
        times: ArrayLike,
        positions: ArrayLike,
        end_condition: SplineEndCondition = SplineEndCondition.CLAMPED,
        *,
        limits: JointLimits | None = None,
    ) -> None:
        self.times = _knot_times(times)
        self.positions = _via_points(positions, self.times.size)
        # Untyped callers may pass a string: refuse it rather than guess (no string dispatch).
        if not isinstance(end_condition, SplineEndCondition):
            known = ", ".join(  # type: ignore[unreachable]
                f"SplineEndCondition.{c.name}" for c in SplineEndCondition
            )
            raise TypeError(f"end_condition must be one of {known}, got {end_condition!r}")
        self.end_condition = end_condition
        spline = CubicSpline(self.times, self.positions, axis=0, bc_type=end_condition.value)
        # spline.c has shape (4, K, n), highest power first, in local time t − times[k].
        coefficients = np.ascontiguousarray(np.asarray(spline.c)[::-1].transpose(1, 2, 0))
        super().__init__(
            self.times, coefficients, q_before=self.positions[0], q_after=self.positions[-1]
        )
        if limits is not None:
            self.check_limits(limits, "spread the via points out in time")


def _knot_times(times: ArrayLike) -> FloatArray:
    array = np.array(times, dtype=float)
    if array.ndim != 1 or array.size < 2:
        raise ValueError(f"times must be a 1-D array of at least 2 times, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise NonFiniteValue("times", array)
    if not (np.diff(array) > 0).all():
        raise ValueError(f"times must be strictly increasing, got {array.tolist()}")
    return array


def _via_points(positions: ArrayLike, count: int) -> FloatArray:
    array = np.array(positions, dtype=float)
    if array.ndim != 2 or array.shape[0] != count or array.shape[1] == 0:
        raise ValueError(
            f"positions must have shape ({count}, n): one row of joint positions per time, "
            f"got shape {array.shape}"
        )
    if not np.isfinite(array).all():
        raise NonFiniteValue("positions", array.ravel())
    return array
