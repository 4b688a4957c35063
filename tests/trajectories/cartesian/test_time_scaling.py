"""QuinticScaling and TrapezoidalScaling: s: [0, T] → [0, 1], their derivatives and peaks."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.trajectories.cartesian import QuinticScaling, TimeScaling, TrapezoidalScaling

SCALINGS = [
    QuinticScaling(2.0),
    TrapezoidalScaling(2.0),
    TrapezoidalScaling(1.5, blend_time=0.75),  # triangular (bang-bang) profile
    TrapezoidalScaling(3.0, blend_time=0.1),
]


def kinks(scaling: TimeScaling) -> list[float]:
    if isinstance(scaling, TrapezoidalScaling):
        return [scaling.blend_time, scaling.duration - scaling.blend_time]
    return []


@pytest.mark.parametrize("scaling", SCALINGS, ids=repr)
def test_runs_from_zero_to_one_at_rest(scaling):
    assert isinstance(scaling, TimeScaling)
    T = scaling.duration
    assert scaling.evaluate(0.0) == (0.0, 0.0, 0.0)
    assert scaling.evaluate(T) == (1.0, 0.0, 0.0)
    assert scaling.evaluate(-1.0) == (0.0, 0.0, 0.0)
    assert scaling.evaluate(T + 1.0) == (1.0, 0.0, 0.0)
    # Continuity at the ends: just inside, s and ṡ are close to their end values.
    s, s_dot, _ = scaling.evaluate(T - 1e-9)
    assert s == pytest.approx(1.0, abs=1e-8)
    assert s_dot == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("scaling", SCALINGS, ids=repr)
def test_monotone_and_derivatives_match_finite_differences(scaling):
    T = scaling.duration
    t = np.linspace(0.0, T, 4001)
    s = np.array([scaling.evaluate(x)[0] for x in t])
    assert (np.diff(s) >= 0).all()
    # Central differences, h = 1e-6 s: truncation h²|s'''|/6 ≲ 1e-9 for T ≥ 1.5 s (away from
    # LSPB's acceleration jumps, where ṡ has a kink and s̈ is not differentiable).
    h = 1e-6
    for x in np.linspace(0.01, T - 0.01, 97):
        if any(abs(x - k) < 10 * h for k in kinks(scaling)):
            continue
        s_minus, s_dot_minus, _ = scaling.evaluate(x - h)
        s_plus, s_dot_plus, _ = scaling.evaluate(x + h)
        _, s_dot, s_ddot = scaling.evaluate(x)
        assert s_dot == pytest.approx((s_plus - s_minus) / (2 * h), abs=1e-8)
        assert s_ddot == pytest.approx((s_dot_plus - s_dot_minus) / (2 * h), abs=1e-6)


def test_quintic_peaks_are_the_textbook_values():
    T = 2.0
    scaling = QuinticScaling(T)
    t = np.linspace(0, T, 20001)
    rates = np.array([scaling.evaluate(x)[1] for x in t])
    accelerations = np.array([scaling.evaluate(x)[2] for x in t])
    assert rates.max() == pytest.approx(1.875 / T, rel=1e-9)  # at τ = ½, on the grid
    assert np.abs(accelerations).max() == pytest.approx(10 / np.sqrt(3) / T**2, rel=1e-6)
    assert scaling.evaluate(T / 2)[0] == pytest.approx(0.5, abs=1e-15)


def test_trapezoidal_cruise_and_blends():
    scaling = TrapezoidalScaling(2.0, blend_time=0.5)
    V = 1 / (2.0 - 0.5)
    assert scaling.evaluate(1.0) == pytest.approx((0.5, V, 0.0))
    assert scaling.evaluate(0.25)[2] == pytest.approx(V / 0.5)
    assert scaling.evaluate(1.75)[2] == pytest.approx(-V / 0.5)
    # Position and rate are continuous through the blend boundaries.
    for kink in (0.5, 1.5):
        before, after = scaling.evaluate(kink - 1e-12), scaling.evaluate(kink + 1e-12)
        assert before[0] == pytest.approx(after[0], abs=1e-11)
        assert before[1] == pytest.approx(after[1], abs=1e-11)


def test_bad_arguments():
    for bad in (0.0, -1.0, np.inf, np.nan):
        with pytest.raises(ValueError, match="duration"):
            QuinticScaling(bad)
        with pytest.raises(ValueError, match="duration"):
            TrapezoidalScaling(bad)
    for blend in (0.0, 1.01, -0.1):
        with pytest.raises(ValueError, match=r"blend_time must lie in \(0, duration/2\]"):
            TrapezoidalScaling(2.0, blend_time=blend)
