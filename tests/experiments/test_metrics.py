"""compute_metrics against hand-computed values on tiny synthetic logs, and on real runs.

The synthetic logs use round numbers so every expected value below is worked out by hand in a
comment; tolerances are float64 round-off (1e-12 relative) unless a comment says otherwise.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import fields

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import trapezoid

from roboctl.errors import DimensionMismatch
from roboctl.experiments.joint_motion import JointMotionRun, PlantKind
from roboctl.experiments.metrics import (
    Metrics,
    compute_metrics,
    summarize,
    task_summary,
    tool_tracking,
)
from roboctl.experiments.task_motion import TaskKind, TaskMotionRun
from roboctl.models import load_robot

from .synthetic import synthetic_log

EXACT = {"rel": 1e-12, "abs": 1e-12}


# --- joint error ------------------------------------------------------------------------------


def test_joint_error_rms_max_and_itae_by_hand():
    # e = q_ref − q per tick: (0,0), (3,4), (0,0), (0,0) at t = 0, 1, 2, 3 s.
    t = [0.0, 1.0, 2.0, 3.0]
    q = -np.array([[0, 0], [3, 4], [0, 0], [0, 0]], dtype=float)
    m = compute_metrics(synthetic_log(t, q))
    # RMS over the 8 entries: sqrt((9 + 16) / 8).
    assert m.rms_joint_error_rad == pytest.approx(math.sqrt(25 / 8), **EXACT)
    assert m.max_joint_error_rad == 4.0
    # t·‖e‖ = 0, 5, 0, 0; trapezoid with Δt = 1: (0 + 5)/2 + (5 + 0)/2 + 0 = 5 rad·s².
    assert m.itae_joint_error_rad_s2 == pytest.approx(5.0, **EXACT)
    # The reference never moves and the arm starts on it: no step, so no settling metrics.
    assert m.settling_time_s is None
    assert m.overshoot_percent is None


def test_itae_weights_by_time_since_the_first_tick():
    # The same error sequence shifted to start at t = 10 s has the same ITAE.
    q = -np.array([[0, 0], [3, 4], [0, 0], [0, 0]], dtype=float)
    shifted = compute_metrics(synthetic_log([10.0, 11.0, 12.0, 13.0], q))
    assert shifted.itae_joint_error_rad_s2 == pytest.approx(5.0, **EXACT)


# --- settling time and overshoot --------------------------------------------------------------

# A ramp 0 → 1 rad reaching the hold at t = 2 s; the response overshoots to 1.3 and rings.
RAMP_T = np.arange(11.0)
RAMP_REF = np.array([0.0, 0.5, 1.0, 1, 1, 1, 1, 1, 1, 1, 1])
RAMP_Q = np.array([0.0, 0.2, 0.8, 1.3, 0.9, 1.025, 0.99, 1.01, 1.0, 1.0, 1.0])


@pytest.mark.parametrize("scale", [1.0, -2.0], ids=["up", "down-and-larger"])
def test_settling_time_and_overshoot_by_hand(scale):
    # Hold from t = 2 s; step 1 rad (from q = 0 at the first tick); band ±0.02 rad. While the
    # reference holds, |q − 1| = 0.2, 0.3, 0.1, 0.025, 0.01, ... : last outside at t = 5 s, so
    # settled from t = 6 s: 6 − 2 = 4 s. Peak 1.3: overshoot 30 %. A mirrored, doubled step
    # scales the band with it and gives the same numbers.
    log = synthetic_log(RAMP_T, scale * RAMP_Q, q_ref=scale * RAMP_REF)
    m = compute_metrics(log)
    assert m.settling_time_s == pytest.approx(4.0, **EXACT)
    assert m.overshoot_percent == pytest.approx(30.0, **EXACT)


def test_a_negligible_joint_move_does_not_decide_settling():
    # A second joint moves 1e-4 rad (< 1 % of the 1 rad step) and never enters its own 2 %
    # band: it is left out, so settling stays 4 s.
    q = np.column_stack([RAMP_Q, np.full(11, 5e-5)])
    q[0, 1] = 0.0
    ref = np.column_stack([RAMP_REF, np.full(11, 1e-4)])
    m = compute_metrics(synthetic_log(RAMP_T, q, q_ref=ref))
    assert m.settling_time_s == pytest.approx(4.0, **EXACT)


def test_true_step_settles_from_the_first_tick():
    # Reference 1 rad throughout, arm starting at 0: the step is at t = 0.
    # |q − 1| = 1, 0.5, 0.1, 0.01, 0.01: last outside ±0.02 at t = 2, settled at t = 3 s.
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    m = compute_metrics(synthetic_log(t, [0.0, 0.5, 0.9, 0.99, 1.01], q_ref=np.ones(5)))
    assert m.settling_time_s == pytest.approx(3.0, **EXACT)
    assert m.overshoot_percent == pytest.approx(1.0, rel=1e-9)  # 0.01 / 1, round-off in 1.01


def test_unsettled_run_reports_infinity_and_to_dict_leaves_it_out():
    q = RAMP_Q.copy()
    q[-1] = 1.05  # outside the band at the last tick
    m = compute_metrics(synthetic_log(RAMP_T, q, q_ref=RAMP_REF))
    assert m.settling_time_s == math.inf
    assert "settling_time_s" not in m.to_dict()
    assert "overshoot_percent" in m.to_dict()


def test_no_overshoot_is_zero_percent():
    q = np.minimum(RAMP_Q, 1.0)
    assert compute_metrics(synthetic_log(RAMP_T, q, q_ref=RAMP_REF)).overshoot_percent == 0.0


def test_references_that_never_hold_are_not_step_like():
    t = np.linspace(0, 1, 101)
    sine = 0.1 * np.sin(2 * np.pi * 3 * t)
    assert compute_metrics(synthetic_log(t, sine, q_ref=sine + 1e-3)).settling_time_s is None
    # A hold of 5 % of the run (below the 10 % required) is not a step either.
    ramp = np.minimum(t / 0.95, 1.0)
    short = compute_metrics(synthetic_log(t, ramp, q_ref=ramp))
    assert short.settling_time_s is None
    assert short.overshoot_percent is None


# --- Cartesian --------------------------------------------------------------------------------


def _rotation(axis, degrees):
    return pin.exp3(np.radians(degrees) * np.asarray(axis, dtype=float))


@pytest.fixture(scope="module")
def panda_model():
    return load_robot("panda")


def _task_log(model, offsets_m, rotations, t):
    """The arm at rest at home; the tool reference offset by ``offsets_m`` and rotated (world
    frame, left-multiplied) by ``rotations``."""
    steps = len(t)
    home = model.frame_pose(model.home)
    positions = home.translation + np.asarray(offsets_m, dtype=float)
    refs = np.array([(r @ home.rotation).ravel() for r in rotations])
    return synthetic_log(
        t,
        np.tile(model.home, (steps, 1)),
        q_ref=np.tile(model.home, (steps, 1)),
        task_position_ref=positions,
        task_rotation_ref=refs,
    )


def test_cartesian_errors_by_hand(panda_model):
    # Position errors 0, 5, 1 mm (a 3-4-5 triangle, then 1 mm up); rotation errors 0, 2, 4 deg
    # about world z, then world x; ticks at t = 0, 0.5, 1 s.
    log = _task_log(
        panda_model,
        [[0, 0, 0], [3e-3, 4e-3, 0], [0, 0, 1e-3]],
        [np.eye(3), _rotation([0, 0, 1], 2.0), _rotation([1, 0, 0], 4.0)],
        [0.0, 0.5, 1.0],
    )
    m = compute_metrics(log, panda_model)
    # Forward kinematics at home re-evaluated: agreement to round-off of the pose (1e-12 m).
    tol = {"rel": 1e-9, "abs": 1e-9}
    assert m.rms_position_error_mm == pytest.approx(math.sqrt(26 / 3), **tol)
    assert m.max_position_error_mm == pytest.approx(5.0, **tol)
    # t·e = 0, 2.5, 1; trapezoid with Δt = 0.5: 0.25·2.5 + 0.25·3.5 = 1.5 mm·s².
    assert m.itae_position_error_mm_s2 == pytest.approx(1.5, **tol)
    assert m.rms_orientation_error_deg == pytest.approx(math.sqrt(20 / 3), **tol)
    assert m.max_orientation_error_deg == pytest.approx(4.0, **tol)
    # t·θ = 0, 1, 4: 0.25·1 + 0.25·5 = 1.5 deg·s².
    assert m.itae_orientation_error_deg_s2 == pytest.approx(1.5, **tol)
    # A task run's joint reference is only a posture: joint tracking metrics do not apply.
    assert m.rms_joint_error_rad is None
    assert m.settling_time_s is None

    # With a table normal (z), the 1 mm normal error no longer counts: 0, 5, 0 mm.
    in_plane = compute_metrics(log, panda_model, surface_normal=np.array([0.0, 0.0, 3.0]))
    assert in_plane.rms_position_error_mm == pytest.approx(math.sqrt(25 / 3), **tol)
    assert in_plane.max_position_error_mm == pytest.approx(5.0, **tol)


def test_cartesian_metrics_need_a_model(panda_model):
    log = _task_log(panda_model, np.zeros((2, 3)), [np.eye(3)] * 2, [0.0, 1.0])
    m = compute_metrics(log)
    assert m.rms_position_error_mm is None
    assert m.position_limit_ticks is None
    assert "rms_position_error_mm" not in m.to_dict()


def test_orientation_angle_is_accurate_from_zero_to_pi(panda_model):
    # The angle comes from atan2(sin, cos), exact where arccos of the trace loses half the
    # digits (near 0) or breaks down (near π). Compared with Pinocchio's log3 (an independent
    # implementation) at random rotations, and with the exact angle near 0 and π.
    rng = np.random.default_rng(7)
    axes = rng.normal(size=(40, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    degrees = np.concatenate([rng.uniform(0, 180, 36), [1e-7, 1e-3, 179.999, 180.0]])
    log = _task_log(
        panda_model,
        np.zeros((40, 3)),
        [_rotation(a, d) for a, d in zip(axes, degrees, strict=True)],
        np.arange(40.0),
    )
    angles = tool_tracking(log, panda_model).orientation_error_rad
    np.testing.assert_allclose(angles, np.radians(degrees), rtol=1e-9, atol=1e-12)
    home = panda_model.frame_pose(panda_model.home).rotation
    for k in range(36):
        relative = log.task_rotation_ref[k].reshape(3, 3) @ home.T
        assert angles[k] == pytest.approx(np.linalg.norm(pin.log3(relative)), rel=1e-9)


# --- force ------------------------------------------------------------------------------------


def _press_log(normal_force, t, direction=(0.0, 0.0, 1.0)):
    wrench = np.zeros((len(t), 6))
    wrench[:, :3] = np.outer(normal_force, direction)
    return synthetic_log(t, np.zeros(len(t)), wrench=wrench)


def test_force_error_by_hand():
    # Contact (f > 0.5 N) from t = 0.5 s, so errors count from t = 1 s: f = 9, 10, 10 against
    # 10 N → errors −1, 0, 0: RMS sqrt(1/3), max 1; the impact peak 12 N is the max force.
    t = np.arange(7) * 0.25
    log = _press_log([0, 0, 12, 11, 9, 10, 10], t)
    m = compute_metrics(log, target_force=10.0, surface_normal=np.array([0.0, 0.0, 2.0]))
    assert m.rms_force_error_n == pytest.approx(math.sqrt(1 / 3), **EXACT)
    assert m.max_force_error_n == pytest.approx(1.0, **EXACT)
    assert m.max_normal_force_n == 12.0


def test_force_is_measured_along_the_given_normal():
    # The same press on a wall whose normal is world −x (force along −x on the tool).
    t = np.arange(7) * 0.25
    log = _press_log([0, 0, 12, 11, 9, 10, 10], t, direction=(-1.0, 0.0, 0.0))
    m = compute_metrics(log, target_force=10.0, surface_normal=np.array([-1.0, 0.0, 0.0]))
    assert m.rms_force_error_n == pytest.approx(math.sqrt(1 / 3), **EXACT)
    # Along +z (the wrong normal) there is no force at all.
    wrong = compute_metrics(log, target_force=10.0, surface_normal=np.array([0.0, 0.0, 1.0]))
    assert wrong.max_normal_force_n == 0.0


def test_no_contact_counts_the_whole_target_as_error():
    m = compute_metrics(
        _press_log(np.zeros(5), np.arange(5.0)),
        target_force=10.0,
        surface_normal=np.array([0.0, 0.0, 1.0]),
    )
    assert m.rms_force_error_n == 10.0
    assert m.max_force_error_n == 10.0


def test_force_metrics_only_with_a_target():
    m = compute_metrics(_press_log([0, 5, 5], np.arange(3.0)))
    assert m.rms_force_error_n is None
    assert m.max_normal_force_n is None


# --- torque, energy, limits, timing -----------------------------------------------------------


def test_torque_rate_chattering_and_energy_by_hand():
    t = [0.0, 0.5, 1.0]
    tau = [[0, 0], [1, -2], [3, -2]]  # commanded
    applied = [[1, 1], [1, 1], [2, 0]]
    v = [[1, 0], [2, 1], [0, 3]]
    m = compute_metrics(synthetic_log(t, np.zeros((3, 2)), tau=tau, tau_applied=applied, v=v))
    # Applied: RMS sqrt((1+1+1+1+4+0)/6), max 2.
    assert m.rms_torque_nm == pytest.approx(math.sqrt(8 / 6), **EXACT)
    assert m.max_abs_torque_nm == 2.0
    # Commanded Δτ = (1, −2), (2, 0) over Δt = 0.5: rates (2, −4), (4, 0): max 4,
    # RMS sqrt((4 + 16 + 16 + 0)/4) = 3; total variation (1+2+2+0) over 1 s = 5 N·m/s.
    assert m.max_torque_rate_nm_s == pytest.approx(4.0, **EXACT)
    assert m.rms_torque_rate_nm_s == pytest.approx(3.0, **EXACT)
    assert m.torque_variation_nm_s == pytest.approx(5.0, **EXACT)
    # |τ_appliedᵀ v| = 1, 3, 0: trapezoid 0.25·4 + 0.25·3 = 1.75 J.
    assert m.mechanical_energy_j == pytest.approx(1.75, **EXACT)


def test_energy_is_net_power_magnitude():
    # Joint 1 delivers 1 W while joint 2 absorbs 1 W: the net power |τᵀq̇| is zero.
    log = synthetic_log([0.0, 1.0], np.zeros((2, 2)), tau_applied=np.ones((2, 2)),
                        v=[[1, -1], [1, -1]])  # fmt: skip
    assert compute_metrics(log).mechanical_energy_j == 0.0


def test_a_single_tick_has_no_rates():
    m = compute_metrics(synthetic_log([0.0], [[0.0]]))
    assert m.max_torque_rate_nm_s is None
    assert m.torque_variation_nm_s is None
    assert m.itae_joint_error_rad_s2 == 0.0


def test_limit_violations_are_counted_per_tick(panda_model):
    limits = panda_model.limits
    steps = 6
    q = np.tile(panda_model.home, (steps, 1))
    v = np.zeros((steps, 7))
    tau = np.zeros((steps, 7))
    q[1, 0] = limits.position_max[0] + 1e-6
    q[1, 3] = limits.position_min[3] - 1e-6  # same tick, second joint: still one tick
    q[4, 5] = limits.position_min[5] - 1e-6
    v[2, 3] = -1.01 * limits.velocity_max[3]
    tau[3, 6] = 1.01 * limits.torque_max[6]
    tau[5, 0] = -1.01 * limits.torque_max[0]
    tau[0, 4] = limits.torque_max[4]  # at the limit is not beyond it
    log = synthetic_log(np.arange(steps) * 1e-3, q, q_ref=q, v=v, tau=tau)
    m = compute_metrics(log, panda_model)
    assert (m.position_limit_ticks, m.velocity_limit_ticks, m.torque_limit_ticks) == (2, 1, 2)


def test_compute_time_percentiles_by_hand():
    # 1, 2, ..., 100 µs: median 50.5; p99 at rank 0.99·99 = 98.01 → 99 + 0.01 = 99.01; max 100.
    log = synthetic_log(np.arange(100.0), np.zeros(100), compute_time=np.arange(1, 101) * 1e-6)
    m = compute_metrics(log)
    assert m.compute_time_p50_us == pytest.approx(50.5, rel=1e-9)
    assert m.compute_time_p99_us == pytest.approx(99.01, rel=1e-9)
    assert m.compute_time_max_us == pytest.approx(100.0, rel=1e-9)


# --- the result type and bad input ------------------------------------------------------------

UNIT_SUFFIX = re.compile(r"_(rad|rad_s2|s|percent|mm|mm_s2|deg|deg_s2|n|nm|nm_s|j|ticks|us)$")


def test_every_metric_names_its_unit():
    unnamed = [f.name for f in fields(Metrics) if not UNIT_SUFFIX.search(f.name)]
    assert not unnamed


def test_to_dict_is_flat_strict_json_of_floats():
    m = compute_metrics(synthetic_log(RAMP_T, RAMP_Q, q_ref=RAMP_REF))
    values = m.to_dict()
    assert all(type(v) is float for v in values.values())
    assert "rms_position_error_mm" not in values  # not applicable: no task
    assert json.loads(json.dumps(values, allow_nan=False)) == values
    assert values["settling_time_s"] == m.settling_time_s


def test_bad_arguments_raise_one_line_errors(panda_model):
    log = synthetic_log([0.0, 1.0], np.zeros((2, 2)))
    with pytest.raises(DimensionMismatch):
        compute_metrics(log, panda_model)  # 2 joints in the log, 7 in the model
    with pytest.raises(ValueError, match="surface_normal"):
        compute_metrics(log, target_force=10.0)
    with pytest.raises(ValueError, match="target_force"):
        compute_metrics(log, target_force=-1.0, surface_normal=np.array([0.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="non-zero"):
        compute_metrics(log, surface_normal=np.zeros(3))
    with pytest.raises(DimensionMismatch):
        compute_metrics(log, surface_normal=np.ones(2))
    with pytest.raises(ValueError, match="task-space run"):
        tool_tracking(log, load_robot("planar2"))
    no_wrench = synthetic_log([0.0], [[0.0]], wrench=np.full((1, 6), np.nan))
    with pytest.raises(ValueError, match="wrench") as error:
        compute_metrics(no_wrench, surface_normal=np.array([0.0, 0.0, 1.0]))
    assert "\n" not in str(error.value)


# --- real runs --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def joint_run():
    # The default quintic move, reference constant over the second half of the run.
    return JointMotionRun(duration=2.0).run()


def test_real_joint_run_agrees_with_summarize(joint_run, panda_model):
    # summarize() is the CLI's independent implementation of the shared headline numbers.
    m = compute_metrics(joint_run, panda_model)
    s = summarize(joint_run)
    assert m.rms_joint_error_rad == pytest.approx(s.rms_joint_error_rad, **EXACT)
    assert m.max_joint_error_rad == pytest.approx(s.max_joint_error_rad, **EXACT)
    assert m.max_abs_torque_nm == pytest.approx(s.max_abs_torque_nm, **EXACT)
    assert m.compute_time_p50_us == pytest.approx(s.compute_us_p50, **EXACT)
    assert m.compute_time_p99_us == pytest.approx(s.compute_us_p99, **EXACT)
    # The default move stays inside the limits it was planned within.
    assert (m.position_limit_ticks, m.velocity_limit_ticks, m.torque_limit_ticks) == (0, 0, 0)


def test_real_joint_run_settles_by_definition(joint_run):
    # Step-like (held over the second half). Check the definition on the data: after
    # t_hold + settling every moving joint is within 2 % of its step, and at the tick before
    # it, some joint was not (unless settled at once).
    m = compute_metrics(joint_run)
    assert m.settling_time_s is not None
    assert math.isfinite(m.settling_time_s)
    log = joint_run
    final = log.q_ref[-1]
    hold = int(np.flatnonzero((np.abs(log.q_ref - final) > 1e-8).any(axis=1))[-1]) + 1
    assert log.t[hold] == pytest.approx(1.0, abs=1.5e-3)  # the quintic ends at half time
    step = final - log.q[0]
    band = 0.02 * np.abs(step)
    settled = np.flatnonzero(log.t >= log.t[hold] + m.settling_time_s - 1e-12)
    assert (np.abs(log.q[settled] - final) <= band).all()
    if m.settling_time_s > 0:
        assert (np.abs(log.q[settled[0] - 1] - final) > band).any()
    # Overshoot by definition: peak excursion past the target while holding, over the step.
    beyond = (log.q[hold:] - final) * np.sign(step) / np.abs(step)
    assert m.overshoot_percent == pytest.approx(100 * max(0.0, beyond.max()), **EXACT)


def test_energy_bounds_the_change_of_mechanical_energy():
    # On the exact rigid-body plant (no friction), ∫ τᵀq̇ dt = ΔT + ΔV; the metric integrates
    # |τᵀq̇|, so it bounds |ΔT + ΔV|. 1 % slack for the trapezoid against the plant's RK4.
    run = JointMotionRun(duration=1.0, plant=PlantKind.RIGID_BODY, friction=False)
    log = run.run()
    model = load_robot("panda")
    m = compute_metrics(log, model)
    pm, data = model.pinocchio_model, model.pinocchio_model.createData()

    def energy(k):
        kinetic = pin.computeKineticEnergy(pm, data, log.q[k], log.v[k])
        return kinetic + pin.computePotentialEnergy(pm, data, log.q[k])

    change = abs(energy(-1) - energy(0))
    assert change > 0.1  # the move changes the arm's energy measurably: the bound means something
    assert m.mechanical_energy_j >= 0.99 * change


def test_real_task_run_cartesian_errors_match_an_independent_computation(panda_model):
    log, summary = TaskMotionRun(task=TaskKind.LINE, duration=1.0).run()
    m = compute_metrics(log, panda_model)
    # Independent: Pinocchio's frame pose and log3, tick by tick.
    distance, angle = [], []
    for k in range(log.steps):
        pose = panda_model.frame_pose(log.q[k])
        distance.append(np.linalg.norm(log.task_position_ref[k] - pose.translation) * 1e3)
        desired = log.task_rotation_ref[k].reshape(3, 3)
        angle.append(np.degrees(np.linalg.norm(pin.log3(desired @ pose.rotation.T))))
    distance, angle = np.array(distance), np.array(angle)
    assert m.rms_position_error_mm == pytest.approx(np.sqrt(np.mean(distance**2)), rel=1e-9)
    assert m.max_position_error_mm == pytest.approx(distance.max(), rel=1e-9)
    assert m.rms_orientation_error_deg == pytest.approx(np.sqrt(np.mean(angle**2)), rel=1e-6)
    assert m.itae_position_error_mm_s2 == pytest.approx(
        trapezoid(log.t * distance, log.t), rel=1e-9
    )
    # task_summary (the CLI's numbers) agrees.
    assert summary.rms_cartesian_error_mm == pytest.approx(m.rms_position_error_mm, **EXACT)
    assert summary == task_summary(log, panda_model)
