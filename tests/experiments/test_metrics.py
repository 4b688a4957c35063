"""summarize against hand-computed values on tiny synthetic logs, and on real runs.

The synthetic logs use round numbers so every expected value below is worked out by hand in a
comment; tolerances are float64 round-off (1e-12 relative) unless a comment says otherwise.
"""

from __future__ import annotations

import json
import math
from dataclasses import fields

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import trapezoid

from roboctl.errors import DimensionMismatch
from roboctl.experiments.metrics import (
    FORCE_SETTLE_TIME_S,
    METRIC_LABELS,
    Metrics,
    RunKind,
    ranking_metric,
    run_kind,
    summarize,
    tool_tracking,
)
from roboctl.experiments.scenario import Scenario
from roboctl.experiments.setup import build_setup
from roboctl.models import load_robot

from .synthetic import synthetic_log

EXACT = {"rel": 1e-12, "abs": 1e-12}
JOINT_METRICS = (
    "rms_joint_error_rad",
    "max_joint_error_rad",
    "final_joint_error_rad",
    "itae_joint_error_rad_s2",
    "settling_time_s",
    "overshoot_percent",
)


# --- joint error ------------------------------------------------------------------------------


def test_joint_error_rms_max_final_and_itae_by_hand():
    # e = q_ref − q per tick: (0,0), (3,4), (0,0), (0,1) at t = 0, 1, 2, 3 s.
    t = [0.0, 1.0, 2.0, 3.0]
    q = -np.array([[0, 0], [3, 4], [0, 0], [0, 1]], dtype=float)
    m = summarize(synthetic_log(t, q))
    # RMS over the 8 entries: sqrt((9 + 16 + 1) / 8).
    assert m.rms_joint_error_rad == pytest.approx(math.sqrt(26 / 8), **EXACT)
    assert m.max_joint_error_rad == 4.0
    assert m.final_joint_error_rad == 1.0
    # t·‖e‖ = 0, 5, 0, 3; trapezoid with Δt = 1: 5/2 + 5/2 + 3/2 = 6.5 rad·s².
    assert m.itae_joint_error_rad_s2 == pytest.approx(6.5, **EXACT)
    # The reference never moves and the arm starts on it: no step, so no settling metrics.
    assert m.settling_time_s is None
    assert m.overshoot_percent is None


def test_itae_weights_by_time_since_the_first_tick():
    # The same error sequence shifted to start at t = 10 s has the same ITAE.
    q = -np.array([[0, 0], [3, 4], [0, 0], [0, 0]], dtype=float)
    shifted = summarize(synthetic_log([10.0, 11.0, 12.0, 13.0], q))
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
    m = summarize(log)
    assert m.settling_time_s == pytest.approx(4.0, **EXACT)
    assert m.overshoot_percent == pytest.approx(30.0, **EXACT)


def test_a_negligible_joint_move_does_not_decide_settling():
    # A second joint moves 1e-4 rad (< 1 % of the 1 rad step) and never enters its own 2 %
    # band: it is left out, so settling stays 4 s.
    q = np.column_stack([RAMP_Q, np.full(11, 5e-5)])
    q[0, 1] = 0.0
    ref = np.column_stack([RAMP_REF, np.full(11, 1e-4)])
    m = summarize(synthetic_log(RAMP_T, q, q_ref=ref))
    assert m.settling_time_s == pytest.approx(4.0, **EXACT)


def test_true_step_settles_from_the_first_tick():
    # Reference 1 rad throughout, arm starting at 0: the step is at t = 0.
    # |q − 1| = 1, 0.5, 0.1, 0.01, 0.01: last outside ±0.02 at t = 2, settled at t = 3 s.
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    m = summarize(synthetic_log(t, [0.0, 0.5, 0.9, 0.99, 1.01], q_ref=np.ones(5)))
    assert m.settling_time_s == pytest.approx(3.0, **EXACT)
    assert m.overshoot_percent == pytest.approx(1.0, rel=1e-9)  # 0.01 / 1, round-off in 1.01


