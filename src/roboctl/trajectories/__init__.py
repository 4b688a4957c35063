"""Joint-space references sampled as :class:`roboctl.types.Reference`."""

from roboctl.trajectories.quintic import QuinticTrajectory
from roboctl.trajectories.setpoint import Setpoint
from roboctl.trajectories.trajectory import Trajectory

__all__ = ["QuinticTrajectory", "Setpoint", "Trajectory"]
