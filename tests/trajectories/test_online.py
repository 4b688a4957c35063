"""OnlineTrajectory: time-optimal jerk-limited motion (ruckig) that can be re-targeted."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.controllers import PDGains, PDGravityController
from roboctl.models import load_robot
from roboctl.plants import RigidBodyPlant
from roboctl.runtime import simulate
from roboctl.trajectories import Trajectory
from roboctl.trajectories.online import OnlineTrajectory

from ..conftest import random_configuration

DT = 1e-3  # [s] control period
# ruckig's profiles respect the limits up to floating-point round-off of its polynomial
# evaluation (~1e-12 relative); 1e-9 leaves room and would still catch any real violation.
RELATIVE_SLACK = 1e-9


@pytest.fixture(scope="module")
def panda_limits():
    return load_robot("panda").limits


@pytest.fixture(scope="module")
def home():
    return load_robot("panda").home


def run(trajectory: OnlineTrajectory, cycles: int, first: int = 0):
    """Sample ``cycles`` consecutive cycles starting at cycle ``first``; (t, q, v, a) arrays."""
    refs = [trajectory.sample(trajectory.t_start + k * DT) for k in range(first, first + cycles)]
    return (
        np.array([r.t for r in refs]),
        np.array([r.q for r in refs]),
        np.array([r.v for r in refs]),
        np.array([r.a for r in refs]),
    )


def targets(home, rng, count):
    """Targets inside the limits, between near (small moves) and far (velocity-saturating)."""
    model = load_robot("panda")
    return [
        home + rng.uniform(0.05, 1.0) * (random_configuration(model, rng) - home)
        for _ in range(count)
    ]


def assert_within_limits(trajectory: OnlineTrajectory, q, v, a):
    lo, hi = trajectory.limits.position_min, trajectory.limits.position_max
    assert (q >= lo).all()
    assert (q <= hi).all()
    assert (np.abs(v) <= trajectory.velocity_max * (1 + RELATIVE_SLACK)).all()
    assert (np.abs(a) <= trajectory.acceleration_max * (1 + RELATIVE_SLACK)).all()
    # Jerk is piecewise constant within a cycle, so |Δa| over one cycle is at most jerk_max·dt.
    jerk = np.diff(a, axis=0) / DT
    assert (np.abs(jerk) <= trajectory.jerk_max * (1 + 1e-6)).all()


def assert_continuous(trajectory: OnlineTrajectory, q, v, a):
    """Jumps between consecutive cycles are bounded by limit·dt (no step anywhere)."""
    slack = 1 + 1e-6
    assert (np.abs(np.diff(q, axis=0)) <= trajectory.velocity_max * DT * slack).all()
    assert (np.abs(np.diff(v, axis=0)) <= trajectory.acceleration_max * DT * slack).all()
    assert (np.abs(np.diff(a, axis=0)) <= trajectory.jerk_max * DT * slack).all()


def test_reaches_the_target_at_the_reported_duration(panda_limits, home, rng):
    for target in targets(home, rng, 4):
        trajectory = OnlineTrajectory(panda_limits, home, DT)
        trajectory.set_target(target)
        end = round(trajectory.duration / DT)
        # Whole-cycle durations: the reported end is on the grid.
        assert trajectory.duration == pytest.approx(end * DT, abs=1e-12)
        assert trajectory.target_duration == trajectory.duration
        _, q, v, a = run(trajectory, end + 20)
        assert np.abs(q[end - 1] - target).max() > 1e-9  # one cycle early it is not there yet
        np.testing.assert_allclose(q[end:], np.broadcast_to(target, q[end:].shape), atol=1e-9)
        np.testing.assert_allclose(v[end:], 0.0, atol=1e-9)
        np.testing.assert_allclose(a[end:], 0.0, atol=1e-9)


def test_never_exceeds_velocity_acceleration_or_jerk_limits(panda_limits, home, rng):
    peak_velocity_ratio = 0.0
    for target in targets(home, rng, 6):
        trajectory = OnlineTrajectory(panda_limits, home, DT)
        trajectory.set_target(target)
        _, q, v, a = run(trajectory, round(trajectory.duration / DT) + 5)
        assert_within_limits(trajectory, q, v, a)
        peak_velocity_ratio = max(peak_velocity_ratio, (np.abs(v) / trajectory.velocity_max).max())
    # Time-optimal: the long moves do ride the velocity limit (so the check above can bind).
    assert peak_velocity_ratio > 0.999


def test_lowered_limits_are_respected_and_slow_the_motion(panda_limits, home):
    target = home + 0.4
    fast = OnlineTrajectory(panda_limits, home, DT)
    fast.set_target(target)
    slow = OnlineTrajectory(
        panda_limits, home, DT, velocity_max=0.5, acceleration_max=2.0, jerk_max=50.0
    )
    slow.set_target(target)
    assert slow.duration > fast.duration
    _, q, v, a = run(slow, round(slow.duration / DT) + 1)
    assert_within_limits(slow, q, v, a)
    np.testing.assert_allclose(q[-1], target, atol=1e-9)


def test_retargeting_mid_motion_is_continuous(panda_limits, home, rng):
    first, second = targets(home, rng, 2)
    trajectory = OnlineTrajectory(panda_limits, home, DT)
    trajectory.set_target(first)
    # Switch where, in an identical motion, speed times acceleration peaks in the first half:
    # both are far from zero there, the hardest case for continuity.
    probe = OnlineTrajectory(panda_limits, home, DT)
    probe.set_target(first)
    _, _, v_probe, a_probe = run(probe, round(0.5 * probe.duration / DT))
    switch = int((np.abs(v_probe).max(axis=1) * np.abs(a_probe).max(axis=1)).argmax())
    _, q1, v1, a1 = run(trajectory, switch + 1)
    assert np.abs(v1[-1]).max() > 0.1
    assert np.abs(a1[-1]).max() > 1.0
    trajectory.set_target(second)
    assert trajectory.duration == pytest.approx(switch * DT + trajectory.target_duration)
    end = round(trajectory.duration / DT)
    _, q2, v2, a2 = run(trajectory, end - switch + 10, first=switch + 1)
    q, v, a = np.vstack([q1, q2]), np.vstack([v1, v2]), np.vstack([a1, a2])
    assert_continuous(trajectory, q, v, a)
    assert_within_limits(trajectory, q, v, a)
    np.testing.assert_allclose(q[end], second, atol=1e-9)
    np.testing.assert_allclose(v[end:], 0.0, atol=1e-9)


def test_retargeting_often_stays_continuous(panda_limits, home, rng):
    """A target that jumps every 50 ms (a teleoperation-like stream)."""
    trajectory = OnlineTrajectory(panda_limits, home, DT)
    pieces = []
    for i, target in enumerate(targets(home, rng, 8)):
        trajectory.set_target(target)
        pieces.append(run(trajectory, 50, first=1 + 50 * i))
    q, v, a = (np.vstack([p[j] for p in pieces]) for j in (1, 2, 3))
    assert_continuous(trajectory, q, v, a)
    assert_within_limits(trajectory, q, v, a)


def test_moving_target_state_is_reached(panda_limits, home):
    trajectory = OnlineTrajectory(panda_limits, home, DT)
    target_v = np.array([0.3, -0.2, 0.0, 0.1, 0.0, 0.0, 0.5])
    trajectory.set_target(home + 0.3, v=target_v)
    end = round(trajectory.duration / DT)
    _, q, v, _ = run(trajectory, end + 1)
    np.testing.assert_allclose(q[end], home + 0.3, atol=1e-9)
    np.testing.assert_allclose(v[end], target_v, atol=1e-9)
    np.testing.assert_allclose(trajectory.target.v, target_v)


def test_skipping_cycles_equals_stepping_every_cycle(panda_limits, home):
    stepped = OnlineTrajectory(panda_limits, home, DT, t_start=2.0)
    skipped = OnlineTrajectory(panda_limits, home, DT, t_start=2.0)
    for trajectory in (stepped, skipped):
        trajectory.set_target(home + 0.2)
    for k in range(1, 151):
        reference = stepped.sample(2.0 + k * DT)
    jumped = skipped.sample(2.0 + 150 * DT)
    np.testing.assert_array_equal(jumped.q, reference.q)
    np.testing.assert_array_equal(jumped.a, reference.a)
    assert skipped.sample(2.0 + 150 * DT) is jumped  # the same cycle again: unchanged


def test_starts_from_the_given_state_and_holds_it_until_a_target(panda_limits, home):
    trajectory = OnlineTrajectory(panda_limits, home, DT)
    assert isinstance(trajectory, Trajectory)
    assert trajectory.dof == 7
    assert trajectory.duration == 0.0
    start = trajectory.sample(0.0)
    np.testing.assert_array_equal(start.q, home)
    np.testing.assert_allclose(trajectory.sample(0.5).q, home, atol=1e-12)
    # From a moving start it brakes and comes back to q_start, within the limits.
    moving = OnlineTrajectory(
        panda_limits, home, DT, v_start=np.full(7, 0.5), a_start=np.full(7, 1.0)
    )
    np.testing.assert_array_equal(moving.sample(0.0).v, 0.5)
    _, q, v, a = run(moving, round(moving.duration / DT) + 1)
    assert_continuous(moving, q, v, a)
    np.testing.assert_allclose(q[-1], home, atol=1e-9)


def test_drives_a_closed_loop_simulation(panda_limits, home):
    model = load_robot("panda")
    trajectory = OnlineTrajectory(panda_limits, home, DT)
    trajectory.set_target(home + 0.1)
    controller = PDGravityController(
        model, PDGains.critically_damped(model, natural_frequency=30.0)
    )
    log = simulate(RigidBodyPlant(model), controller, trajectory, duration=0.6, control_period=DT)
    np.testing.assert_allclose(log.q_ref[-1], home + 0.1, atol=1e-9)
    # PD+gravity on an exact model tracks a smooth 0.1 rad move to well under 0.01 rad.
    assert np.abs(log.q[-1] - (home + 0.1)).max() < 1e-2


def test_limits_must_be_given_where_unpublished():
    ur5 = load_robot("ur5")
    with pytest.raises(ValueError, match=r"no finite acceleration_max .* pass acceleration_max="):
        OnlineTrajectory(ur5.limits, ur5.home, DT)
    with pytest.raises(ValueError, match=r"no finite jerk_max .* pass jerk_max="):
        OnlineTrajectory(ur5.limits, ur5.home, DT, acceleration_max=5.0)
    trajectory = OnlineTrajectory(ur5.limits, ur5.home, DT, acceleration_max=5.0, jerk_max=100.0)
    trajectory.set_target(ur5.home + 0.2)
    _, q, v, a = run(trajectory, round(trajectory.duration / DT) + 1)
    assert_within_limits(trajectory, q, v, a)
    np.testing.assert_allclose(q[-1], ur5.home + 0.2, atol=1e-9)


def test_bad_arguments(panda_limits, home):
    with pytest.raises(ValueError, match="exceeds the published limit for joints"):
        OnlineTrajectory(panda_limits, home, DT, velocity_max=3.0)
    with pytest.raises(ValueError, match="control_period must be a positive"):
        OnlineTrajectory(panda_limits, home, 0.0)
    with pytest.raises(ValueError, match=r"q_start\[3\] = 0.0 rad is outside joint 3"):
        OnlineTrajectory(panda_limits, np.zeros(7), DT)
    with pytest.raises(ValueError, match=r"q_start has shape \(6,\), expected \(7,\)"):
        OnlineTrajectory(panda_limits, home[:6], DT)
    with pytest.raises(ValueError, match="limits must be a JointLimits"):
        OnlineTrajectory(load_robot("panda"), home, DT)  # type: ignore[arg-type]
    # Moving at 2.1 rad/s 0.1 rad before joint 0's limit: braking takes ≈ v²/(2 a) = 0.15 rad.
    near_limit = home.copy()
    near_limit[0] = 2.8
    with pytest.raises(ValueError, match=r"would take joint 0 to .* cannot brake in time"):
        OnlineTrajectory(panda_limits, near_limit, DT, v_start=[2.1, 0, 0, 0, 0, 0, 0])


def test_bad_targets_are_rejected_and_leave_the_motion_unchanged(panda_limits, home):
    trajectory = OnlineTrajectory(panda_limits, home, DT)
    trajectory.set_target(home + 0.2)
    duration = trajectory.duration
    outside = home.copy()
    outside[5] = 4.0
    with pytest.raises(ValueError, match=r"target q\[5\] = 4.0 rad is outside joint 5"):
        trajectory.set_target(outside)
    with pytest.raises(ValueError, match=r"\|target v\[0\]\| = 5.0 rad/s exceeds the limit"):
        trajectory.set_target(home, v=[5.0, 0, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match=r"q has non-finite entries"):
        trajectory.set_target(np.full(7, np.nan))
    assert trajectory.duration == duration
    np.testing.assert_array_equal(trajectory.target.q, home + 0.2)


def test_sample_times_must_be_on_the_grid_and_non_decreasing(panda_limits, home):
    trajectory = OnlineTrajectory(panda_limits, home, DT)
    trajectory.set_target(home + 0.2)
    trajectory.sample(10 * DT)
    with pytest.raises(ValueError, match="is not on the control grid"):
        trajectory.sample(10.5 * DT)
    with pytest.raises(ValueError, match="only moves forward"):
        trajectory.sample(9 * DT)


def test_a_motion_either_stays_within_position_limits_or_is_refused(panda_limits, home, rng):
    """Start near a limit, moving towards it: the motion is refused exactly when braking would
    cross the limit, and otherwise never leaves the limits."""
    model = load_robot("panda")
    refused = accepted = 0
    for _ in range(30):
        q = random_configuration(model, rng)
        j = int(rng.integers(7))
        q[j] = panda_limits.position_max[j] - rng.uniform(0.01, 0.4)
        v = np.zeros(7)
        v[j] = rng.uniform(0.5, 1.0) * panda_limits.velocity_max[j]
        # Shortest jerk-limited stop from (v, a = 0): ramp to −a_max in a_max/j_max, hold,
        # ramp back: v²/(2 a_max) + v a_max/(2 j_max) (valid for v > a_max²/j_max, true here).
        a_max, j_max = panda_limits.acceleration_max[j], panda_limits.jerk_max[j]
        overshoot = q[j] + v[j] ** 2 / (2 * a_max) + v[j] * a_max / (2 * j_max)
        overshoot -= panda_limits.position_max[j]
        if abs(overshoot) < 1e-4:
            continue  # whole-cycle durations stretch the stop slightly: too close to call
        if overshoot > 0:
            refused += 1
            with pytest.raises(ValueError, match="cannot brake in time"):
                OnlineTrajectory(panda_limits, q, DT, v_start=v)
            continue
        accepted += 1
        trajectory = OnlineTrajectory(panda_limits, q, DT, v_start=v)
        _, q_log, v_log, a_log = run(trajectory, round(trajectory.duration / DT) + 1)
        assert_within_limits(trajectory, q_log, v_log, a_log)
        # The stop peaks where the formula says (so the check above is not vacuous); sampling
        # on the 1 ms grid can miss the peak by up to a_max dt²/2 ≈ 1e-5 rad, only downwards.
        peak = panda_limits.position_max[j] + overshoot
        assert peak - 2e-5 <= q_log[:, j].max() <= peak + 1e-9
    assert refused > 0
    assert accepted > 0