def test_unsettled_run_reports_infinity_and_to_dict_leaves_it_out():
    q = RAMP_Q.copy()
    q[-1] = 1.05  # outside the band at the last tick
    m = summarize(synthetic_log(RAMP_T, q, q_ref=RAMP_REF))
    assert m.settling_time_s == math.inf
    assert "settling_time_s" not in m.to_dict()
    assert "overshoot_percent" in m.to_dict()


def test_no_overshoot_is_zero_percent():
    q = np.minimum(RAMP_Q, 1.0)
    assert summarize(synthetic_log(RAMP_T, q, q_ref=RAMP_REF)).overshoot_percent == 0.0


def test_references_that_never_hold_are_not_step_like():
    t = np.linspace(0, 1, 101)
    sine = 0.1 * np.sin(2 * np.pi * 3 * t)
    assert summarize(synthetic_log(t, sine, q_ref=sine + 1e-3)).settling_time_s is None
    # A hold of 5 % of the run (below the 10 % required) is not a step either.
    ramp = np.minimum(t / 0.95, 1.0)
    short = summarize(synthetic_log(t, ramp, q_ref=ramp))
    assert short.settling_time_s is None
    assert short.overshoot_percent is None


# --- tool (Cartesian) -------------------------------------------------------------------------


def _rotation(axis, degrees):
    return pin.exp3(np.radians(degrees) * np.asarray(axis, dtype=float))


@pytest.fixture(scope="module")
def panda_model():
    return load_robot("panda")


def _task_log(model, offsets_m, rotations, t, **series):
    """The arm at rest at home, its posture reference 0.1 rad away on every joint (so joint
    errors would be non-zero if they were computed); the tool reference offset by
    ``offsets_m`` and rotated (world frame, left-multiplied) by ``rotations``."""
    steps = len(t)
    home = model.frame_pose(model.home)
    positions = home.translation + np.asarray(offsets_m, dtype=float)
    refs = np.array([(r @ home.rotation).ravel() for r in rotations])
    return synthetic_log(
        t,
        np.tile(model.home, (steps, 1)),
        q_ref=np.tile(model.home + 0.1, (steps, 1)),
        task_position_ref=positions,
        task_rotation_ref=refs,
        **series,
    )


def _cartesian_log(model, **series):
    # Position errors 0, 5, 1 mm (a 3-4-5 triangle, then 1 mm up); rotation errors 0, 2, 4 deg
    # about world z, then world x; ticks at t = 0, 0.5, 1 s.
    return _task_log(
        model,
        [[0, 0, 0], [3e-3, 4e-3, 0], [0, 0, 1e-3]],
        [np.eye(3), _rotation([0, 0, 1], 2.0), _rotation([1, 0, 0], 4.0)],
        [0.0, 0.5, 1.0],
        **series,
    )


# Forward kinematics at home re-evaluated: agreement to round-off of the pose (1e-12 m).
FK = {"rel": 1e-9, "abs": 1e-9}


def test_tool_errors_by_hand(panda_model):
    m = summarize(_cartesian_log(panda_model), panda_model)
    assert m.rms_tool_position_error_mm == pytest.approx(math.sqrt(26 / 3), **FK)
    assert m.max_tool_position_error_mm == pytest.approx(5.0, **FK)
    assert m.final_tool_position_error_mm == pytest.approx(1.0, **FK)
    # t·e = 0, 2.5, 1; trapezoid with Δt = 0.5: 0.25·2.5 + 0.25·3.5 = 1.5 mm·s².
    assert m.itae_tool_position_error_mm_s2 == pytest.approx(1.5, **FK)
    assert m.rms_tool_orientation_error_deg == pytest.approx(math.sqrt(20 / 3), **FK)
    assert m.max_tool_orientation_error_deg == pytest.approx(4.0, **FK)
    # t·θ = 0, 1, 4: 0.25·1 + 0.25·5 = 1.5 deg·s².
    assert m.itae_tool_orientation_error_deg_s2 == pytest.approx(1.5, **FK)


