"""DelayedPlant: a plant whose actuators answer a fixed number of control ticks late."""

from __future__ import annotations

from collections import deque

import numpy as np

from roboctl._validation import ArrayLike, as_vector
from roboctl.plants.plant import Plant
from roboctl.types import FloatArray, RobotState, SensorReading


class DelayedPlant:
    """Wraps a plant so that each torque command takes effect ``delay_ticks`` steps later.

    Models the transport and amplifier delay between controller and motors. Until the first
    command has travelled through, the first command is applied (rather than zero torque,
    which would drop the arm at start-up).

    Args:
        plant: The plant to wrap.
        delay_ticks: Delay in control ticks (calls to ``step``), ≥ 0.
    """

    def __init__(self, plant: Plant, delay_ticks: int) -> None:
        if not (isinstance(delay_ticks, int) and delay_ticks >= 0):
            raise ValueError(f"delay_ticks must be a non-negative integer, got {delay_ticks!r}")
        self.plant = plant
        self.delay_ticks = delay_ticks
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
    def measures_wrench(self) -> bool:
        """Whether readings carry a tool wrench."""
        return self.plant.measures_wrench

    def reset(self, q: ArrayLike, v: ArrayLike | None = None) -> SensorReading:
        """Reset the wrapped plant and empty the delay line."""
        self._queue.clear()
        return self.plant.reset(q, v)

    def step(self, tau: ArrayLike, substeps: int = 1) -> SensorReading:
        """Queue ``tau`` [N·m] and apply the command from ``delay_ticks`` ticks ago."""
        tau = as_vector("tau", tau, self.plant.dof).copy()
        if not self._queue:
            self._queue.extend(tau for _ in range(self.delay_ticks))
        self._queue.append(tau)
        return self.plant.step(self._queue.popleft(), substeps)

    def tool_wrench(self) -> FloatArray:
        """True tool wrench of the wrapped plant [N, N·m]."""
        return np.asarray(self.plant.tool_wrench())

    def ground_truth(self) -> RobotState:
        """Exact state of the wrapped plant."""
        return self.plant.ground_truth()
