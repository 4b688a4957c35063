"""The robot boundary: what a control loop needs from a robot, in-process or remote."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from roboctl._validation import ArrayLike
from roboctl.errors import RoboctlError
from roboctl.types import SensorReading


@runtime_checkable
class RobotInterface(Protocol):
    """Takes joint torques, gives sensor readings: the Plant protocol's loop-facing half.

    Every :class:`~roboctl.plants.plant.Plant` is a RobotInterface, and so is
    :class:`~roboctl.runtime.udp_link.UdpRobotLink` (a robot behind a UDP link), so the same
    controller runs against either. A remote robot keeps its own clock: ``step`` returns the
    next reading when the robot has one, and raises :class:`CommunicationFault` when the
    robot is lost.
    """

    @property
    def dof(self) -> int:
        """Number of actuated joints."""
        ...

    @property
    def measures_wrench(self) -> bool:
        """Whether readings carry a tool wrench (``SensorReading.wrench``)."""
        ...

    def reset(self, q: ArrayLike, v: ArrayLike | None = None) -> SensorReading:
        """Put the robot at ``q`` [rad], ``v`` [rad/s] (default zero); the first reading."""
        ...

    def step(self, tau: ArrayLike, substeps: int = 1) -> SensorReading:
        """Apply joint torques ``tau`` [N·m] and return the next reading.

        Raises:
            DimensionMismatch: If ``tau`` has the wrong length.
            NonFiniteValue: If ``tau`` has NaN or infinities (nothing is applied or sent).
            CommunicationFault: If the robot is unreachable (remote robots).
        """
        ...


class CommunicationFault(RoboctlError):
    """The robot link lost contact: too many ticks without a state, or the robot reported
    its own communication safe state. The loop should trip its safety layer
    (``SafetyController.trip(TripSource.COMMUNICATION, ...)``) and stop commanding."""