def test_joint_metrics_do_not_apply_to_task_runs(panda_model):
    # The posture is 0.1 rad off on every joint, yet no joint metric is reported: a task run's
    # joint reference is only the null-space posture, not something to track.
    log = _cartesian_log(panda_model)
    assert np.abs(log.joint_error).min() == pytest.approx(0.1)
    for model in (panda_model, None):
        m = summarize(log, model)
        assert all(getattr(m, name) is None for name in JOINT_METRICS)
        assert not set(JOINT_METRICS) & set(m.to_dict())


def test_only_the_error_across_the_logged_normal_counts(panda_model):
    # A table normal (z) at the last tick only: its 1 mm normal error no longer counts,
    # 0, 5, 0 mm. The normal at the first two ticks only: the last tick's error counts again.
    normal = np.full((3, 3), np.nan)
    normal[2] = [0.0, 0.0, 1.0]
    last = summarize(_cartesian_log(panda_model, task_normal=normal), panda_model)
    assert last.rms_tool_position_error_mm == pytest.approx(math.sqrt(25 / 3), **FK)
    assert last.max_tool_position_error_mm == pytest.approx(5.0, **FK)
    assert last.final_tool_position_error_mm == pytest.approx(0.0, **FK)
    first = summarize(_cartesian_log(panda_model, task_normal=normal[::-1]), panda_model)
    assert first.rms_tool_position_error_mm == pytest.approx(math.sqrt(26 / 3), **FK)
    # Orientation errors are never projected.
    assert last.max_tool_orientation_error_deg == pytest.approx(4.0, **FK)


def test_tool_metrics_need_a_model(panda_model):
    log = _task_log(panda_model, np.zeros((2, 3)), [np.eye(3)] * 2, [0.0, 1.0])
    m = summarize(log)
    assert m.rms_tool_position_error_mm is None
    assert m.position_limit_ticks is None
    assert "rms_tool_position_error_mm" not in m.to_dict()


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

PRESS_T = np.arange(7) * 0.25
# Contact (f > 0.5 N) from t = 0.5 s, so errors count from t = 1 s (ticks 4, 5, 6: 9, 10, 10 N);
# the impact peak 12 N is the largest normal force.
PRESS_FORCE = [0, 0, 12, 11, 9, 10, 10]


def _press_log(normal_force, target, t=PRESS_T, direction=(0.0, 0.0, 1.0), tangential=0.0):
    """A contact run: the tool pushed along ``direction`` (the surface normal) with
    ``normal_force`` [N] per tick; the reference asks for ``target`` [N] per tick (or one
    value) along the normal, plus ``tangential`` [N] across it (along the first axis
    orthogonal to the normal), which does not change the target normal force."""
    steps = len(t)
    direction = np.asarray(direction, dtype=float)
    across = np.cross(direction, [0.0, 1.0, 0.0])
    if not np.linalg.norm(across):
        across = np.cross(direction, [1.0, 0.0, 0.0])
    across /= np.linalg.norm(across)
    wrench = np.zeros((steps, 6))
    wrench[:, :3] = np.outer(normal_force, direction)
    wrench_ref = np.zeros((steps, 6))
    wrench_ref[:, :3] = np.outer(np.broadcast_to(target, steps), direction) + tangential * across
    return synthetic_log(
        t,
        np.zeros(steps),
        wrench=wrench,
        task_position_ref=np.zeros((steps, 3)),
        task_rotation_ref=np.tile(np.eye(3).ravel(), (steps, 1)),
        task_wrench_ref=wrench_ref,
        task_normal=np.tile(direction, (steps, 1)),
    )


def test_force_error_by_hand():
    # Against 10 N: errors −1, 0, 0 → RMS sqrt(1/3), max 1.
    m = summarize(_press_log(PRESS_FORCE, 10.0))
    assert m.rms_force_error_n == pytest.approx(math.sqrt(1 / 3), **EXACT)
    assert m.max_force_error_n == pytest.approx(1.0, **EXACT)
    assert m.max_normal_force_n == 12.0
    assert m.target_force_n == 10.0
    assert PRESS_T[4] == PRESS_T[2] + FORCE_SETTLE_TIME_S  # the window the comments assume


