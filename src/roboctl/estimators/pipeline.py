"""EstimatorPipeline: velocity estimation and external-wrench observation in one estimator."""

from __future__ import annotations

from roboctl.estimators.estimator import Estimator
from roboctl.estimators.momentum_observer import MomentumObserver
from roboctl.types import RobotState, SensorReading


class EstimatorPipeline:
    """Runs a velocity estimator, then a momentum observer on its output.

    Args:
        velocity: Joint-velocity estimator; ``None`` uses the plant's velocity reading.
        observer: Momentum observer filling ``RobotState.wrench``; ``None`` for no wrench.
    """

    def __init__(
        self, velocity: Estimator | None = None, observer: MomentumObserver | None = None
    ) -> None:
        self.velocity = velocity
        self.observer = observer

    def reset(self, reading: SensorReading) -> RobotState:
        """Start both stages from the first reading."""
        if self.velocity is None:
            state = RobotState(t=reading.t, q=reading.q, v=reading.v)
        else:
            state = self.velocity.reset(reading)
        if self.observer is None:
            return state
        self.observer.reset(state)
        return RobotState(t=state.t, q=state.q, v=state.v, wrench=self.observer.wrench())

    def update(self, reading: SensorReading) -> RobotState:
        """Estimate the velocity, then update the observer with the applied torque."""
        if self.velocity is None:
            state = RobotState(t=reading.t, q=reading.q, v=reading.v)
        else:
            state = self.velocity.update(reading)
        if self.observer is None:
            return state
        self.observer.update(state, reading.tau_applied)
        return RobotState(t=state.t, q=state.q, v=state.v, wrench=self.observer.wrench())
