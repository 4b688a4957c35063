"""The batch sweep backend against the process pool: same points, same records.

Equality is exact (``==`` on the deterministic metrics), not approximate: every batched part
(plant, sensors, Kalman filter, law, safety limiter, recorder) does its single counterpart's
floating-point operations in the same order on the same numbers — elementwise NumPy over rows
is the scalar arithmetic per element, and the products whose summation order a stacked
evaluation would change (the Kalman prediction, the H∞ update, each world's RNEA) stay per
world — and the metrics are the same function of equal logs. A 1-ulp slip anywhere would also
show: encoder quantisation turns it into a whole quantum now and then over 40 runs × 1000 ticks.
The wall-clock metrics (compute time, real-time factor) are left out, as between any two runs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from roboctl.batch.estimators import BatchedKalmanVelocity
from roboctl.batch.laws import BatchJointReference, ModelDynamics, batched_law
from roboctl.batch.plant import BatchedMujocoPlant, WorldPerturbation
from roboctl.controllers.joint.hinf import HInfinityController, HInfinityDesign
from roboctl.controllers.joint.sliding_mode import (
    SlidingModeController,
    SlidingModeGains,
    SwitchingFunction,
)
from roboctl.estimators.kalman import KalmanVelocityEstimator
from roboctl.experiments.sweep import Sweep, load_sweep
from roboctl.experiments.sweep_backends import SweepBackend, execute_point
from roboctl.experiments.sweep_batch import execute_batched, group_points
from roboctl.experiments.sweep_record import RunRecord
from roboctl.experiments.sweep_runner import SweepResult, run_sweep
from roboctl.models.builtin import load_robot, robot_description
from roboctl.models.robot_model import RobotModel
from roboctl.plants.mujoco_plant import MujocoPlant
from roboctl.plants.sensors import JointSensors
from roboctl.types import JointReference, RobotState, SensorReading

# 5 laws × 2 encoder-noise levels × 2 draws of (mass scale, payload) × 2 seeds = 40 Panda runs
# of 1 s (the shortest the default ±0.25 rad quintic allows) behind the safety layer, with the
# Kalman velocity estimator and a 2^16-count encoder (the robustness sweep's settings). Noise
# makes the seeds matter; quantisation alone (the zero-noise half) takes the batch's vectorised
# rounding path, noise the per-world draws. 'pid' has no batched form: its 8 runs fall back.
SWEEP = """\
seeds = 2

[scenario]
robot = "panda"
duration = 1.0

[scenario.sensors]
encoder_counts = 65536

[scenario.estimator]
velocity = "kalman"

[grid]
"controller.name" = ["pd_gravity", "computed_torque", "sliding_mode", "hinf", "pid"]
"sensors.encoder_noise_rad" = [0.0, 2e-5]

[random]
draws = 2
generator_seed = 5
"plant.mass_scale" = { uniform = [0.8, 1.2] }
"plant.payload_kg" = { uniform = [0.0, 3.0] }
"""
RUNS, PID_RUNS = 40, 8

# One batch of six worlds: a step at kp = 60 N·m/rad. Without delay the arm settles; with 6 or
# 12 ticks of actuation delay the loop rings and the wrist reaches its velocity limit, so the
# safety layer trips in those worlds (only): they fall back, the others stay batched.
SAFETY_SWEEP = """\
[scenario]
robot = "panda"
duration = 0.6
reference = { trajectory = "step" }

