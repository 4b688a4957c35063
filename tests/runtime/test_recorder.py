"""The engine's recorder: the log holds, bit for bit, what each part handed out at each tick,
however the run is cut into pieces, and the timing recorder keeps executions in order.

The recorder copies each tick's row into a table in one compiled call, and a row's applied
torque comes with the next row; these tests pin the values down against a loop that keeps its
own copies, with noisy sensors and an estimator (so that no series is a copy of another) and
with ideal sensors (where the true state is the readings, stored once).
"""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.controllers import PDGains, PDGravityController
from roboctl.errors import DimensionMismatch
from roboctl.estimators.kalman import KalmanVelocityEstimator
from roboctl.models import load_robot
from roboctl.plants import JointSensors, RigidBodyPlant
from roboctl.runtime import control_loop
from roboctl.runtime.executor import _Ramp
from roboctl.runtime.log_recorder import LogRecorder
from roboctl.runtime.timing import TimingRecorder
from roboctl.trajectories import QuinticTrajectory
from roboctl.types import JointReference, RobotState, SensorReading, TorqueCommand

RATE_HZ = 1000.0
TICKS = 209


def setup():
    model = load_robot("planar2")
    sensors = JointSensors(encoder_resolution=1e-4, velocity_noise_std=2e-3, seed=5)
    plant = RigidBodyPlant(model, sensors=sensors)
    controller = PDGravityController(
        model, PDGains.critically_damped(model, natural_frequency=15.0)
    )
    trajectory = QuinticTrajectory(model.home, model.home + 0.3, 0.5)
    return model, plant, controller, trajectory


def copied_loop(plant, controller, trajectory, estimator, q0) -> dict[str, np.ndarray]:
    """The engine's tick written out, copying every value as it is produced."""
    rows: dict[str, list[np.ndarray]] = {}

    def keep(name: str, value) -> None:
        rows.setdefault(name, []).append(np.array(value, dtype=float, copy=True))

    reading = plant.reset(q0)
    state = estimator.reset(reading)
    controller.reset(state)
    for k in range(TICKS):
        t = k / RATE_HZ  # the engine's tick time, to the bit
        if k > 0:
            state = estimator.update(reading)
        reference = trajectory.sample(t)
        tau = controller.compute(state, reference).tau
        truth = plant.ground_truth()
        for name, value in (
            ("t", t), ("q", truth.q), ("v", truth.v), ("q_measured", reading.q),
            ("v_measured", reading.v), ("q_estimated", state.q), ("v_estimated", state.v),
            ("q_ref", reference.q), ("v_ref", reference.v), ("a_ref", reference.a),
            ("tau", tau),
        ):  # fmt: skip
            keep(name, value)
        reading = plant.step(tau)
        keep("tau_applied", reading.tau_applied)
    return {name: np.array(values) for name, values in rows.items()}


def test_the_log_holds_what_every_part_handed_out_at_every_tick():
    model, plant, controller, trajectory = setup()
    engine = control_loop(plant, controller, trajectory, estimator=KalmanVelocityEstimator(1e-3))
    log = engine.run(TICKS / RATE_HZ, q0=model.home).log
    expected = copied_loop(plant, controller, trajectory, KalmanVelocityEstimator(1e-3), model.home)
    for name, values in expected.items():
        np.testing.assert_array_equal(getattr(log, name), values, err_msg=name)
    # Noisy sensors and an estimator: the measured, estimated and true series all differ.
    assert not np.array_equal(log.q_measured, log.q)
    assert not np.array_equal(log.v_estimated, log.v_measured)


@pytest.mark.parametrize("pieces", [[TICKS], [1, 63, 1, 69, TICKS - 134]])
def test_a_run_advanced_in_pieces_logs_what_one_run_logs(pieces):
    # A Gymnasium environment advances the engine a few ticks at a time; where the pieces
    # end (each closes its last row) must not show in the log.
    model, plant, controller, trajectory = setup()
    engine = control_loop(plant, controller, trajectory)
    whole = engine.run(TICKS / RATE_HZ, q0=model.home).log
    run = engine.start(model.home, max_ticks=TICKS, record_log=True)
    for ticks in pieces:
        run.advance(ticks)
    log = run.finish().log
    for name in ("t", "q", "v", "q_measured", "v_measured", "q_estimated", "q_ref", "tau",
                 "tau_applied", "wrench", "wrench_measured", "task_position_ref"):  # fmt: skip
        np.testing.assert_array_equal(getattr(log, name), getattr(whole, name), err_msg=name)


def test_a_log_finished_mid_run_has_the_ticks_run_so_far():
    model, plant, controller, trajectory = setup()
    run = control_loop(plant, controller, trajectory).start(
        model.home, max_ticks=TICKS, record_log=True
    )
    run.advance(67)
    log = run.finish().log
    assert log.q.shape == (67, model.dof)
    assert np.isfinite(log.tau_applied).all()


def test_the_ramp_table_is_the_numpy_ramp_to_the_bit():
    # The compiled table must be a + s (b − a) with s = j / ticks, evaluated as NumPy does.
    rng = np.random.default_rng(3)

    def reference(t: float) -> JointReference:
        return JointReference(t, rng.normal(size=7), rng.normal(size=7), rng.normal(size=7))

    a, b, ticks = reference(0.1234), reference(0.1254), 20
    ramp = _Ramp(a, b, ticks)
    for j in range(1, ticks):
        s = j / ticks
        out = ramp.at(s)
        assert out.t == a.t + s * (b.t - a.t)
        for name in ("q", "v", "a"):
            start, end = getattr(a, name), getattr(b, name)
            np.testing.assert_array_equal(getattr(out, name), start + s * (end - start))