def test_force_error_is_against_the_logs_own_target():
    # The same press judged by two other targets, each read from the log's task_wrench_ref.
    # A constant 12 N: errors −3, −2, −2 → RMS sqrt(17/3), max 3.
    twelve = summarize(_press_log(PRESS_FORCE, 12.0))
    assert twelve.rms_force_error_n == pytest.approx(math.sqrt(17 / 3), **EXACT)
    assert twelve.max_force_error_n == pytest.approx(3.0, **EXACT)
    assert twelve.target_force_n == 12.0
    # A target changing per tick (9, 10, 11 N over the window): errors 0, 0, −1 → RMS
    # sqrt(1/3), max 1; the target reported is the last one.
    ramp = summarize(_press_log(PRESS_FORCE, [0, 0, 10, 10, 9, 10, 11]))
    assert ramp.rms_force_error_n == pytest.approx(math.sqrt(1 / 3), **EXACT)
    assert ramp.max_force_error_n == pytest.approx(1.0, **EXACT)
    assert ramp.target_force_n == 11.0


def test_force_is_measured_along_the_logged_normal():
    # The same press on a wall whose normal is world −x, with a 3 N tangential (friction)
    # component in the desired wrench: the target is still wrench·normal = 10 N.
    log = _press_log(PRESS_FORCE, 10.0, direction=(-1.0, 0.0, 0.0), tangential=3.0)
    m = summarize(log)
    assert m.target_force_n == pytest.approx(10.0, **EXACT)
    assert m.rms_force_error_n == pytest.approx(math.sqrt(1 / 3), **EXACT)
    assert m.max_normal_force_n == 12.0


def test_no_contact_counts_the_whole_target_as_error():
    m = summarize(_press_log(np.zeros(5), 10.0, t=np.arange(5.0)))
    assert m.rms_force_error_n == 10.0
    assert m.max_force_error_n == 10.0


def test_force_metrics_only_for_contact_runs(panda_model):
    # A joint run with a contact force, and a free-space task run: no normal, no target.
    joint = synthetic_log(PRESS_T, np.zeros(7), wrench=np.full((7, 6), 5.0))
    free = _task_log(panda_model, np.zeros((2, 3)), [np.eye(3)] * 2, [0.0, 1.0])
    for m in (summarize(joint), summarize(free, panda_model)):
        assert m.rms_force_error_n is None
        assert m.max_force_error_n is None
        assert m.max_normal_force_n is None
        assert m.target_force_n is None


# --- run kind and ranking ---------------------------------------------------------------------


def test_run_kind_and_its_ranking_metric(panda_model):
    joint = synthetic_log(RAMP_T, RAMP_Q, q_ref=RAMP_REF)
    free = _cartesian_log(panda_model)
    contact = _cartesian_log(
        panda_model,
        task_wrench_ref=np.tile([0.0, 0.0, 10.0, 0.0, 0.0, 0.0], (3, 1)),
        task_normal=np.tile([0.0, 0.0, 1.0], (3, 1)),
    )
    expected = {
        RunKind.JOINT: "rms_joint_error_rad",
        RunKind.FREE_SPACE: "rms_tool_position_error_mm",
        RunKind.CONTACT: "rms_force_error_n",
    }
    for log, kind in ((joint, RunKind.JOINT), (free, RunKind.FREE_SPACE),
                      (contact, RunKind.CONTACT)):  # fmt: skip
        assert run_kind(log) is kind
        assert ranking_metric(kind) == expected[kind]
        # Every run has the metric its kind is ranked by (the report and the sweep rank on it).
        metrics = summarize(log, panda_model if log.has_task else None).to_dict()
        assert ranking_metric(kind) in metrics


# --- velocity estimate, torque, energy, limits ------------------------------------------------


def test_velocity_estimate_error_only_with_an_estimator():
    # v_estimated − v = 3, 4 (one joint, two ticks): RMS sqrt(25/2).
    series = {"v": [[1.0], [1.0]], "v_estimated": [[4.0], [5.0]]}
    with_estimator = synthetic_log([0.0, 1.0], [0.0, 0.0], metadata={"estimator": "Kalman"},
                                   **series)  # fmt: skip
    m = summarize(with_estimator)
    assert m.rms_velocity_estimate_error_rad_s == pytest.approx(math.sqrt(12.5), **EXACT)
    for metadata in ({"estimator": None}, {}):
        log = synthetic_log([0.0, 1.0], [0.0, 0.0], metadata=metadata, **series)
        assert summarize(log).rms_velocity_estimate_error_rad_s is None


