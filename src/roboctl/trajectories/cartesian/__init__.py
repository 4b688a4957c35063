"""Cartesian (tool-pose) references sampled as :class:`roboctl.types.CartesianReference`.

A path in SE(3) is driven by a scalar :class:`TimeScaling` ``s(t)``; orientations are
interpolated on SO(3) (log/exp maps), never through Euler angles.
"""

from typing import TYPE_CHECKING

from roboctl._lazy import lazy_exports

if TYPE_CHECKING:
    from roboctl.trajectories.cartesian.cartesian_trajectory import CartesianTrajectory
    from roboctl.trajectories.cartesian.circle import CircleTrajectory
    from roboctl.trajectories.cartesian.circle_orientation import CircleOrientation
    from roboctl.trajectories.cartesian.line import LineTrajectory
    from roboctl.trajectories.cartesian.pose_sequence import PoseSequenceTrajectory
    from roboctl.trajectories.cartesian.quintic_scaling import QuinticScaling
    from roboctl.trajectories.cartesian.time_scaling import TimeScaling
    from roboctl.trajectories.cartesian.trapezoidal_scaling import TrapezoidalScaling

__all__ = [
    "CartesianTrajectory",
    "CircleOrientation",
    "CircleTrajectory",
    "LineTrajectory",
    "PoseSequenceTrajectory",
    "QuinticScaling",
    "TimeScaling",
    "TrapezoidalScaling",
]

lazy_exports(__name__, __file__)
