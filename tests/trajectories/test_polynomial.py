"""CubicTrajectory, QuinticTrajectory with boundary velocities/accelerations, MinimumJerk."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from roboctl.errors import DimensionMismatch, TrajectoryLimitViolation
from roboctl.models import load_robot
from roboctl.trajectories.cubic import CubicTrajectory
from roboctl.trajectories.minimum_jerk import (
    PEAK_ACCELERATION_FACTOR,
    PEAK_VELOCITY_FACTOR,
    MinimumJerkTrajectory,
)
from roboctl.trajectories.quintic import QuinticTrajectory
from roboctl.trajectories.trajectory import Trajectory

from .joint_checks import (
    BOUNDARY_TOLERANCE,
    assert_derivatives_match_finite_differences,
    assert_refused_or_within_limits,
    random_limits,
    sampled,
)

N = 7


@pytest.fixture
def boundary(rng):
    return {
        "q_start": rng.uniform(-1, 1, N),
        "q_goal": rng.uniform(-1, 1, N),
        "v_start": rng.uniform(-1, 1, N),
        "v_goal": rng.uniform(-1, 1, N),
        "a_start": rng.uniform(-3, 3, N),
        "a_goal": rng.uniform(-3, 3, N),
    }


def test_cubic_meets_its_boundary_values_exactly(boundary):
    b = boundary
    cubic = CubicTrajectory(
        b["q_start"], b["q_goal"], 1.7, 0.4, v_start=b["v_start"], v_goal=b["v_goal"]
    )
    start, end = cubic.sample(0.4), cubic.sample(cubic.duration)
    np.testing.assert_allclose(start.q, b["q_start"], rtol=0, atol=BOUNDARY_TOLERANCE)
    np.testing.assert_allclose(start.v, b["v_start"], rtol=0, atol=BOUNDARY_TOLERANCE)
    np.testing.assert_allclose(end.q, b["q_goal"], rtol=0, atol=BOUNDARY_TOLERANCE)
    np.testing.assert_allclose(end.v, b["v_goal"], rtol=0, atol=BOUNDARY_TOLERANCE)
    assert cubic.duration == pytest.approx(2.1)


def test_quintic_meets_its_boundary_values_exactly(boundary):
    b = boundary
    quintic = QuinticTrajectory(
        b["q_start"],
        b["q_goal"],
        1.3,
        -0.2,
        v_start=b["v_start"],
        v_goal=b["v_goal"],
        a_start=b["a_start"],
        a_goal=b["a_goal"],
    )
    start, end = quintic.sample(-0.2), quintic.sample(quintic.duration)
    for ref, side in ((start, "start"), (end, "goal")):
        np.testing.assert_allclose(ref.q, b[f"q_{side}"], rtol=0, atol=BOUNDARY_TOLERANCE)
        np.testing.assert_allclose(ref.v, b[f"v_{side}"], rtol=0, atol=BOUNDARY_TOLERANCE)
        np.testing.assert_allclose(ref.a, b[f"a_{side}"], rtol=0, atol=BOUNDARY_TOLERANCE)


def test_outside_the_motion_the_end_poses_are_held_at_rest(boundary):
    b = boundary
    quintic = QuinticTrajectory(
        b["q_start"], b["q_goal"], 1.0, 1.0, v_start=b["v_start"], a_goal=b["a_goal"]
    )
    for t, q in (
        (-5.0, b["q_start"]),
        (0.999, b["q_start"]),
        (2.001, b["q_goal"]),
        (9.0, b["q_goal"]),
    ):
        ref = quintic.sample(t)
        np.testing.assert_array_equal(ref.q, q)
        np.testing.assert_array_equal(ref.v, 0.0)
        np.testing.assert_array_equal(ref.a, 0.0)
        assert ref.t == t


@pytest.mark.parametrize("kind", ["cubic", "quintic", "minimum_jerk"])
def test_derivatives_match_finite_differences(kind, boundary):
    b = boundary
    if kind == "minimum_jerk":
        trajectory: Trajectory = MinimumJerkTrajectory(b["q_start"], b["q_goal"], 0.8, 0.1)
    elif kind == "cubic":
        trajectory = CubicTrajectory(
            b["q_start"], b["q_goal"], 0.8, 0.1, v_start=b["v_start"], v_goal=b["v_goal"]
        )
    else:
        trajectory = QuinticTrajectory(
            b["q_start"],
            b["q_goal"],
            0.8,
            0.1,
            v_start=b["v_start"],
            v_goal=b["v_goal"],
            a_start=b["a_start"],
            a_goal=b["a_goal"],
        )
    # Inside the motion only: at its ends the held rest makes v and a jump.
    assert_derivatives_match_finite_differences(trajectory, np.linspace(0.11, 0.89, 27))


def test_rest_to_rest_quintic_is_the_minimum_jerk_polynomial():
    q0, q1, T = np.array([0.3, -1.0, 2.0]), np.array([-0.2, 0.5, 2.0]), 1.6
    minimum_jerk = MinimumJerkTrajectory(q0, q1, T, 0.25)
    quintic = QuinticTrajectory(q0, q1, T, 0.25)
    for t in np.linspace(0.25, 1.85, 33):
        tau = (t - 0.25) / T
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
        dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
        ref = minimum_jerk.sample(t)
        # Closed form against the power-basis evaluation: rounding only (~1e-15 per term).
        np.testing.assert_allclose(ref.q, q0 + s * (q1 - q0), rtol=0, atol=1e-13)
        np.testing.assert_allclose(ref.v, ds * (q1 - q0), rtol=0, atol=1e-13)
        np.testing.assert_allclose(ref.a, dds * (q1 - q0), rtol=0, atol=1e-12)
        np.testing.assert_array_equal(ref.q, quintic.sample(t).q)
    assert isinstance(minimum_jerk, QuinticTrajectory)


def test_minimum_jerk_with_peak_velocity_reaches_it_exactly_once():
    q0, q1 = np.zeros(3), np.array([1.0, -2.0, 0.5])
    peak = np.array([1.0, 1.0, 0.1])
    motion = MinimumJerkTrajectory.with_peak_velocity(q0, q1, peak)
    # Joint 2 needs 1.875·0.5/0.1 = 9.375 s, the longest; it peaks at mid-motion.
    assert motion.duration == pytest.approx(PEAK_VELOCITY_FACTOR * 0.5 / 0.1)
    mid = motion.sample(motion.duration / 2)
    assert abs(mid.v[2]) == pytest.approx(0.1, rel=1e-12)
    assert (np.abs(mid.v) <= peak * (1 + 1e-12)).all()


def test_minimum_jerk_within_limits_touches_the_binding_limit():
    panda = load_robot("panda")
    target = panda.home + np.array([0.5, -0.3, 0.2, 0.4, -0.6, 0.3, 1.2])
    motion = MinimumJerkTrajectory.within_limits(panda.home, target, panda.limits)
    velocity = motion.extremes(1)
    acceleration = motion.extremes(2)
    speed = np.maximum(velocity.high, -velocity.low) / panda.limits.velocity_max
    accel = np.maximum(acceleration.high, -acceleration.low) / panda.limits.acceleration_max
    # The shortest admissible duration: some joint sits exactly on its velocity or
    # acceleration limit, none beyond it.
    assert max(speed.max(), accel.max()) == pytest.approx(1.0, rel=1e-12)
    expected = np.max(
        np.maximum(
            PEAK_VELOCITY_FACTOR * np.abs(target - panda.home) / panda.limits.velocity_max,
            np.sqrt(
                PEAK_ACCELERATION_FACTOR
                * np.abs(target - panda.home)
                / panda.limits.acceleration_max
            ),
        )
    )
    assert motion.duration == pytest.approx(expected)


def test_analytic_extremes_match_dense_sampling(boundary):
    b = boundary
    quintic = QuinticTrajectory(
        b["q_start"],
        b["q_goal"],
        1.0,
        v_start=b["v_start"],
        v_goal=b["v_goal"],
        a_start=b["a_start"],
        a_goal=b["a_goal"],
    )
    q, v, a = sampled(quintic, np.linspace(0, 1, 20001))
    for order, values in enumerate((q, v, a)):
        extremes = quintic.extremes(order)
        # Dense sampling can only under-estimate; 5e-5 s spacing misses a smooth peak by
        # ½|f''|Δt² < 1e-7.
        assert (extremes.high >= values.max(axis=0) - 1e-12).all()
        assert (extremes.low <= values.min(axis=0) + 1e-12).all()
        np.testing.assert_allclose(extremes.high, values.max(axis=0), atol=1e-6)
        np.testing.assert_allclose(extremes.low, values.min(axis=0), atol=1e-6)


vectors = st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3).map(np.array)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(
    q_start=vectors,
    q_goal=vectors,
    v_start=vectors,
    v_goal=vectors,
    a_start=vectors,
    a_goal=vectors,
    duration=st.floats(0.2, 4.0),
    seed=st.integers(0, 2**32 - 1),
    quintic=st.booleans(),
    scale=st.floats(0.5, 12.0),
)
def test_limited_polynomials_refuse_or_stay_within_limits(
    q_start, q_goal, v_start, v_goal, a_start, a_goal, duration, seed, quintic, scale
):
    limits = random_limits(np.random.default_rng(seed), 0.5 * (q_start + q_goal), scale)

    def build(checked):
        if quintic:
            return QuinticTrajectory(
                q_start,
                q_goal,
                duration,
                0.3,
                v_start=v_start,
                v_goal=v_goal,
                a_start=a_start,
                a_goal=a_goal,
                limits=checked,
            )
        return CubicTrajectory(
            q_start, q_goal, duration, 0.3, v_start=v_start, v_goal=v_goal, limits=checked
        )

    assert_refused_or_within_limits(build, limits, np.linspace(0.0, duration + 0.6, 1201))


def test_bad_arguments():
    with pytest.raises(ValueError, match="duration must be a positive number"):
        CubicTrajectory(np.zeros(2), np.ones(2), duration=-1.0)
    with pytest.raises(ValueError, match="duration must be a positive number"):
        QuinticTrajectory(np.zeros(2), np.ones(2), duration=float("nan"))
    with pytest.raises(DimensionMismatch, match=r"v_start has shape \(3,\), expected \(2,\)"):
        CubicTrajectory(np.zeros(2), np.ones(2), 1.0, v_start=np.zeros(3))
    with pytest.raises(DimensionMismatch, match="limits"):
        QuinticTrajectory(np.zeros(2), np.ones(2), 1.0, limits=load_robot("panda").limits)
    with pytest.raises(ValueError, match="q_goal equals q_start"):
        MinimumJerkTrajectory.with_peak_velocity(np.zeros(2), np.zeros(2), 1.0)


def test_a_too_fast_quintic_is_refused_at_construction():
    panda = load_robot("panda")
    with pytest.raises(TrajectoryLimitViolation) as caught:
        QuinticTrajectory(panda.home, panda.home + 0.5, 0.2, limits=panda.limits)
    # Peak speed 1.875·0.5/0.2 = 4.69 rad/s at mid-motion, over joint 0's 2.175 rad/s.
    assert (caught.value.joint, caught.value.quantity) == (0, "velocity")
    assert caught.value.value == pytest.approx(1.875 * 0.5 / 0.2)
    assert caught.value.t == pytest.approx(0.1)
