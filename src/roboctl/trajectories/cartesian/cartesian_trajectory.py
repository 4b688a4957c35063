"""The CartesianTrajectory protocol: a tool reference that can be sampled at any time."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from roboctl.types import CartesianReference


@runtime_checkable
class CartesianTrajectory(Protocol):
    """A tool-pose reference ``(pose, twist, acceleration)(t)`` in the world frame.

    The twist and acceleration are world-aligned, linear part first (see
    :class:`roboctl.types.CartesianReference`) and are the exact time derivatives of the pose.
    Before its start a trajectory holds its first sample, after its end its last, at rest.
    """

    @property
    def duration(self) -> float:
        """Time [s] after which the reference stays constant."""
        ...

    def sample(self, t: float) -> CartesianReference:
        """The reference at time ``t`` [s]."""
        ...
