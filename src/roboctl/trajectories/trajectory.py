"""The Trajectory protocol: a joint reference that can be sampled at any time."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from roboctl.types import Reference


@runtime_checkable
class Trajectory(Protocol):
    """A joint-space reference ``(q, q̇, q̈)(t)``, synchronised across joints.

    Before its start a trajectory holds its first sample, after its end its last, both at rest
    unless the trajectory says otherwise.
    """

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
