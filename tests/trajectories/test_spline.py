"""SplineTrajectory: C² cubic splines through timed via points."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from roboctl.trajectories.spline import SplineEndCondition, SplineTrajectory

from .joint_checks import (
    BOUNDARY_TOLERANCE,
    FD_STEP,
    assert_derivatives_match_finite_differences,
    assert_refused_or_within_limits,
    away_from,
    random_limits,
)

TIMES = np.array([0.5, 1.0, 1.8, 2.2, 3.5])


@pytest.fixture
def via_points(rng):
    return rng.uniform(-1.5, 1.5, (TIMES.size, 7))


@pytest.mark.parametrize("end", list(SplineEndCondition))
def test_passes_through_every_via_point(end, via_points):
    spline = SplineTrajectory(TIMES, via_points, end)
    for t, q in zip(TIMES, via_points, strict=True):
        np.testing.assert_allclose(spline.sample(t).q, q, rtol=0, atol=BOUNDARY_TOLERANCE)
    assert spline.duration == TIMES[-1]


def test_clamped_ends_are_at_rest(via_points):
    spline = SplineTrajectory(TIMES, via_points)  # CLAMPED by default
    for t in (TIMES[0], TIMES[-1]):
        np.testing.assert_allclose(spline.sample(t).v, 0.0, rtol=0, atol=BOUNDARY_TOLERANCE)


def test_natural_ends_have_zero_acceleration(via_points):
    spline = SplineTrajectory(TIMES, via_points, SplineEndCondition.NATURAL)
    for t in (TIMES[0], TIMES[-1]):
        np.testing.assert_allclose(spline.sample(t).a, 0.0, rtol=0, atol=BOUNDARY_TOLERANCE)
    # ... and in general not at rest: the held pose after the end is reached with a v step.
    assert np.abs(spline.sample(TIMES[-1]).v).max() > 0.1
    np.testing.assert_array_equal(spline.sample(TIMES[-1] + 1e-9).v, 0.0)


@pytest.mark.parametrize("end", list(SplineEndCondition))
def test_own_evaluation_matches_scipy(end, via_points):
    # Cross-check of the re-implemented evaluation against CubicSpline.__call__.
    spline = SplineTrajectory(TIMES, via_points, end)
    reference = CubicSpline(TIMES, via_points, axis=0, bc_type=end.value)
    for t in np.linspace(TIMES[0], TIMES[-1], 97):
        ref = spline.sample(t)
        # Both evaluate the same cubic in different orders: rounding only.
        np.testing.assert_allclose(ref.q, reference(t), rtol=0, atol=1e-13)
        np.testing.assert_allclose(ref.v, reference(t, 1), rtol=0, atol=1e-12)
        np.testing.assert_allclose(ref.a, reference(t, 2), rtol=0, atol=1e-11)


def test_velocity_and_acceleration_are_continuous_at_the_knots(via_points):
    spline = SplineTrajectory(TIMES, via_points)
    for t in TIMES[1:-1]:
        # q̈ is Lipschitz (q⃛ is bounded): 1e-9 s either side moves it by < 1e-6.
        left, right = spline.sample(t - 1e-9), spline.sample(t + 1e-9)
        np.testing.assert_allclose(left.v, right.v, rtol=0, atol=1e-6)
        np.testing.assert_allclose(left.a, right.a, rtol=0, atol=1e-6)


def test_derivatives_match_finite_differences(via_points):
    spline = SplineTrajectory(TIMES, via_points)
    # The jerk jumps at knots; keep the central difference inside one cubic.
    times = away_from(np.linspace(TIMES[0], TIMES[-1], 151), TIMES, 3 * FD_STEP)
    assert_derivatives_match_finite_differences(spline, times)


def test_holds_the_ends_outside_the_knots(via_points):
    spline = SplineTrajectory(TIMES, via_points)
    np.testing.assert_array_equal(spline.sample(0.0).q, via_points[0])
    np.testing.assert_array_equal(spline.sample(10.0).q, via_points[-1])
    np.testing.assert_array_equal(spline.sample(10.0).a, 0.0)


def test_bad_arguments(via_points):
    with pytest.raises(
        TypeError, match=r"end_condition must be one of SplineEndCondition\.CLAMPED"
    ):
        SplineTrajectory(TIMES, via_points, "natural")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="strictly increasing"):
        SplineTrajectory(TIMES[::-1], via_points)
    with pytest.raises(ValueError, match=r"positions must have shape \(5, n\)"):
        SplineTrajectory(TIMES, via_points[:4])
    with pytest.raises(ValueError, match="at least 2 times"):
        SplineTrajectory([1.0], via_points[:1])


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    gaps=st.lists(st.floats(0.2, 2.0), min_size=1, max_size=6),
    seed=st.integers(0, 2**32 - 1),
    amplitude=st.floats(0.1, 3.0),
    end=st.sampled_from(list(SplineEndCondition)),
)
def test_limited_splines_refuse_or_stay_within_limits(gaps, seed, amplitude, end):
    rng = np.random.default_rng(seed)
    times = np.concatenate(([0.0], np.cumsum(gaps)))
    positions = amplitude * rng.uniform(-1, 1, (times.size, 3))
    limits = random_limits(rng, positions.mean(axis=0))

    def build(checked):
        return SplineTrajectory(times, positions, end, limits=checked)

    assert_refused_or_within_limits(build, limits, np.linspace(0.0, times[-1], 1501))
