"""The robot boundary: the Plant protocol (what the engine drives — a simulator, or a robot
behind a link), SimulatedPlant (a plant that also knows the exact state), ExactReadings (one
that says its readings are that state) and Brakes (a plant whose joints can be braked)."""

from __future__ import annotations

from typing import Protocol, cast, runtime_checkable

from roboctl._validation import ArrayLike
from roboctl.capability import Capability
from roboctl.types import FloatArray, RobotState, SensorReading

#: A joint speed [rad/s] no arm reaches; beyond it a simulation has blown up.
MAX_PLAUSIBLE_SPEED = 1e3


@runtime_checkable
class Plant(Protocol):
    """Takes joint torques, gives sensor readings. Never exposes simulator handles.

    A plant advances in steps of ``timestep``; a control period spans an integer number of
    them (``step(tau, substeps)`` holds ``tau`` for all of them). The arrays in a reading are
    fresh each step and never written to afterwards, so a log may keep them. A robot behind a
    link (:class:`~roboctl.runtime.udp_link.UdpRobotLink`) is a Plant too: it keeps its own
    clock, and ``step`` raises :class:`~roboctl.errors.CommunicationFault` when the robot is
    lost.
    """

    @property
    def dof(self) -> int:
        """Number of actuated joints."""
        ...

    @property
    def timestep(self) -> float:
        """Step [s] of ``step``; a control period spans an integer number of them."""
        ...

    @property
    def provides(self) -> Capability:
        """What the plant's sensors give the controller: ``FT_SENSOR`` when readings carry a
        tool wrench (``SensorReading.wrench``), else ``NONE``."""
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
            CommunicationFault: If a remote robot is lost.
        """
        ...


@runtime_checkable
class SimulatedPlant(Plant, Protocol):
    """A plant that knows the exact state — for tests, metrics and the log, never for
    controllers."""

    @property
    def time(self) -> float:
        """Current simulated time [s]."""
        ...

    def tool_wrench(self) -> FloatArray:
        """True wrench on the tool over the last step [N, N·m] (contact and external), world
        axes, linear first; zero for plants without interaction."""
        ...

    def ground_truth(self) -> RobotState:
        """The exact state (arrays never written to afterwards)."""
        ...


@runtime_checkable
class ExactReadings(Protocol):
    """A simulated plant that says whether its readings are its exact state (ideal joint
    sensors: no noise, no quantisation), so that a log need not keep the state twice.

    Only the plant's class itself declares it (see :func:`has_exact_readings`): a wrapper
    that forwards attributes it lacks (``__getattr__``) may change the readings it passes on,
    so the wrapped plant's answer does not carry over."""

    @property
    def readings_are_exact(self) -> bool:
        """Whether every reading's ``q`` and ``v`` equal :meth:`SimulatedPlant.ground_truth`'s
        (asked when a run starts)."""
        ...


def has_exact_readings(plant: object) -> bool:
    """Whether ``plant``'s class declares :class:`ExactReadings` and the plant's readings are
    exact now."""
    declared = isinstance(getattr(type(plant), "readings_are_exact", None), property)
    return declared and bool(cast(ExactReadings, plant).readings_are_exact)


@runtime_checkable
class Brakes(Protocol):
    """A plant with joint brakes: once engaged they hold every joint where it is, whatever
    torque is commanded, as a robot's holding brakes do (the safety layer's ``STOPPED``
    state engages them; :meth:`Plant.reset` releases them)."""

    @property
    def brakes_engaged(self) -> bool:
        """Whether the brakes hold the joints."""
        ...

    def engage_brakes(self) -> None:
        """Hold every joint at its current position from the next step on."""
        ...

    def release_brakes(self) -> None:
        """Free the joints again (the commanded torque moves them)."""
        ...