def test_torque_rate_chattering_and_energy_by_hand():
    t = [0.0, 0.5, 1.0]
    tau = [[0, 0], [1, -2], [3, -2]]  # commanded
    applied = [[1, 1], [1, 1], [2, 0]]
    v = [[1, 0], [2, 1], [0, 3]]
    m = summarize(synthetic_log(t, np.zeros((3, 2)), tau=tau, tau_applied=applied, v=v))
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
    assert summarize(log).mechanical_energy_j == 0.0


def test_a_single_tick_has_no_rates():
    m = summarize(synthetic_log([0.0], [[0.0]]))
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
    m = summarize(log, panda_model)
    assert (m.position_limit_ticks, m.velocity_limit_ticks, m.torque_limit_ticks) == (2, 1, 2)


def test_torque_limit_fraction_is_each_joints_own(panda_model):
    # The Panda's wrist joints are limited to 12 N·m, its shoulder to 87 N·m: 10 N·m on a
    # wrist joint is 83 % of its limit, 60 N·m on the shoulder 69 %; the metric is the
    # larger fraction, not the larger torque.
    limits = panda_model.limits.torque_max
    tau = np.zeros((3, 7))
    tau[0, 0], tau[1, 6] = -60.0, 10.0
    log = synthetic_log(np.arange(3) * 1e-3, np.tile(panda_model.home, (3, 1)), tau_applied=tau)
    m = summarize(log, panda_model)
    assert m.max_torque_limit_fraction == pytest.approx(10.0 / limits[6], rel=1e-12)
    assert m.max_abs_torque_nm == 60.0


# --- timing and the run -----------------------------------------------------------------------


def test_compute_time_percentiles_by_hand():
    # 1, 2, ..., 100 µs: median 50.5; p99 at rank 0.99·99 = 98.01 → 99 + 0.01 = 99.01; max 100.
    log = synthetic_log(np.arange(100.0), np.zeros(100), compute_time=np.arange(1, 101) * 1e-6)
    m = summarize(log)
    assert m.compute_time_us_p50 == pytest.approx(50.5, rel=1e-9)
    assert m.compute_time_us_p99 == pytest.approx(99.01, rel=1e-9)
    assert m.compute_time_us_max == pytest.approx(100.0, rel=1e-9)


def _timed_log(slow_ticks, period=1e-3):
    """100 ticks at a 1 kHz period, computing 0.1 ms each except ``slow_ticks`` of 2 ms."""
    compute = np.full(100, 1e-4)
    compute[:slow_ticks] = 2e-3
    return synthetic_log(np.arange(100) * period, np.zeros(100), compute_time=compute,
                         metadata={"control_period": period})  # fmt: skip


def test_compute_exceeds_period_flags_a_p99_above_the_period():
    # Two slow ticks of 100: sorted, ranks 98 and 99 are both 2 ms, so p99 (rank 98.01) is
    # 2 ms > 1 ms: flagged, with two overruns.
    slow = summarize(_timed_log(slow_ticks=2))
    assert slow.control_period_us == pytest.approx(1000.0, **EXACT)
    assert slow.compute_time_us_p99 == pytest.approx(2000.0, rel=1e-9)
    assert slow.compute_exceeds_period is True
    assert slow.compute_overrun_ticks == 2
    # One slow tick: p99 = 0.1 + 0.01·(2 − 0.1) = 0.119 ms < 1 ms: not flagged, though that
    # one tick still overran.
    one = summarize(_timed_log(slow_ticks=1))
    assert one.compute_time_us_p99 == pytest.approx(119.0, rel=1e-9)
    assert one.compute_exceeds_period is False
    assert one.compute_overrun_ticks == 1
    # Without a recorded period there is nothing to compare with.
    bare = summarize(synthetic_log(np.arange(3.0), np.zeros(3)))
    assert (bare.control_period_us, bare.compute_overrun_ticks, bare.compute_exceeds_period) == (
        None,
        None,
        None,
    )


