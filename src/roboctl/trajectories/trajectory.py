"""The Trajectory protocol: a joint or task reference that can be sampled at any time."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from roboctl.capability import Capability
from roboctl.types import Reference


@runtime_checkable
class Trajectory(Protocol):
    """A reference that can be sampled at any time: joint motion ``(q, q̇, q̈)(t)``
    synchronised across joints (a :class:`~roboctl.types.JointReference`), or tool motion
    with its interaction (a :class:`~roboctl.types.TaskReference`).

    Before its start a trajectory holds its first sample, after its end its last, both at rest
    unless the trajectory says otherwise. ``provides`` says which kind it samples
    (``JOINT_REFERENCE`` or ``TASK_REFERENCE``), so a setup can check its controller before
    the first tick.
    """

    @property
    def provides(self) -> Capability:
        """The kind of reference this trajectory samples."""
        ...

    @property
    def dof(self) -> int:
        """Number of joints."""
        ...

    @property
    def duration(self) -> float:
        """Time [s] after which the reference stays constant."""
        ...

    def sample(self, t: float) -> Reference:
        """The reference at time ``t`` [s]."""
        ...
