"""DelayedPlant: a plant whose actuators answer a fixed number of control ticks late."""

from __future__ import annotations

import enum
from collections import deque

import numpy as np

from roboctl._validation import ArrayLike, as_vector
from roboctl.capability import Capability
from roboctl.plants.plant import Brakes, SimulatedPlant, has_exact_readings
from roboctl.types import FloatArray, RobotState, SensorReading


class DelayStart(enum.Enum):
    """What the plant receives before the first command has travelled through the delay."""

    FIRST_COMMAND = "first_command"
    """The first command, repeated: an arm already holding itself (scenarios)."""
    ZERO_TORQUE = "zero_torque"
    """Nothing: the drives start disabled (learning, so a policy cannot count on the hold)."""


class DelayedPlant:
    """Wraps a plant so that each torque command takes effect ``delay_ticks`` steps later.

    Models the bus and amplifier latency between controller and motors: the torque commanded
    at tick ``k`` is applied at tick ``k + d``. A policy or a gain set tuned on an ideal plant
    can rely on zero latency and go unstable on hardware; this makes that visible.

    Args:
        plant: The plant to wrap.
        delay_ticks: Delay ``d`` in control ticks (calls to ``step``), ≥ 0; 0 passes through.
        start: What is applied until the first command arrives.
    """

    def __init__(
        self,
        plant: SimulatedPlant,
        delay_ticks: int,
        *,
        start: DelayStart = DelayStart.FIRST_COMMAND,
    ) -> None:
        if isinstance(delay_ticks, bool) or not isinstance(delay_ticks, int | np.integer):
            raise ValueError(f"delay_ticks must be a non-negative integer, got {delay_ticks!r}")
        if delay_ticks < 0:
            raise ValueError(f"delay_ticks must be a non-negative integer, got {delay_ticks}")
        self.plant = plant
        self.delay_ticks = int(delay_ticks)
        self.start = start
        self._queue: deque[FloatArray] = deque()

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.plant.dof

    @property
    def timestep(self) -> float:
        """Integration step [s]."""
        return self.plant.timestep

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.plant.time

    @property
    def provides(self) -> Capability:
        """What the wrapped plant's sensors provide."""
        return self.plant.provides

    def reset(self, q: ArrayLike, v: ArrayLike | None = None) -> SensorReading:
        """Reset the wrapped plant and drop every command in flight."""
        self._queue.clear()
        return self.plant.reset(q, v)

    def step(self, tau: ArrayLike, substeps: int = 1) -> SensorReading:
        """Queue ``tau`` [N·m] and apply the command from ``delay_ticks`` ticks ago."""
        tau = as_vector("tau", tau, self.plant.dof).copy()
        if not self._queue:
            first = tau if self.start is DelayStart.FIRST_COMMAND else np.zeros_like(tau)
            self._queue.extend(first for _ in range(self.delay_ticks))
        self._queue.append(tau)
        return self.plant.step(self._queue.popleft(), substeps)

    def tool_wrench(self) -> FloatArray:
        """True tool wrench of the wrapped plant [N, N·m]."""
        return np.asarray(self.plant.tool_wrench())

    def ground_truth(self) -> RobotState:
        """Exact state of the wrapped plant (tests and metrics only)."""
        return self.plant.ground_truth()

    @property
    def readings_are_exact(self) -> bool:
        """Whether the wrapped plant's readings are its exact state."""
        return has_exact_readings(self.plant)

    # The brakes act on the joints, not through the drive: no delay.
    @property
    def brakes_engaged(self) -> bool:
        """Whether the wrapped plant's brakes hold the joints."""
        return self._brakes().brakes_engaged

    def engage_brakes(self) -> None:
        """Engage the wrapped plant's brakes (at once: they bypass the delayed drive)."""
        self._brakes().engage_brakes()

    def release_brakes(self) -> None:
        """Release the wrapped plant's brakes."""
        self._brakes().release_brakes()

    def _brakes(self) -> Brakes:
        if not isinstance(self.plant, Brakes):
            raise TypeError(f"the delayed plant {type(self.plant).__name__} has no brakes")
        return self.plant