[grid]
"controller.gains.kp" = [60.0]
"plant.actuation_delay_ticks" = [0, 6, 12]
"plant.mass_scale" = [0.5, 1.0]
"""


def by_id(records: tuple[RunRecord, ...] | list[RunRecord]) -> dict[str, tuple[object, ...]]:
    return {r.run_id: (r.overrides, r.error, r.deterministic_metrics()) for r in records}


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Sweep:
    path = tmp_path_factory.mktemp("sweep") / "sweep.toml"
    path.write_text(SWEEP)
    return load_sweep(path)


@pytest.fixture(scope="module")
def on_pool(sweep: Sweep, tmp_path_factory: pytest.TempPathFactory) -> SweepResult:
    out = tmp_path_factory.mktemp("pool")
    return run_sweep(sweep, backend=SweepBackend.LOCAL, workers=2, out_dir=out, progress=False)


@pytest.fixture(scope="module")
def on_batch(sweep: Sweep, tmp_path_factory: pytest.TempPathFactory) -> SweepResult:
    out = tmp_path_factory.mktemp("batch")
    return run_sweep(sweep, backend=SweepBackend.BATCH, out_dir=out, progress=False)


def test_batch_records_equal_process_pool_records(on_pool, on_batch):
    assert on_batch.ran == on_pool.ran == RUNS
    assert not any(r.failed for r in on_pool.records)
    assert by_id(on_batch.records) == by_id(on_pool.records)
    # Same summary too (it is a function of the metrics, wall-clock ones aside).
    wall_clock = ("compute_", "realtime_factor")
    assert [r for r in on_batch.summary.rows if not r.metric.startswith(wall_clock)] == [
        r for r in on_pool.summary.rows if not r.metric.startswith(wall_clock)
    ]


def test_only_the_law_without_a_batched_form_falls_back(sweep, on_batch):
    law = {p.run_id: p.controller for p in sweep.points}
    fell_back = {r.run_id: r.fallback for r in on_batch.records if r.fallback is not None}
    assert {law[i] for i in fell_back} == {"pid"}
    assert set(fell_back.values()) == {"the law 'pid' has no batched form"}
    assert on_batch.fell_back == PID_RUNS
    # The reason is in the results file too, where the pool's records hold none.
    lines = on_batch.results_path.read_text().splitlines()
    assert sum(RunRecord.from_json(line).fallback is not None for line in lines) == PID_RUNS


def test_worlds_where_the_safety_layer_acts_fall_back_and_match(tmp_path: Path):
    path = tmp_path / "safety.toml"
    path.write_text(SAFETY_SWEEP)
    points = load_sweep(path).points
    assert len(group_points(points)) == 1  # delay and mass scale vary within one batch
    batched = list(execute_batched(points))
    single = [execute_point(p) for p in points]  # what each pool worker runs
    assert by_id(batched) == by_id(single)
    delays = {r.run_id: r.overrides["plant.actuation_delay_ticks"] for r in batched}
    fell_back = {delays[r.run_id] for r in batched if r.fallback is not None}
    kept = {delays[r.run_id] for r in batched if r.fallback is None}
    assert fell_back == {6, 12}
    assert kept == {0}
    assert {r.fallback for r in batched} == {None, "the safety layer acts beyond its limiter"}


def test_points_differing_only_in_per_world_fields_share_a_batch(sweep):
    groups = group_points(sweep.points)
    # One batch per law and noise level; draws and seeds (mass scale, payload, seed) share it.
    assert sorted(len(g) for g in groups) == [4] * (RUNS // 4)
    for group in groups:
        assert len({(p.controller, p.scenario.sensors) for p in group}) == 1


@pytest.mark.parametrize(
    ("workers", "address", "message"),
    [
        (2, None, "workers=2 means nothing to the batch backend"),
        (None, "auto", "address 'auto' needs the ray backend, not batch"),
    ],
)
def test_bad_batch_request_is_a_one_line_error_before_anything_is_written(
    sweep, tmp_path, workers, address, message
):
    out = tmp_path / "out"
    with pytest.raises(ValueError, match=message) as error:
        run_sweep(
            sweep,
            backend=SweepBackend.BATCH,
            workers=workers,
            address=address,
            out_dir=out,
            progress=False,
        )
    assert "\n" not in str(error.value)
    assert not out.exists()


# ------------------------------------------------- the batched parts, row by row, exactly


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return load_robot("panda")


def _states(model: RobotModel, rng: np.random.Generator, worlds: int):
    n = model.dof
    q = model.home + rng.uniform(-0.4, 0.4, (worlds, n))
    v = rng.uniform(-1.0, 1.0, (worlds, n))
    ref = JointReference(
        t=0.0,
        q=model.home + rng.uniform(-0.4, 0.4, n),
        v=rng.uniform(-1, 1, n),
        a=rng.uniform(-3, 3, n),
    )
    return q, v, ref


@pytest.mark.parametrize("switching", list(SwitchingFunction))
def test_batched_sliding_mode_is_the_single_law_bit_for_bit(panda, switching):
    single = SlidingModeController(panda, SlidingModeGains.defaults(panda), switching=switching)
    law = batched_law(single, ModelDynamics(panda, 5))
    assert law is not None
    rng = np.random.default_rng(1)
    q, v, ref = _states(panda, rng, 5)
    tau = law.compute(q, v, BatchJointReference(ref.q, ref.v, ref.a))
    expected = [single.compute(RobotState(0.0, q[i], v[i]), ref).tau for i in range(5)]
    np.testing.assert_array_equal(tau, expected)


def test_batched_hinf_keeps_each_worlds_states_bit_for_bit(panda):
    design = HInfinityDesign.defaults(panda)
    singles = [HInfinityController(panda, design, control_period=1e-3) for _ in range(4)]
    law = batched_law(singles[0], ModelDynamics(panda, 4))
    assert law is not None
    rng = np.random.default_rng(2)
    q, v, _ = _states(panda, rng, 4)
    for single, qi, vi in zip(singles, q, v, strict=True):
        single.reset(RobotState(0.0, qi, vi))
    law.reset()
    for _ in range(5):  # the H∞ states carry over ticks: several ticks test them
        q, v, ref = _states(panda, rng, 4)
        tau = law.compute(q, v, BatchJointReference(ref.q, ref.v, ref.a))
        expected = [s.compute(RobotState(0.0, q[i], v[i]), ref).tau for i, s in enumerate(singles)]
        np.testing.assert_array_equal(tau, expected)


def test_batched_kalman_is_the_single_filter_bit_for_bit():
    worlds, n = 3, 7
    singles = [KalmanVelocityEstimator(1e-3, measurement_noise_std=3e-5) for _ in range(worlds)]
    batch = BatchedKalmanVelocity(singles[0], worlds, n)
    rng = np.random.default_rng(3)
    q = rng.uniform(-1, 1, (worlds, n))
    zero = np.zeros(n)
    batch.reset(q)
    for s, qi in zip(singles, q, strict=True):
        s.reset(SensorReading(0.0, qi, zero, zero))
    for k in range(1, 30):
        q = q + rng.uniform(-1e-3, 1e-3, (worlds, n))
        v = batch.update(q)
        expected = [
            s.update(SensorReading(k * 1e-3, qi, zero, zero)).v
            for s, qi in zip(singles, q, strict=True)
        ]
        np.testing.assert_array_equal(v, expected)


def test_quantising_worlds_read_as_their_single_plants_bit_for_bit():
    """The batch rounds quantise-only worlds together and draws noisy worlds one by one; a
    mixed batch, a partial reset included, reads exactly what separate plants read."""
    description = robot_description("panda")
    assert description.home is not None
    quantum = 2 * np.pi / 65536
    sensors = [
        JointSensors(encoder_resolution=quantum),
        JointSensors(encoder_resolution=quantum, position_noise_std=2e-5, seed=3),
        JointSensors(),
        JointSensors(encoder_resolution=2 * quantum, velocity_noise_std=1e-3, seed=4),
        JointSensors(encoder_resolution=4 * quantum),
    ]
    worlds = [WorldPerturbation(mass_scale=1.0 + 0.1 * i, sensors=s) for i, s in enumerate(sensors)]
    batch = BatchedMujocoPlant(description, worlds, nthread=0)
    singles = [MujocoPlant(description, sensors=w.sensors, mass_scale=w.mass_scale) for w in worlds]
    q0 = description.home + 0.01
    reading = batch.reset(q0)
    expected = [p.reset(q0) for p in singles]
    for tick in range(40):
        if tick == 20:  # a partial reset re-reads (and re-seeds) only its own worlds
            again = np.array([0, 1])
            reading = batch.reset(q0 - 0.02, worlds=again)
            for i in again.tolist():
                expected[i] = singles[i].reset(q0 - 0.02)
        np.testing.assert_array_equal(reading.q, [r.q for r in expected])
        np.testing.assert_array_equal(reading.v, [r.v for r in expected])
        tau = 5.0 * (description.home - reading.q)
        reading = batch.step(tau)
        expected = [p.step(tau[i]) for i, p in enumerate(singles)]
    batch.close()
