"""TaskSpaceTrajectory: a Cartesian tool reference with a null-space posture and, for contact
tasks, a desired wrench and the surface normal, sampled as a TaskReference."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from roboctl._validation import ArrayLike, as_vector
from roboctl.capability import Capability
from roboctl.trajectories.cartesian.cartesian_trajectory import CartesianTrajectory
from roboctl.types import CartesianReference, FloatArray, TaskReference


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
    """The reference of a task-space controller: samples :class:`~roboctl.types.TaskReference`.

    The tool motion (pose, twist, acceleration) comes from ``cartesian``; the ``posture``
    [rad] that redundant arms are pulled toward in the null space, the desired ``wrench`` and
    the contact ``normal`` are constant. The arrays are read-only: every sample shares them.

    Args:
        cartesian: The tool reference.
        posture: Joint posture [rad] for the null space, one entry per joint.
        wrench: Desired wrench (6,) [N, N·m] the environment exerts on the tool (F/T sensor
            convention: world axes, linear first), e.g. ``[0, 0, 10, 0, 0, 0]`` to press with
            10 N on a +z table; ``None`` (default) in free space.
        normal: Contact-surface normal (3,) in the world frame, pointing out of the surface
            toward the tool (normalised here); ``None`` (default) in free space. With both
            given, the normal force ``wrench · normal`` must be ≥ 0 (a surface can only push).
    """

    def __init__(
        self,
        cartesian: CartesianTrajectory,
        posture: ArrayLike,
        *,
        wrench: ArrayLike | None = None,
        normal: ArrayLike | None = None,
    ) -> None:
        if not isinstance(cartesian, CartesianTrajectory):
            raise TypeError(
                f"cartesian must be a CartesianTrajectory (e.g. LineTrajectory or "
                f"PoseHold(pose)), got {type(cartesian).__name__}"
            )
        posture_array = np.asarray(posture, dtype=float)
        if posture_array.ndim != 1 or posture_array.size == 0:
            raise ValueError(
                f"posture must be a joint vector [rad], one entry per joint, got shape "
                f"{posture_array.shape}"
            )
        self.cartesian = cartesian
        self.posture = _read_only(as_vector("posture", posture_array, posture_array.size))
        self.wrench = None if wrench is None else _read_only(_fixed_vector("wrench", wrench, 6))
        self.normal = None if normal is None else _read_only(_unit_normal(normal))
        if self.wrench is not None and self.normal is not None:
            pressing = float(self.wrench[:3] @ self.normal)
            if pressing < 0:
                raise ValueError(
                    f"wrench · normal is {pressing:.6g} N, but a surface can only push (≥ 0); "
                    "the wrench is what the surface exerts on the tool: to press on a +z "
                    "table give a positive wrench[2]"
                )
        # A contact target (a normal and a desired wrench) is what force control needs.
        self.provides: Capability = Capability.TASK_REFERENCE
        if self.wrench is not None and self.normal is not None:
            self.provides |= Capability.CONTACT_TARGET

    @property
    def dof(self) -> int:
        """Number of joints."""
        return int(self.posture.size)

    @property
    def duration(self) -> float:
        """Duration of the tool reference [s]."""
        return self.cartesian.duration

    def sample(self, t: float) -> TaskReference:
        """The tool reference at ``t`` [s], with the posture and the contact target."""
        tool = self.cartesian.sample(t)
        return TaskReference(
            t, tool.pose, tool.twist, tool.acceleration, self.posture, self.wrench, self.normal
        )


def _fixed_vector(name: str, value: ArrayLike, size: int) -> FloatArray:
    """``value`` as a finite float vector of ``size`` entries, or a one-line error."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {size} numbers, got {value!r}") from None
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got shape {array.shape}")
    return as_vector(name, array, size)  # NonFiniteValue on NaN or infinity


def _unit_normal(value: ArrayLike) -> FloatArray:
    """``value`` normalised to unit length, or a one-line error if it is not a non-zero
    finite 3-vector."""
    normal = _fixed_vector("normal", value, 3)
    length = float(np.linalg.norm(normal))
    if length == 0.0:
        raise ValueError(
            "normal must be a non-zero vector (the surface's outward direction), got [0, 0, 0]"
        )
    return normal / length


def _read_only(array: FloatArray) -> FloatArray:
    """A read-only copy of ``array`` (it is shared by every sample)."""
    result = np.array(array, dtype=float)
    result.flags.writeable = False
    return result
