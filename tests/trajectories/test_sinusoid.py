"""SinusoidTrajectory: q0 + A sin(2π f t + φ) per joint."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from roboctl.errors import TrajectoryLimitViolation
from roboctl.models import load_robot
from roboctl.models.limits import JointLimits
from roboctl.trajectories.sinusoid import SinusoidTrajectory
from roboctl.trajectories.trajectory import Trajectory

from .joint_checks import (
    BOUNDARY_TOLERANCE,
    assert_derivatives_match_finite_differences,
    assert_refused_or_within_limits,
    random_limits,
)


@pytest.fixture
def wave(rng):
    return SinusoidTrajectory(
        rng.uniform(-1, 1, 7),
        rng.uniform(-0.5, 0.5, 7),
        rng.uniform(0.1, 2.0, 7),
        rng.uniform(-np.pi, np.pi, 7),
    )


def test_closed_form(wave):
    w = 2 * np.pi * wave.frequency
    for t in np.linspace(-1.0, 4.0, 41):
        ref = wave.sample(t)
        angle = w * t + wave.phase
        # v and a come from shifted sines sin(x + π/2), sin(x + π): rounding only.
        np.testing.assert_allclose(ref.q, wave.q0 + wave.amplitude * np.sin(angle), atol=1e-14)
        np.testing.assert_allclose(ref.v, wave.amplitude * w * np.cos(angle), atol=1e-13)
        np.testing.assert_allclose(ref.a, -wave.amplitude * w**2 * np.sin(angle), atol=1e-12)
    start = wave.sample(0.0)
    np.testing.assert_allclose(
        start.q, wave.q0 + wave.amplitude * np.sin(wave.phase), rtol=0, atol=BOUNDARY_TOLERANCE
    )
    assert wave.duration == math.inf
    assert isinstance(wave, Trajectory)


def test_derivatives_match_finite_differences(wave):
    assert_derivatives_match_finite_differences(wave, np.linspace(-2.0, 5.0, 29))


def test_periodic_with_a_common_frequency():
    wave = SinusoidTrajectory([0.1, -0.2], [0.3, 0.1], 0.8, [0.0, 1.0])
    period = 1 / 0.8
    for t in np.linspace(0, 3, 13):
        now, later = wave.sample(t), wave.sample(t + period)
        # The angle ω t grows with t; its rounding (~1e-15 rad) bounds the mismatch.
        np.testing.assert_allclose(later.q, now.q, atol=1e-13)
        np.testing.assert_allclose(later.v, now.v, atol=1e-12)
        np.testing.assert_allclose(later.a, now.a, atol=1e-12)


def test_limit_check_is_exact_at_the_velocity_limit():
    panda = load_robot("panda")
    inf = np.full(7, np.inf)
    only_speed = JointLimits(-inf, inf, panda.limits.velocity_max, inf, inf, inf, inf)
    f = 0.5
    amplitude = panda.limits.velocity_max / (2 * np.pi * f)  # peak speed exactly the limit
    SinusoidTrajectory(panda.home, amplitude, f, limits=only_speed)  # touches, passes
    bigger = amplitude.copy()
    bigger[2] *= 1.001
    with pytest.raises(TrajectoryLimitViolation) as caught:
        SinusoidTrajectory(panda.home, bigger, f, limits=only_speed)
    error = caught.value
    assert (error.joint, error.quantity) == (2, "velocity")
    assert error.value == pytest.approx(1.001 * panda.limits.velocity_max[2])
    # With φ = 0 the speed peaks at t = 0 and every period after.
    assert error.t == pytest.approx(0.0, abs=1e-12)


def test_constant_joint_with_zero_frequency():
    wave = SinusoidTrajectory([0.0, 0.0], [0.2, 0.3], [1.0, 0.0], [0.0, 0.5])
    ref = wave.sample(1.234)
    assert ref.q[1] == pytest.approx(0.3 * np.sin(0.5))
    assert ref.v[1] == 0.0


def test_bad_arguments():
    with pytest.raises(ValueError, match="frequency must be non-negative"):
        SinusoidTrajectory([0.0], [0.1], [-1.0])


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    amplitude=st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3).map(np.array),
    frequency=st.lists(st.floats(0.2, 1.5), min_size=3, max_size=3).map(np.array),
    phase=st.lists(st.floats(-4.0, 4.0), min_size=3, max_size=3).map(np.array),
    seed=st.integers(0, 2**32 - 1),
    scale=st.floats(0.5, 12.0),
)
def test_limited_sinusoids_refuse_or_stay_within_limits(amplitude, frequency, phase, seed, scale):
    rng = np.random.default_rng(seed)
    q0 = rng.uniform(-1, 1, 3)
    limits = random_limits(rng, q0, scale)

    def build(checked):
        return SinusoidTrajectory(q0, amplitude, frequency, phase, limits=checked)

    # 1/0.2 Hz = 5 s covers a full period of every joint.
    assert_refused_or_within_limits(build, limits, np.linspace(0.0, 5.0, 2001))