def test_the_timing_recorder_keeps_single_and_bulk_records_in_order():
    recorder = TimingRecorder("servo", 1000.0, 4)
    recorder.record(0, 5, 10)
    recorder.extend(np.array([10, 20]), np.array([12, 29]), np.array([20, 28]))
    recorder.record(30, 31, 40)
    np.testing.assert_array_equal(recorder.start_ns, [0, 10, 20, 30])
    np.testing.assert_array_equal(recorder.compute_ns, [5, 2, 9, 1])
    summary = recorder.summary(scheduled=5, real_time=False)
    assert (summary.ticks, summary.deadline_misses, summary.overruns) == (4, 1, 1)


def test_rows_written_directly_give_the_log_of_what_was_handed_over():
    # Fresh arrays every row, as the parts hand them out; each row's applied torque comes
    # with the next reading, and the last with close().
    rng = np.random.default_rng(11)
    dof, rows = 3, 77
    recorder = LogRecorder(dof, rows, False, None, None)
    expected = {"q_measured": [], "q_ref": [], "tau": [], "tau_applied": []}
    applied = np.zeros(dof)
    for k in range(rows):
        q, v = rng.normal(size=dof), rng.normal(size=dof)
        reference = JointReference(k * 1e-3, *rng.normal(size=(3, dof)))
        tau = rng.normal(size=dof)
        reading = SensorReading(k * 1e-3, q, v, applied)
        recorder.record(k * 1e-3, reading, RobotState(k * 1e-3, q, v), reference,
                        TorqueCommand(tau))  # fmt: skip
        applied = rng.normal(size=dof)  # what the step of this row applied
        for name, value in (("q_measured", q), ("q_ref", reference.q), ("tau", tau),
                            ("tau_applied", applied)):  # fmt: skip
            expected[name].append(value.copy())
    recorder.close(applied)
    log = recorder.finish({}, np.zeros(rows), {})
    for name, values in expected.items():
        np.testing.assert_array_equal(getattr(log, name), np.array(values), err_msg=name)
    assert np.isnan(log.q).all()  # no true state: NaN


def test_a_row_whose_step_never_ended_is_left_out():
    # The step raised: the row was recorded but never closed, so the log stops before it.
    recorder = LogRecorder(2, 5, False, None, None)
    zero = np.zeros(2)
    reference = JointReference(0.0, zero, zero, zero)
    for k in range(3):
        reading = SensorReading(k * 1e-3, zero, zero, zero)
        state = RobotState(k * 1e-3, zero, zero)
        recorder.record(k * 1e-3, reading, state, reference, TorqueCommand(zero))
    assert recorder.row == 2
    assert recorder.finish({}, np.zeros(5), {}).tau.shape == (2, 2)


def test_ideal_sensors_log_the_readings_as_the_true_state_without_asking_the_plant():
    model, _, controller, trajectory = setup()
    plant = RigidBodyPlant(model)  # ideal sensors
    asked = []
    truth = plant.ground_truth
    plant.ground_truth = lambda: asked.append(1) or truth()  # type: ignore[method-assign]
    log = control_loop(plant, controller, trajectory).run(0.05, q0=model.home).log
    assert not asked
    np.testing.assert_array_equal(log.q, log.q_measured)
    np.testing.assert_array_equal(log.v, log.v_estimated)
    assert not np.shares_memory(log.q, log.q_measured)  # each series its own array


def test_a_reference_of_the_wrong_size_is_refused_before_it_is_written():
    recorder = LogRecorder(3, 4, False, None, None)
    zero = np.zeros(3)
    short = JointReference(0.0, np.zeros(2), np.zeros(2), np.zeros(2))
    reading, state = SensorReading(0.0, zero, zero, zero), RobotState(0.0, zero, zero)
    expected = r"q_ref \(tick 0\) has shape \(2,\), expected \(3,\)"
    with pytest.raises(DimensionMismatch, match=expected):
        recorder.record(0.0, reading, state, short, TorqueCommand(zero))
    assert recorder.row == 0


def test_a_wrapper_that_forwards_attributes_does_not_pass_on_exact_readings():
    # A fault-injecting wrapper forwards what it lacks to the plant it wraps, but changes the
    # readings: the log must ask it for the truth rather than take the readings for it.
    model, _, controller, trajectory = setup()

    class Offset:
        def __init__(self, plant):
            self.plant = plant

        def __getattr__(self, name):
            return getattr(self.plant, name)

        def reset(self, q, v=None):
            return self._shifted(self.plant.reset(q, v))

        def step(self, tau, substeps=1):
            return self._shifted(self.plant.step(tau, substeps))

        def _shifted(self, reading):
            return reading._replace(q=reading.q + 1e-3)

    plant = Offset(RigidBodyPlant(model))
    log = control_loop(plant, controller, trajectory).run(0.05, q0=model.home).log
    np.testing.assert_allclose(log.q_measured - log.q, 1e-3, rtol=1e-9)
