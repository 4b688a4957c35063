"""The engine's recorder: the log holds, bit for bit, what each part handed out at each tick,
however the run is cut into chunks, and the timing recorder keeps executions in order.

The recorder keeps references to the arrays of readings, states, references and commands
(never written to after they are handed out) and lays them out in blocks; these tests pin the
values down against a loop that keeps its own copies, on a run long enough to span several
blocks and with noisy sensors and an estimator, so that no series is a copy of another.
"""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.controllers import PDGains, PDGravityController
from roboctl.estimators.kalman import KalmanVelocityEstimator
from roboctl.models import load_robot
from roboctl.plants import JointSensors, RigidBodyPlant
from roboctl.runtime import control_loop
from roboctl.runtime.executor import _CHUNK, _Ramp, _Recorder
from roboctl.runtime.timing import TimingRecorder
from roboctl.trajectories import QuinticTrajectory
from roboctl.types import JointReference, RobotState, SensorReading, TorqueCommand

RATE_HZ = 1000.0
#: Enough ticks for three blocks and a partial one.
TICKS = 3 * _CHUNK + 17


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


@pytest.mark.parametrize(
    "pieces", [[TICKS], [1, _CHUNK - 1, 1, _CHUNK + 5, TICKS - 2 * _CHUNK - 6]]
)
def test_a_run_advanced_in_pieces_logs_what_one_run_logs(pieces):
    # A Gymnasium environment advances the engine a few ticks at a time; where the pieces
    # end must not show in the log, block boundaries included.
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
    run.advance(_CHUNK + 3)
    log = run.finish().log
    assert log.q.shape == (_CHUNK + 3, model.dof)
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


@pytest.mark.parametrize("defer_blocks", [False, True], ids=["in record", "after the tick"])
def test_blocks_made_in_the_record_or_after_the_tick_give_the_same_log(defer_blocks):
    # A real-time loop makes the blocks after each tick (defer_blocks); simulated time makes
    # them in record. Fresh arrays every row, as the parts hand them out.
    rng = np.random.default_rng(11)
    dof, rows = 3, 5 * _CHUNK + 9
    recorder = _Recorder(dof, rows, False, None, None, defer_blocks=defer_blocks)
    expected = {"q_measured": [], "q_ref": [], "tau": [], "tau_applied": []}
    for k in range(rows):
        q, v = rng.normal(size=dof), rng.normal(size=dof)
        reference = JointReference(k * 1e-3, *rng.normal(size=(3, dof)))
        tau, applied = rng.normal(size=dof), rng.normal(size=dof)
        reading = SensorReading(k * 1e-3, q, v, applied)
        recorder.record(k * 1e-3, reading, RobotState(k * 1e-3, q, v), reference,
                        TorqueCommand(tau))  # fmt: skip
        recorder.applied(applied)
        if defer_blocks:
            recorder.make_block()
        for name, value in (("q_measured", q), ("q_ref", reference.q), ("tau", tau),
                            ("tau_applied", applied)):  # fmt: skip
            expected[name].append(value.copy())
    log = recorder.finish({}, np.zeros(rows), {})
    for name, values in expected.items():
        np.testing.assert_array_equal(getattr(log, name), np.array(values), err_msg=name)
    assert np.isnan(log.q).all()  # no true state: NaN
