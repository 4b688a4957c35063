"""QuinticTrajectory and Setpoint."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.trajectories import QuinticTrajectory, Setpoint


@pytest.fixture
def motion() -> QuinticTrajectory:
    return QuinticTrajectory(np.array([0.0, 1.0]), np.array([1.0, -1.0]), duration=2.0, t_start=0.5)


def test_rest_to_rest_endpoints(motion):
    for t, q in ((0.0, [0, 1]), (0.5, [0, 1]), (2.5, [1, -1]), (9.0, [1, -1])):
        ref = motion.sample(t)
        np.testing.assert_allclose(ref.q, q, atol=1e-15)
        np.testing.assert_allclose(ref.v, 0.0, atol=1e-15)
        np.testing.assert_allclose(ref.a, 0.0, atol=1e-12)
    assert motion.duration == 2.5


def test_derivatives_match_finite_differences(motion):
    # Central differences with h = 1e-5 s: truncation error h² |q'''| ≈ 1e-9.
    h = 1e-5
    for t in np.linspace(0.6, 2.4, 13):
        before, now, after = motion.sample(t - h), motion.sample(t), motion.sample(t + h)
        np.testing.assert_allclose(now.v, (after.q - before.q) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(now.a, (after.v - before.v) / (2 * h), atol=1e-7)


def test_peak_speed_and_acceleration_are_the_textbook_values(motion):
    t = np.linspace(0.5, 2.5, 20001)
    speeds = np.array([abs(motion.sample(x).v[1]) for x in t])
    accels = np.array([abs(motion.sample(x).a[1]) for x in t])
    assert speeds.max() == pytest.approx(1.875 * 2.0 / 2.0, rel=1e-6)
    assert accels.max() == pytest.approx(10 / np.sqrt(3) * 2.0 / 4.0, rel=1e-6)


def test_bad_arguments():
    with pytest.raises(ValueError, match="duration"):
        QuinticTrajectory(np.zeros(2), np.ones(2), duration=0.0)
    with pytest.raises(ValueError, match=r"q_goal has shape \(3,\), expected \(2,\)"):
        QuinticTrajectory(np.zeros(2), np.ones(3), duration=1.0)


def test_setpoint_holds_at_rest():
    ref = Setpoint(np.array([0.1, 0.2])).sample(3.0)
    np.testing.assert_array_equal(ref.q, [0.1, 0.2])
    np.testing.assert_array_equal(ref.v, 0.0)
    assert ref.t == 3.0