def test_run_length_rate_and_learning_trial_from_the_log():
    metadata = {"control_period": 0.5, "realtime_factor": 12.5, "trial": 10}
    m = summarize(synthetic_log(np.arange(5) * 0.5, np.zeros(5), metadata=metadata))
    # Ticks at 0 … 2 s, the last command held for one more period: 2.5 s.
    assert m.duration_s == pytest.approx(2.5, **EXACT)
    assert m.steps == 5
    assert m.realtime_factor == 12.5
    assert m.learning_trials == 10
    # Without metadata: the logged time span, no rate, not a learning run.
    bare = summarize(synthetic_log(np.arange(5) * 0.5, np.zeros(5)))
    assert bare.duration_s == pytest.approx(2.0, **EXACT)
    assert (bare.realtime_factor, bare.learning_trials) == (None, None)


# --- the result type and bad input ------------------------------------------------------------

#: Unit tokens a metric name may carry, and the names that are counts, flags or ratios.
UNITS = {"rad", "s", "s2", "percent", "mm", "deg", "n", "nm", "j", "ticks", "us"}
DIMENSIONLESS = {
    "compute_exceeds_period", "steps", "realtime_factor", "learning_trials",
    "max_torque_limit_fraction",
}  # fmt: skip


def test_every_metric_names_its_unit():
    unnamed = [
        f.name
        for f in fields(Metrics)
        if f.name not in DIMENSIONLESS and not UNITS & set(f.name.split("_"))
    ]
    assert not unnamed


def test_every_metric_has_a_label_with_its_unit_in_field_order():
    assert list(METRIC_LABELS) == [f.name for f in fields(Metrics)]
    assert all(label.endswith("]") and "[" in label for label in METRIC_LABELS.values())


def test_to_dict_is_flat_strict_json_of_numbers():
    log = synthetic_log(RAMP_T, RAMP_Q, q_ref=RAMP_REF, metadata={"control_period": 1.0})
    m = summarize(log)
    values = m.to_dict()
    counts = {"steps", "compute_overrun_ticks"}
    assert all(type(values[k]) is int for k in counts)
    assert type(values["compute_exceeds_period"]) is bool
    assert all(type(v) is float for k, v in values.items() if k not in {*counts,
               "compute_exceeds_period"})  # fmt: skip
    assert "rms_tool_position_error_mm" not in values  # not applicable: no task
    assert json.loads(json.dumps(values, allow_nan=False)) == values
    assert values["settling_time_s"] == m.settling_time_s


def test_bad_input_raises_one_line_errors(panda_model):
    log = synthetic_log([0.0, 1.0], np.zeros((2, 2)))
    with pytest.raises(DimensionMismatch):
        summarize(log, panda_model)  # 2 joints in the log, 7 in the model
    with pytest.raises(ValueError, match="task-space run"):
        tool_tracking(log, load_robot("planar2"))
    press = _press_log(PRESS_FORCE, 10.0)
    no_wrench = synthetic_log(
        PRESS_T,
        np.zeros(7),
        **{name: getattr(press, name) for name in ("task_position_ref", "task_rotation_ref",
                                                   "task_wrench_ref", "task_normal")},
        wrench=np.full((7, 6), np.nan),
    )  # fmt: skip
    with pytest.raises(ValueError, match="wrench") as error:
        summarize(no_wrench)
    assert "\n" not in str(error.value)


# --- real runs --------------------------------------------------------------------------------


def _run(overrides):
    """The log of a run of the default Panda scenario with these overrides."""
    return build_setup(Scenario().with_overrides(overrides)).run().log


@pytest.fixture(scope="module")
def joint_run():
    # The default quintic move, reference constant over the second half of the run.
    return _run({"duration": 2.0})


