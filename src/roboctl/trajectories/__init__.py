"""Joint-space and task-space references.

Joint trajectories are sampled as :class:`roboctl.types.JointReference`; Cartesian ones (in
:mod:`roboctl.trajectories.cartesian`) as :class:`roboctl.types.CartesianReference`, and
:class:`TaskSpaceTrajectory` turns a Cartesian one into the
:class:`roboctl.types.TaskReference` task-space controllers track (with the null-space
posture and, for contact, the surface normal and the desired wrench).
"""

from typing import TYPE_CHECKING

from roboctl._lazy import lazy_exports

if TYPE_CHECKING:
    from roboctl.trajectories.cubic import CubicTrajectory
    from roboctl.trajectories.fourier import FourierTrajectory
    from roboctl.trajectories.minimum_jerk import MinimumJerkTrajectory
    from roboctl.trajectories.online import OnlineTrajectory
    from roboctl.trajectories.quintic import QuinticTrajectory
    from roboctl.trajectories.setpoint import Setpoint
    from roboctl.trajectories.sinusoid import SinusoidTrajectory
    from roboctl.trajectories.spline import SplineEndCondition, SplineTrajectory
    from roboctl.trajectories.task_space import PoseHold, TaskSpaceTrajectory
    from roboctl.trajectories.trajectory import Trajectory
    from roboctl.trajectories.trapezoidal import TrapezoidalTrajectory

__all__ = [
    "CubicTrajectory",
    "FourierTrajectory",
    "MinimumJerkTrajectory",
    "OnlineTrajectory",
    "PoseHold",
    "QuinticTrajectory",
    "Setpoint",
    "SinusoidTrajectory",
    "SplineEndCondition",
    "SplineTrajectory",
    "TaskSpaceTrajectory",
    "Trajectory",
    "TrapezoidalTrajectory",
]

lazy_exports(__name__, __file__)
