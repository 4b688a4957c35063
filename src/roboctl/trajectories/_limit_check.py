"""Refusing trajectories that break joint limits, given each joint's extreme values."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roboctl.errors import DimensionMismatch, TrajectoryLimitViolation
from roboctl.models.limits import JointLimits
from roboctl.types import FloatArray

#: Relative slack [-] granted before a value counts as breaking its limit. A trajectory built to
#: touch a limit (a trapezoid cruising at the velocity limit) reaches it only up to rounding;
#: 1e-9 is far above that rounding (~1e-15) and far below any physical margin.
LIMIT_TOLERANCE = 1e-9

POSITION_REMEDY = "keep the positions inside the joint's limits or lower the amplitude"


@dataclass(frozen=True, slots=True)
class Extremes:
    """Per-joint lowest and highest value of one quantity and the times [s] they occur."""

    low: FloatArray
    t_low: FloatArray
    high: FloatArray
    t_high: FloatArray


def slack(bound: FloatArray) -> FloatArray:
    """Allowed overshoot beyond ``bound`` (rounding only; see :data:`LIMIT_TOLERANCE`)."""
    finite = np.where(np.isfinite(bound), np.abs(bound), 0.0)
    return LIMIT_TOLERANCE * np.maximum(finite, 1.0)


def check_dof(limits: JointLimits, dof: int) -> None:
    """Raise DimensionMismatch unless ``limits`` has one entry per joint of the trajectory."""
    if limits.dof != dof:
        raise DimensionMismatch("limits", (dof,), (limits.dof,))


def check_extremes(
    limits: JointLimits,
    position: Extremes,
    velocity: Extremes,
    acceleration: Extremes,
    remedy: str,
) -> None:
    """Raise :class:`TrajectoryLimitViolation` for the first broken limit.

    Positions are checked first, then velocities, then accelerations; within one quantity the
    lowest joint index is reported.

    Args:
        limits: The robot's joint limits.
        position: Extremes of q [rad].
        velocity: Extremes of v [rad/s].
        acceleration: Extremes of a [rad/s²].
        remedy: What to change when a velocity or acceleration limit is broken.
    """
    check_dof(limits, position.low.size)
    low_bound, high_bound = limits.position_min, limits.position_max
    below = position.low < low_bound - slack(low_bound)
    above = position.high > high_bound + slack(high_bound)
    if (below | above).any():
        j = int(np.flatnonzero(below | above)[0])
        if below[j]:
            value, bound, t = position.low[j], low_bound[j], position.t_low[j]
        else:
            value, bound, t = position.high[j], high_bound[j], position.t_high[j]
        raise TrajectoryLimitViolation(
            j, "position", float(value), float(bound), float(t), POSITION_REMEDY
        )
    for name, extremes, bound in (
        ("velocity", velocity, limits.velocity_max),
        ("acceleration", acceleration, limits.acceleration_max),
    ):
        allowed = bound + slack(bound)
        too_low = extremes.low < -allowed
        too_high = extremes.high > allowed
        if (too_low | too_high).any():
            j = int(np.flatnonzero(too_low | too_high)[0])
            # Report whichever side is worse for that joint.
            if too_high[j] and (not too_low[j] or extremes.high[j] >= -extremes.low[j]):
                value, t = extremes.high[j], extremes.t_high[j]
            else:
                value, t = extremes.low[j], extremes.t_low[j]
            raise TrajectoryLimitViolation(j, name, float(value), float(bound[j]), float(t), remedy)