def test_real_joint_run_is_judged_as_a_joint_run(joint_run, panda_model):
    m = summarize(joint_run, panda_model)
    assert run_kind(joint_run) is RunKind.JOINT
    assert m.rms_tool_position_error_mm is None
    assert m.rms_force_error_n is None
    # The default move stays inside the limits it was planned within.
    assert (m.position_limit_ticks, m.velocity_limit_ticks, m.torque_limit_ticks) == (0, 0, 0)
    # The period and the overruns come from the log as recorded (no claim about the machine).
    period = joint_run.metadata["control_period"]
    assert m.control_period_us == pytest.approx(period * 1e6, **EXACT)
    assert m.compute_overrun_ticks == int((joint_run.compute_time > period).sum())
    assert m.steps == joint_run.steps
    assert m.duration_s == pytest.approx(2.0, rel=1e-9)


def test_real_joint_run_settles_by_definition(joint_run):
    # Step-like (held over the second half). Check the definition on the data: after
    # t_hold + settling every moving joint is within 2 % of its step, and at the tick before
    # it, some joint was not (unless settled at once).
    m = summarize(joint_run)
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
    log = _run({"duration": 1.0, "plant.kind": "rigid", "plant.friction": False})
    model = load_robot("panda")
    m = summarize(log, model)
    pm, data = model.pinocchio_model, model.pinocchio_model.createData()

    def energy(k):
        kinetic = pin.computeKineticEnergy(pm, data, log.q[k], log.v[k])
        return kinetic + pin.computePotentialEnergy(pm, data, log.q[k])

    change = abs(energy(-1) - energy(0))
    assert change > 0.1  # the move changes the arm's energy measurably: the bound means something
    assert m.mechanical_energy_j >= 0.99 * change


def test_real_task_run_tool_errors_match_an_independent_computation(panda_model):
    log = _run({"duration": 1.0, "reference.task": "line"})
    assert run_kind(log) is RunKind.FREE_SPACE
    m = summarize(log, panda_model)
    assert all(getattr(m, name) is None for name in JOINT_METRICS)
    # Independent: Pinocchio's frame pose and log3, tick by tick.
    distance, angle = [], []
    for k in range(log.steps):
        pose = panda_model.frame_pose(log.q[k])
        distance.append(np.linalg.norm(log.task_position_ref[k] - pose.translation) * 1e3)
        desired = log.task_rotation_ref[k].reshape(3, 3)
        angle.append(np.degrees(np.linalg.norm(pin.log3(desired @ pose.rotation.T))))
    distance, angle = np.array(distance), np.array(angle)
    assert m.rms_tool_position_error_mm == pytest.approx(np.sqrt(np.mean(distance**2)), rel=1e-9)
    assert m.max_tool_position_error_mm == pytest.approx(distance.max(), rel=1e-9)
    assert m.final_tool_position_error_mm == pytest.approx(distance[-1], rel=1e-9)
    # log3 near a zero angle loses relative digits: 1e-6 relative.
    assert m.rms_tool_orientation_error_deg == pytest.approx(np.sqrt(np.mean(angle**2)), rel=1e-6)
    assert m.itae_tool_position_error_mm_s2 == pytest.approx(
        trapezoid((log.t - log.t[0]) * distance, log.t), rel=1e-9
    )


def test_real_press_run_is_judged_against_its_own_target(panda_model):
    # A 7 N press (not the 10 N default): the engine logs the reference's wrench and normal,
    # and the metrics read the target from there. Independent recomputation of the force
    # error from the raw wrench along the table normal (+z).
    log = _run(
        {
            "duration": 2.0,
            "reference.task": "press",
            "reference.force_n": 7.0,
            "controller.name": "hybrid",
        }
    )
    assert run_kind(log) is RunKind.CONTACT
    m = summarize(log, panda_model)
    assert m.target_force_n == pytest.approx(7.0, **EXACT)
    force = log.wrench[:, 2]
    first_contact = log.t[np.flatnonzero(force > 0.5)[0]]
    window = log.t >= first_contact + FORCE_SETTLE_TIME_S
    assert window.any()  # the press touches early enough for a settled window
    error = force[window] - 7.0
    assert m.rms_force_error_n == pytest.approx(np.sqrt(np.mean(error**2)), rel=1e-9)
    assert m.max_normal_force_n == pytest.approx(force.max(), rel=1e-9)
