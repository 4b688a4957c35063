"""TaskSpaceTrajectory: a Cartesian tool reference packed into the joint Reference."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from roboctl._validation import ArrayLike, as_vector
from roboctl.trajectories.cartesian.cartesian_trajectory import CartesianTrajectory
from roboctl.types import CartesianReference, Reference


class PoseHold:
    """Hold the tool at one pose, at rest (a Cartesian regulation task).

    Args:
        pose: Tool pose in the world frame.
    """

    def __init__(self, pose: pin.SE3) -> None:
        self.pose = pin.SE3(pose)
        self._zero = np.zeros(6)

    @property
    def duration(self) -> float:
        """0: the reference never changes."""
        return 0.0

    def sample(self, t: float) -> CartesianReference:
        """The held pose, zero twist and acceleration."""
        return CartesianReference(t=t, pose=self.pose, twist=self._zero, acceleration=self._zero)


class TaskSpaceTrajectory:
    """A joint-space Trajectory whose samples carry a tool reference in ``Reference.task``.

    Task-space controllers track ``task``; the joint part is a constant ``posture`` [rad] that
    redundant arms are pulled toward in the null space (q̇ and q̈ zero).

    Args:
        cartesian: The tool reference.
        posture: Joint posture [rad] for the null space.
    """

    def __init__(self, cartesian: CartesianTrajectory, posture: ArrayLike) -> None:
        posture_array = np.asarray(posture, dtype=float)
        self.posture = as_vector("posture", posture_array, posture_array.size)
        self.cartesian = cartesian
        self._zeros = np.zeros(self.posture.size)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return int(self.posture.size)

    @property
    def duration(self) -> float:
        """Duration of the tool reference [s]."""
        return self.cartesian.duration

    def sample(self, t: float) -> Reference:
        """The posture, with the tool reference at ``t`` [s] attached."""
        return Reference(
            t=t, q=self.posture, v=self._zeros, a=self._zeros, task=self.cartesian.sample(t)
        )
