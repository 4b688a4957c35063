"""The Controller protocol and the capabilities a controller may require."""

from __future__ import annotations

import enum
from typing import ClassVar, Protocol, runtime_checkable

from roboctl.types import Reference, RobotState, TorqueCommand


class Capability(enum.Flag):
    """What a controller needs from the setup, checked before its first step."""

    NONE = 0
    MODEL = enum.auto()
    """A rigid-body model of the robot."""
    FT_SENSOR = enum.auto()
    """A measured or estimated external wrench in ``RobotState.wrench``."""


@runtime_checkable
class Controller(Protocol):
    """Maps ``(RobotState, Reference)`` to joint torques.

    A controller owns its model and its internal memory (integrators, estimates), nothing
    else: it never touches the plant. ``reset`` clears the memory and must be idempotent;
    ``compute`` is called once per control tick.
    """

    requires: ClassVar[Capability]

    @property
    def dof(self) -> int:
        """Number of joints the controller commands."""
        ...

    def reset(self, state: RobotState) -> None:
        """Clear internal memory and check ``state`` matches the controller's robot."""
        ...

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m] for this tick."""
        ...
