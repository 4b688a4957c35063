"""FourierTrajectory: the finite Fourier-series excitation of Swevers et al. (1997)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from roboctl.models import load_robot
from roboctl.trajectories.fourier import FourierTrajectory

from .joint_checks import (
    BOUNDARY_TOLERANCE,
    assert_derivatives_match_finite_differences,
    assert_refused_or_within_limits,
    assert_within,
    random_limits,
    sampled,
)

BASE_FREQUENCY = 0.1  # [Hz]: a 10 s period, as in Swevers et al.'s experiments


@pytest.fixture(scope="module")
def panda_limits():
    return load_robot("panda").limits


@pytest.fixture
def excitation(rng):
    return FourierTrajectory(
        rng.uniform(-1, 1, 7),
        rng.normal(0, 0.3, (7, 5)),
        rng.normal(0, 0.3, (7, 5)),
        BASE_FREQUENCY,
    )


def swevers(excitation, t):
    """The published sum, term by term."""
    wf = 2 * math.pi * excitation.base_frequency
    q = excitation.q0.copy()
    v, a = np.zeros_like(q), np.zeros_like(q)
    for l in range(1, excitation.harmonics + 1):  # noqa: E741 (the paper's index)
        al, bl = excitation.sine_coefficients[:, l - 1], excitation.cosine_coefficients[:, l - 1]
        w = wf * l
        q += al / w * np.sin(w * t) - bl / w * np.cos(w * t)
        v += al * np.cos(w * t) + bl * np.sin(w * t)
        a += -al * w * np.sin(w * t) + bl * w * np.cos(w * t)
    return q, v, a


def test_matches_the_published_series(excitation):
    for t in np.linspace(-3.0, 12.0, 31):
        ref = excitation.sample(t)
        q, v, a = swevers(excitation, t)
        # Same sum in another order and cos as sin(x + π/2): rounding only.
        np.testing.assert_allclose(ref.q, q, rtol=0, atol=1e-13)
        np.testing.assert_allclose(ref.v, v, rtol=0, atol=1e-13)
        np.testing.assert_allclose(ref.a, a, rtol=0, atol=1e-12)
    assert excitation.duration == math.inf
    assert excitation.period == pytest.approx(10.0)


def test_periodic(excitation):
    T = excitation.period
    for t in np.linspace(0.0, 10.0, 23):
        now, later = excitation.sample(t), excitation.sample(t + T)
        # Angles ω l t up to ~60 rad carry rounding ~1e-14 rad into each term.
        np.testing.assert_allclose(later.q, now.q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(later.v, now.v, rtol=0, atol=1e-12)
        np.testing.assert_allclose(later.a, now.a, rtol=0, atol=1e-12)


def test_derivatives_match_finite_differences(excitation):
    assert_derivatives_match_finite_differences(excitation, np.linspace(-1.0, 11.0, 37))


def test_extremes_bound_dense_samples_tightly(excitation):
    q, v, a = sampled(excitation, np.linspace(0.0, excitation.period, 40001))
    for order, values in enumerate((q, v, a)):
        extremes = excitation.extremes(order)
        # Polished extremes are the true ones: no sample beats them (beyond rounding), and
        # samples 2.5e-4 s apart come within ½|f''|Δt² ≲ 1e-7 of them.
        assert (extremes.high >= values.max(axis=0) - 1e-12).all()
        assert (extremes.low <= values.min(axis=0) + 1e-12).all()
        np.testing.assert_allclose(extremes.high, values.max(axis=0), rtol=0, atol=1e-6)
        np.testing.assert_allclose(extremes.low, values.min(axis=0), rtol=0, atol=1e-6)
        at_high = np.array(
            [getattr(excitation.sample(t), "qva"[order])[j] for j, t in enumerate(extremes.t_high)]
        )
        np.testing.assert_allclose(at_high, extremes.high, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_generated_coefficients_respect_the_limits_with_margin(seed, panda_limits):
    margin = 0.1
    excitation = FourierTrajectory.random_within_limits(
        panda_limits, 5, BASE_FREQUENCY, seed, margin=margin
    )
    q, v, a = sampled(excitation, np.linspace(0.0, excitation.period, 20001))
    q0 = excitation.q0
    shrunk = type(panda_limits)(
        position_min=q0 + 0.9 * (panda_limits.position_min - q0),
        position_max=q0 + 0.9 * (panda_limits.position_max - q0),
        velocity_max=0.9 * panda_limits.velocity_max,
        torque_max=panda_limits.torque_max,
        acceleration_max=0.9 * panda_limits.acceleration_max,
        jerk_max=panda_limits.jerk_max,
        torque_rate_max=panda_limits.torque_rate_max,
    )
    assert_within(shrunk, q, v, a)
    # Scaled as far as the margin allows: one quantity of one joint sits on its 90 % line.
    usage = np.concatenate(
        (
            (q.max(0) - q0) / (panda_limits.position_max - q0),
            (q.min(0) - q0) / (panda_limits.position_min - q0),
            np.abs(v).max(0) / panda_limits.velocity_max,
            np.abs(a).max(0) / panda_limits.acceleration_max,
        )
    )
    assert usage.max() == pytest.approx(1 - margin, abs=1e-6)  # dense-sampling resolution


def test_generated_excitation_starts_at_rest_and_is_reproducible(panda_limits):
    first = FourierTrajectory.random_within_limits(panda_limits, 4, 0.2, 7)
    again = FourierTrajectory.random_within_limits(panda_limits, 4, 0.2, np.random.default_rng(7))
    np.testing.assert_array_equal(first.sine_coefficients, again.sine_coefficients)
    np.testing.assert_array_equal(first.cosine_coefficients, again.cosine_coefficients)
    start = first.sample(0.0)
    np.testing.assert_allclose(start.v, 0.0, rtol=0, atol=BOUNDARY_TOLERANCE)
    np.testing.assert_allclose(start.a, 0.0, rtol=0, atol=BOUNDARY_TOLERANCE)
    np.testing.assert_allclose(
        start.q,
        first.q0 - (first.cosine_coefficients / (2 * np.pi * 0.2 * np.arange(1, 5))).sum(1),
        rtol=0,
        atol=BOUNDARY_TOLERANCE,
    )
    other = FourierTrajectory.random_within_limits(panda_limits, 4, 0.2, 8)
    assert not np.array_equal(first.sine_coefficients, other.sine_coefficients)


def test_excitation_is_persistently_exciting():
    # Over one period, the 2N harmonics of each joint are linearly independent signals: the
    # Gram matrix of [sin(ω l t), cos(ω l t)] sampled over a period is (M/2)·I, full rank.
    excitation = FourierTrajectory(np.zeros(1), np.ones((1, 5)), np.ones((1, 5)), BASE_FREQUENCY)
    M = 1000
    t = np.arange(M) * excitation.period / M
    w = 2 * np.pi * BASE_FREQUENCY * np.arange(1, 6)
    basis = np.hstack((np.sin(np.outer(t, w)), np.cos(np.outer(t, w))))
    np.testing.assert_allclose(basis.T @ basis, (M / 2) * np.eye(10), atol=1e-9)


def test_bad_arguments(panda_limits):
    with pytest.raises(ValueError, match="harmonics must be an integer ≥ 2"):
        FourierTrajectory.random_within_limits(panda_limits, 1, 0.1, 0)
    with pytest.raises(ValueError, match="base_frequency must be a positive"):
        FourierTrajectory(np.zeros(2), np.ones((2, 3)), np.ones((2, 3)), 0.0)
    with pytest.raises(ValueError, match="pass the same number"):
        FourierTrajectory(np.zeros(2), np.ones((2, 3)), np.ones((2, 4)), 0.1)
    with pytest.raises(ValueError, match="strictly inside the position limits"):
        FourierTrajectory.random_within_limits(panda_limits, 3, 0.1, 0, q0=np.full(7, 5.0))
    unlimited = type(panda_limits).unlimited(2)
    with pytest.raises(ValueError, match="every position, velocity and acceleration limit"):
        FourierTrajectory.random_within_limits(unlimited, 3, 0.1, 0)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    harmonics=st.integers(1, 6),
    scale=st.floats(0.01, 2.0),
    base_frequency=st.floats(0.05, 0.5),
)
def test_limited_excitations_refuse_or_stay_within_limits(seed, harmonics, scale, base_frequency):
    rng = np.random.default_rng(seed)
    q0 = rng.uniform(-1, 1, 3)
    a, b = scale * rng.standard_normal((2, 3, harmonics))
    limits = random_limits(rng, q0)

    def build(checked):
        return FourierTrajectory(q0, a, b, base_frequency, limits=checked)

    period = 1 / base_frequency
    assert_refused_or_within_limits(build, limits, np.linspace(0.0, period, 3001))
