"""EstimatorPipeline: velocity estimation and external-wrench observation in one estimator."""

from __future__ import annotations

from roboctl.capability import Capability
from roboctl.estimators.estimator import Estimator
from roboctl.estimators.momentum_observer import MomentumObserver
from roboctl.types import RobotState, SensorReading


class EstimatorPipeline:
    """Runs a velocity estimator, then a momentum observer on its output.

    Without an observer the reading's wrench (a plant's F/T sensor, or ``None``) passes
    through unchanged; with one, the observer's estimate replaces it.

    Args:
        velocity: Joint-velocity estimator; ``None`` uses the plant's velocity reading.
        observer: Momentum observer filling ``RobotState.wrench``; ``None`` for no wrench
            estimate.
    """

    def __init__(
        self, velocity: Estimator | None = None, observer: MomentumObserver | None = None
    ) -> None:
        self.velocity = velocity
        self.observer = observer

    @property
    def provides(self) -> Capability:
        """``FT_SENSOR`` with an observer (it estimates the tool wrench; alone, with no
        velocity stage, it is the observer used as an estimator), plus what the velocity
        stage provides (``NONE`` for the velocity filters)."""
        provided = Capability.NONE if self.velocity is None else self.velocity.provides
        return provided if self.observer is None else provided | Capability.FT_SENSOR

    def reset(self, reading: SensorReading) -> RobotState:
        """Start both stages from the first reading."""
        state = self._velocity(reading, start=True)
        if self.observer is None:
            return state
        self.observer.reset(state)
        return RobotState(t=state.t, q=state.q, v=state.v, wrench=self.observer.wrench())

    def update(self, reading: SensorReading) -> RobotState:
        """Estimate the velocity, then update the observer with the applied torque."""
        state = self._velocity(reading, start=False)
        if self.observer is None:
            return state
        self.observer.update(state, reading.tau_applied)
        return RobotState(t=state.t, q=state.q, v=state.v, wrench=self.observer.wrench())

    def _velocity(self, reading: SensorReading, *, start: bool) -> RobotState:
        if self.velocity is None:
            return RobotState(t=reading.t, q=reading.q, v=reading.v, wrench=reading.wrench)
        return self.velocity.reset(reading) if start else self.velocity.update(reading)
