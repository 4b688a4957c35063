"""The Plant protocol: the robot as it really is, or a simulator of it."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from roboctl._validation import ArrayLike
from roboctl.types import FloatArray, RobotState, SensorReading

#: A joint speed [rad/s] no arm reaches; beyond it a simulation has blown up.
MAX_PLAUSIBLE_SPEED = 1e3


@runtime_checkable
class Plant(Protocol):
    """Takes joint torques, gives sensor readings. Never exposes simulator handles.

    A plant advances in steps of ``timestep``; a control period spans an integer number of
    them (``step(tau, substeps)`` holds ``tau`` for all of them).
    """

    @property
    def dof(self) -> int:
        """Number of actuated joints."""
        ...

    @property
    def timestep(self) -> float:
        """Integration step [s]."""
        ...

    @property
    def time(self) -> float:
        """Current simulated time [s]."""
        ...

    @property
    def measures_wrench(self) -> bool:
        """Whether readings carry a tool wrench (``SensorReading.wrench``)."""
        ...

    def reset(self, q: ArrayLike, v: ArrayLike | None = None) -> SensorReading:
        """Put the robot at joint positions ``q`` [rad] and velocities ``v`` [rad/s] (default
        zero), time 0, and return the first sensor reading."""
        ...

    def step(self, tau: ArrayLike, substeps: int = 1) -> SensorReading:
        """Apply joint torques ``tau`` [N·m] for ``substeps`` plant steps, then read sensors.

        Raises:
            DimensionMismatch: If ``tau`` has the wrong length.
            NonFiniteValue: If ``tau`` contains NaN or infinities (nothing is applied).
            SimulationDiverged: If the state becomes non-finite or unstable.
        """
        ...

    def tool_wrench(self) -> FloatArray:
        """True wrench on the tool over the last step [N, N·m] (contact and external), world
        axes, linear first; zero for plants without interaction (tests and metrics only)."""
        ...

    def ground_truth(self) -> RobotState:
        """The exact state, for tests and metrics; controllers never see it."""
        ...
