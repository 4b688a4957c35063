"""TrapezoidalTrajectory: synchronised linear segments with parabolic blends (LSPB)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from roboctl.models import load_robot
from roboctl.trajectories.trapezoidal import TrapezoidalTrajectory

from .joint_checks import (
    BOUNDARY_TOLERANCE,
    assert_derivatives_match_finite_differences,
    assert_refused_or_within_limits,
    away_from,
    random_limits,
    sampled,
)


@pytest.fixture
def panda():
    return load_robot("panda")


@pytest.fixture
def motion(panda):
    target = panda.home + np.array([1.2, -0.4, 0.3, 0.5, -2.0, 0.05, 0.0])
    return TrapezoidalTrajectory.within_limits(panda.home, target, panda.limits, t_start=0.5)


def own_minimum_time(distance, v, a):
    """Textbook LSPB minimum time of one joint on its own."""
    return distance / v + v / a if distance >= v * v / a else 2 * np.sqrt(distance / a)


def test_the_slowest_joint_sets_the_duration(motion, panda):
    distance = np.abs(motion.q_goal - motion.q_start)
    alone = [
        own_minimum_time(d, v, a)
        for d, v, a in zip(
            distance, panda.limits.velocity_max, panda.limits.acceleration_max, strict=True
        )
    ]
    assert motion.duration - 0.5 == pytest.approx(max(alone), rel=1e-14)
    assert motion.limiting_joint == int(np.argmax(alone)) == 4


def test_peak_velocity_of_the_limiting_joint_is_its_limit(motion, panda):
    j = motion.limiting_joint
    _, v, _ = sampled(motion, np.linspace(0.5, motion.duration, 4001))
    # Joint 4 moves 2 rad at 2.61 rad/s, 15 rad/s²: it cruises, so it reaches the limit.
    assert np.abs(v[:, j]).max() == panda.limits.velocity_max[j]
    assert (np.abs(v) <= panda.limits.velocity_max).all()


def test_acceleration_phases_run_at_plus_minus_a_max(motion, panda):
    T = motion.duration - 0.5
    amax, sign = panda.limits.acceleration_max, np.sign(motion.q_goal - motion.q_start)
    moving = sign != 0
    for j in np.flatnonzero(moving):
        blend = motion.blend_time[j]
        for u in np.linspace(0.01, 0.99, 9) * blend:
            assert motion.sample(0.5 + u).a[j] == sign[j] * amax[j]
            assert motion.sample(0.5 + T - u).a[j] == -sign[j] * amax[j]
        if blend < T / 2:
            assert motion.sample(0.5 + T / 2).a[j] == 0.0
    assert motion.sample(0.5 + T / 2).a[~moving] == pytest.approx(0.0)


def test_every_joint_starts_and_finishes_together(motion, panda):
    T_end, eps = motion.duration, 1e-4
    amax = panda.limits.acceleration_max
    moving = motion.q_goal != motion.q_start
    # Each moving joint is still decelerating ε before the end (|v| = a ε) and already
    # accelerating ε after the start: none finishes early or starts late.
    np.testing.assert_allclose(
        np.abs(motion.sample(T_end - eps).v[moving]), amax[moving] * eps, rtol=1e-9
    )
    np.testing.assert_allclose(
        np.abs(motion.sample(0.5 + eps).v[moving]), amax[moving] * eps, rtol=1e-9
    )
    end = motion.sample(T_end)
    np.testing.assert_allclose(end.q, motion.q_goal, rtol=0, atol=BOUNDARY_TOLERANCE)
    np.testing.assert_allclose(end.v, 0.0, rtol=0, atol=BOUNDARY_TOLERANCE)
    start = motion.sample(0.5)
    np.testing.assert_array_equal(start.q, motion.q_start)
    np.testing.assert_array_equal(start.v, 0.0)
    for t in (0.0, T_end + 1.0):  # held at rest outside
        ref = motion.sample(t)
        np.testing.assert_array_equal(ref.v, 0.0)
        np.testing.assert_array_equal(ref.a, 0.0)


def test_triangular_profile_when_the_distance_is_too_short_to_cruise():
    # 0.1 rad at 2 rad/s, 10 rad/s²: reaching 2 rad/s would take 0.4 rad, so no cruise.
    motion = TrapezoidalTrajectory(
        [0.0, 0.0], [0.1, -0.02], velocity_max=2.0, acceleration_max=10.0
    )
    assert motion.duration == pytest.approx(2 * np.sqrt(0.1 / 10.0), rel=1e-14)
    peak = motion.sample(motion.duration / 2)
    assert peak.v[0] == pytest.approx(np.sqrt(0.1 * 10.0), rel=1e-14)  # √(D a) < v_max
    assert motion.blend_time[0] == pytest.approx(motion.duration / 2, rel=1e-14)
    np.testing.assert_allclose(
        motion.sample(motion.duration).q, [0.1, -0.02], atol=BOUNDARY_TOLERANCE
    )


def test_a_fast_joint_slowed_down_keeps_its_own_acceleration_limit():
    # Joint 0 sets T ≈ 10 s with short blends at 100 rad/s²; joint 1 must move 1 rad in the
    # same time but tolerates only 0.5 rad/s². Stretching joint 0's profile onto joint 1 would
    # ask 10 rad/s² of it; lowering its cruise speed instead keeps it at 0.5.
    motion = TrapezoidalTrajectory(
        [0.0, 0.0], [10.0, 1.0], velocity_max=[1.0, 1.0], acceleration_max=[100.0, 0.5]
    )
    _, v, a = sampled(motion, np.linspace(0, motion.duration, 20001))
    assert motion.limiting_joint == 0
    assert np.abs(a[:, 1]).max() == 0.5
    assert np.abs(v[:, 1]).max() <= 1.0
    assert motion.cruise_velocity[1] * (motion.duration - motion.blend_time[1]) == pytest.approx(
        1.0
    )


def test_derivatives_match_finite_differences_between_the_kinks(motion):
    times = np.linspace(0.5, motion.duration, 301)
    # The acceleration jumps at every blend boundary; stay 3 steps of 1e-5 s away from them.
    assert_derivatives_match_finite_differences(motion, away_from(times, motion.breaks, 3e-5))


def test_a_profile_beyond_the_robot_limits_is_refused(panda):
    # 1 rad at 3 rad/s and 20 rad/s² cruises at 3 rad/s from t = 3/20 s on (panda: 2.175).
    with pytest.raises(
        ValueError,
        match=r"joint index 0 velocity 3 rad/s exceeds its limit ±2\.175 rad/s at t=0\.150 s",
    ):
        TrapezoidalTrajectory(panda.home, panda.home + 1.0, 3.0, 20.0, limits=panda.limits)


def test_bad_arguments(panda):
    with pytest.raises(ValueError, match="acceleration_max must be positive and finite"):
        TrapezoidalTrajectory.within_limits(np.zeros(6), np.ones(6), load_robot("ur5").limits)
    with pytest.raises(ValueError, match="velocity_max must be positive"):
        TrapezoidalTrajectory(np.zeros(2), np.ones(2), [1.0, 0.0], 1.0)
    with pytest.raises(ValueError, match="q_goal equals q_start"):
        TrapezoidalTrajectory(np.ones(2), np.ones(2), 1.0, 1.0)


vectors = st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3).map(np.array)
positive = st.lists(st.floats(0.2, 5.0), min_size=3, max_size=3).map(np.array)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(
    q_start=vectors,
    q_goal=vectors,
    velocity_max=positive,
    acceleration_max=positive,
    seed=st.integers(0, 2**32 - 1),
)
def test_limited_profiles_refuse_or_stay_within_limits(
    q_start, q_goal, velocity_max, acceleration_max, seed
):
    if np.array_equal(q_start, q_goal):
        q_goal = q_goal + 0.1
    limits = random_limits(np.random.default_rng(seed), 0.5 * (q_start + q_goal))

    def build(checked):
        return TrapezoidalTrajectory(
            q_start, q_goal, velocity_max, acceleration_max, limits=checked
        )

    T = build(None).duration
    assert_refused_or_within_limits(build, limits, np.linspace(-0.1, T + 0.1, 1201))
