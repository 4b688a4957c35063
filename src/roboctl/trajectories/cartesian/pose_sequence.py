"""A chain of straight-line, geodesic-orientation segments through tool poses."""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence

import pinocchio as pin

from roboctl.trajectories.cartesian._checks import check_pose, check_time
from roboctl.trajectories.cartesian.line import LineTrajectory
from roboctl.trajectories.cartesian.quintic_scaling import QuinticScaling
from roboctl.trajectories.cartesian.time_scaling import TimeScaling
from roboctl.types import CartesianReference


class PoseSequenceTrajectory:
    """Visit tool poses in order, one :class:`LineTrajectory` (straight line + SLERP) per
    segment, each scaled rest to rest.

    The tool stops at every waypoint: each segment's scaling starts and ends with ``ṡ = 0``, so
    the pose is continuous, every waypoint is reached exactly at its scheduled time with zero
    twist, and with the default minimum-jerk scaling (``s̈ = 0`` at the ends too) the
    acceleration is continuous as well. This is the simplest law that is exact at the
    waypoints and never overshoots between them; blending through waypoints without stopping
    is faster but cuts corners, so it is not what this class does.

    Args:
        poses: Tool poses in the world, at least two; ``poses[0]`` is held before ``t_start``
            and ``poses[-1]`` after the end.
        durations: Time [s] of each segment, ``len(poses) − 1`` positive values.
        scaling: Builds a segment's time law from its duration (a rest-to-rest scaling, e.g.
            ``QuinticScaling`` or ``TrapezoidalScaling``).
        t_start: Time [s] the first segment starts.
    """

    def __init__(
        self,
        poses: Sequence[pin.SE3],
        durations: Sequence[float],
        scaling: Callable[[float], TimeScaling] = QuinticScaling,
        t_start: float = 0.0,
    ) -> None:
        checked = [check_pose(f"poses[{i}]", pose) for i, pose in enumerate(poses)]
        if len(checked) < 2:
            raise ValueError(f"poses must hold at least two poses, got {len(checked)}")
        if len(durations) != len(checked) - 1:
            raise ValueError(
                f"durations must hold one value per segment ({len(checked) - 1}), "
                f"got {len(durations)}"
            )
        for i, duration in enumerate(durations):
            if not (math.isfinite(duration) and duration > 0):
                raise ValueError(f"durations[{i}] must be a positive number of seconds")
        self.t_start = check_time("t_start", t_start)
        self.segments: list[LineTrajectory] = []
        start = self.t_start
        for i, duration in enumerate(durations):
            segment = LineTrajectory(checked[i], checked[i + 1], scaling(duration), start)
            self.segments.append(segment)
            start = segment.duration
        # Segment i is sampled for t in (starts[i], starts[i + 1]]; waypoints are shared.
        self._ends = [segment.duration for segment in self.segments]

    @property
    def waypoint_times(self) -> list[float]:
        """Times [s] at which each pose of the sequence is reached (at rest)."""
        return [self.t_start, *self._ends]

    @property
    def duration(self) -> float:
        """End time [s] of the last segment."""
        return self._ends[-1]

    def sample(self, t: float) -> CartesianReference:
        """Tool pose, world-aligned twist and acceleration at time ``t`` [s]."""
        index = min(bisect.bisect_left(self._ends, t), len(self.segments) - 1)
        return self.segments[index].sample(t)
