"""The Estimator protocol: sensor readings in, the state a controller may know out."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from roboctl.capability import Capability
from roboctl.types import RobotState, SensorReading


@runtime_checkable
class Estimator(Protocol):
    """A streaming estimator, updated once per control tick.

    ``reset`` starts it from a first reading (the robot at rest or moving) and returns the
    first estimate; ``update`` folds in one more reading. Estimators never see ground truth.
    What an estimator does not estimate it passes through unchanged: a velocity filter hands
    on ``reading.wrench`` (a plant's F/T sensor) as ``RobotState.wrench``.
    """

    @property
    def provides(self) -> Capability:
        """What the estimator adds to what the plant's sensors provide: ``FT_SENSOR`` when it
        estimates ``RobotState.wrench`` itself (a momentum observer), else ``NONE``."""
        ...

    def reset(self, reading: SensorReading) -> RobotState:
        """Start from ``reading`` and return the first estimate."""
        ...

    def update(self, reading: SensorReading) -> RobotState:
        """Fold in the next reading (one control period later) and return the estimate."""
        ...
