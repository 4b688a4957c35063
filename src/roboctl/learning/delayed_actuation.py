"""DelayedActuationPlant: a plant whose torques arrive a few control ticks late."""

from __future__ import annotations

from collections import deque

import numpy as np

from roboctl._validation import ArrayLike, as_vector
from roboctl.plants.plant import Plant
from roboctl.types import FloatArray, RobotState, SensorReading


class DelayedActuationPlant:
    """Wraps a plant so the torque commanded at tick ``k`` is applied at tick ``k + d``.

    Real drives add a bus and amplifier latency of one or a few control periods; a policy
    trained on an ideal plant can exploit zero latency and go unstable on hardware. Each call
    to :meth:`step` is one tick; until ``d`` commands have arrived the plant receives zero
    torque (the drives start disabled).

    Args:
        plant: The plant to delay.
        delay_ticks: ``d`` ≥ 0, in calls to :meth:`step` (control ticks); 0 passes through.
    """

    def __init__(self, plant: Plant, delay_ticks: int) -> None:
        if isinstance(delay_ticks, bool) or not isinstance(delay_ticks, int | np.integer):
            raise TypeError(f"delay_ticks must be an int, got {delay_ticks!r}")
        if delay_ticks < 0:
            raise ValueError(f"delay_ticks must be 0 or more control ticks, got {delay_ticks}")
        self.plant = plant
        self.delay_ticks = int(delay_ticks)
        self._pending: deque[FloatArray] = deque()
        self._zero = np.zeros(plant.dof)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.plant.dof

    @property
    def timestep(self) -> float:
        """Integration step [s] of the wrapped plant."""
        return self.plant.timestep

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.plant.time

    @property
    def measures_wrench(self) -> bool:
        """Whether the wrapped plant measures a tool wrench."""
        return self.plant.measures_wrench

    def reset(self, q: ArrayLike, v: ArrayLike | None = None) -> SensorReading:
        """Reset the wrapped plant and drop every command in flight."""
        self._pending.clear()
        return self.plant.reset(q, v)

    def step(self, tau: ArrayLike, substeps: int = 1) -> SensorReading:
        """Queue ``tau`` [N·m] and apply the command from ``delay_ticks`` ticks ago."""
        command = as_vector("tau", tau, self.plant.dof).copy()
        if self.delay_ticks == 0:
            return self.plant.step(command, substeps)
        self._pending.append(command)
        applied = self._pending.popleft() if len(self._pending) > self.delay_ticks else self._zero
        return self.plant.step(applied, substeps)

    def tool_wrench(self) -> FloatArray:
        """True tool wrench of the wrapped plant [N, N·m]."""
        return self.plant.tool_wrench()

    def ground_truth(self) -> RobotState:
        """Exact state of the wrapped plant (tests and metrics only)."""
        return self.plant.ground_truth()

    def __repr__(self) -> str:
        return f"DelayedActuationPlant({self.plant!r}, delay_ticks={self.delay_ticks})"
