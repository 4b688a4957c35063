"""Estimators pass through what they do not estimate: a plant's F/T reading reaches the
controller unchanged through every velocity filter, and a pipeline's momentum observer
replaces it with its own estimate (and says so in ``provides``)."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.capability import Capability
from roboctl.estimators import (
    Estimator,
    EstimatorPipeline,
    FilteredDifferenceEstimator,
    FiniteDifferenceEstimator,
    KalmanVelocityEstimator,
    MomentumObserver,
)
from roboctl.models import load_robot, robot_description
from roboctl.plants import ForceTorqueSensor, MujocoPlant
from roboctl.runtime import simulate
from roboctl.trajectories import Setpoint
from roboctl.types import Reference, RobotState, SensorReading, TorqueCommand

PERIOD = 1e-3  # [s]
VELOCITY_FILTERS = {
    "finite_difference": lambda: FiniteDifferenceEstimator(PERIOD),
    "butterworth": lambda: FilteredDifferenceEstimator(PERIOD),
    "kalman": lambda: KalmanVelocityEstimator(PERIOD),
    "pipeline_without_observer": lambda: EstimatorPipeline(),
    "pipeline_filter_without_observer": lambda: EstimatorPipeline(KalmanVelocityEstimator(PERIOD)),
}


def readings(rng: np.random.Generator, n: int = 7, ticks: int = 6) -> list[SensorReading]:
    """A moving arm with a different, arbitrary F/T reading every tick."""
    q0 = rng.uniform(-1.0, 1.0, n)
    return [
        SensorReading(t=k * PERIOD, q=q0 + 1e-3 * k, v=np.full(n, 1.0),
                      tau_applied=rng.normal(size=n), wrench=rng.normal(scale=10.0, size=6))
        for k in range(ticks)
    ]  # fmt: skip


def states(estimator: Estimator, stream: list[SensorReading]) -> list[RobotState]:
    return [estimator.reset(stream[0])] + [estimator.update(r) for r in stream[1:]]


@pytest.mark.parametrize("make", VELOCITY_FILTERS.values(), ids=VELOCITY_FILTERS.keys())
def test_velocity_estimators_pass_the_wrench_through_bit_for_bit(make, rng):
    estimator = make()
    assert isinstance(estimator, Estimator)
    assert estimator.provides == Capability.NONE  # they estimate no wrench themselves
    stream = readings(rng)
    for reading, state in zip(stream, states(estimator, stream), strict=True):
        assert state.wrench is not None
        assert state.wrench.tobytes() == reading.wrench.tobytes()
    # Without a sensor there is nothing to pass: None stays None.
    bare = [SensorReading(r.t, r.q, r.v, r.tau_applied) for r in stream]
    assert all(state.wrench is None for state in states(make(), bare))


def test_a_pipeline_observer_replaces_the_sensor_wrench_with_its_estimate(rng):
    model = load_robot("panda")
    make_observer = lambda: MomentumObserver(model, 50.0, PERIOD)  # noqa: E731
    pipeline = EstimatorPipeline(KalmanVelocityEstimator(PERIOD), make_observer())
    assert pipeline.provides == Capability.FT_SENSOR
    assert EstimatorPipeline(observer=make_observer()).provides == Capability.FT_SENSOR
    stream = readings(rng)
    # The same observer run by hand on the pipeline's own velocity estimates.
    twin, velocity = make_observer(), KalmanVelocityEstimator(PERIOD)
    for k, (reading, state) in enumerate(zip(stream, states(pipeline, stream), strict=True)):
        own = velocity.reset(reading) if k == 0 else velocity.update(reading)
        if k == 0:
            twin.reset(own)
        else:
            twin.update(own, reading.tau_applied)
        assert state.wrench is not None
        assert state.wrench.tobytes() == twin.wrench().tobytes()
        assert not np.array_equal(state.wrench, reading.wrench)


class WrenchRecorder:
    """Holds gravity and records the wrench it is handed; needs an F/T sensor."""

    requires = Capability.MODEL | Capability.JOINT_REFERENCE | Capability.FT_SENSOR

    def __init__(self, model) -> None:
        self.model = model
        self.seen: list[np.ndarray | None] = []

    @property
    def dof(self) -> int:
        return self.model.dof

    def reset(self, state: RobotState) -> None:
        self.seen = []

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        self.seen.append(state.wrench)
        return TorqueCommand(self.model.gravity(state.q))


def test_a_wrench_law_runs_behind_a_velocity_filter_on_a_sensing_plant():
    # The failure this fixes: with an estimator configured, the loop counted the plant's F/T
    # sensor as provided, but the estimator dropped the reading and the law got None.
    description = robot_description("panda")
    model = description.build_model()
    plant = MujocoPlant(description, force_sensor=ForceTorqueSensor(force_noise_std=0.1))
    law = WrenchRecorder(model)
    log = simulate(plant, law, Setpoint(model.home), duration=0.02, control_period=PERIOD,
                   estimator=KalmanVelocityEstimator(PERIOD))  # fmt: skip
    assert len(law.seen) == log.t.size
    assert all(w is not None for w in law.seen)
    np.testing.assert_array_equal(np.array(law.seen), log.wrench_measured)
