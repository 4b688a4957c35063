"""LineTrajectory: straight line in position, SO(3) geodesic (SLERP) in orientation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from roboctl.trajectories.cartesian import (
    CartesianTrajectory,
    LineTrajectory,
    QuinticScaling,
    TrapezoidalScaling,
)

from .helpers import assert_derivatives_match, random_pose, smooth_times

# Rotation angles that stress the log map: none, near identity, ordinary, near π.
ANGLES = [0.0, 1e-7, 0.8, 2.0, np.pi - 1e-3]


def make_lines(seed: int = 7) -> list[LineTrajectory]:
    rng = np.random.default_rng(seed)
    lines = []
    for angle in ANGLES:
        start, goal = random_pose(rng), random_pose(rng)
        goal = pin.SE3(
            start.rotation @ pin.exp3(angle * np.array([0.6, 0.0, 0.8])), goal.translation
        )
        lines.append(LineTrajectory(start, goal, QuinticScaling(1.5), t_start=0.25))
        lines.append(LineTrajectory(start, goal, TrapezoidalScaling(2.0)))
    return lines


LINES = make_lines()


def ids(line: LineTrajectory) -> str:
    return f"{type(line.scaling).__name__}-angle{line.rotation_angle:.3g}"


def path_parameter(line: LineTrajectory, t: float) -> float:
    return line.scaling.evaluate(t - line.t_start)[0]


def kinks(line: LineTrajectory) -> tuple[float, ...]:
    if isinstance(line.scaling, TrapezoidalScaling):
        b = line.scaling.blend_time
        return (line.t_start + b, line.duration - b)
    return ()


@pytest.mark.parametrize("line", LINES, ids=ids)
def test_position_stays_on_the_segment(line):
    p0, p1 = line.start.translation, line.goal.translation
    direction = (p1 - p0) / np.linalg.norm(p1 - p0)
    for t in np.linspace(line.t_start - 0.1, line.duration + 0.1, 2001):
        offset = line.sample(t).pose.translation - p0
        along = offset @ direction
        # 1e-9 m is the bar; the error is ε·|p| ≈ 1e-16 m.
        assert np.linalg.norm(offset - along * direction) < 1e-9
        assert along / np.linalg.norm(p1 - p0) == pytest.approx(path_parameter(line, t), abs=1e-12)


@pytest.mark.parametrize("line", LINES, ids=ids)
def test_orientation_follows_the_geodesic(line):
    """The rotation from the start is s·θ_total about one constant axis (body and world)."""
    R0, R1 = line.start.rotation, line.goal.rotation
    phi = pin.log3(R0.T @ R1)
    assert np.linalg.norm(phi) == pytest.approx(line.rotation_angle, abs=1e-15)
    for t in np.linspace(line.t_start, line.duration, 301):
        s = path_parameter(line, t)
        R = line.sample(t).pose.rotation
        # log3 is accurate to ~1e-15 away from π; at π − 1e-3 its conditioning costs ~1e-12.
        np.testing.assert_allclose(pin.log3(R0.T @ R), s * phi, atol=1e-10)
        np.testing.assert_allclose(pin.log3(R @ R0.T), s * (R0 @ phi), atol=1e-10)


@pytest.mark.parametrize("line", LINES, ids=ids)
def test_orientation_matches_quaternion_slerp(line):
    """A second implementation: Eigen's quaternion SLERP gives the same rotations."""
    q0 = pin.Quaternion(line.start.rotation)
    q1 = pin.Quaternion(line.goal.rotation)
    for t in np.linspace(line.t_start, line.duration, 51):
        expected = q0.slerp(path_parameter(line, t), q1).matrix()
        np.testing.assert_allclose(line.sample(t).pose.rotation, expected, atol=1e-9)


@pytest.mark.parametrize("line", LINES, ids=ids)
def test_twist_and_acceleration_match_finite_differences(line):
    times = line.t_start + smooth_times(line.scaling.duration)
    times = np.array([t for t in times if all(abs(t - k) > 1e-4 for k in kinks(line))])
    assert_derivatives_match(line, times)


@pytest.mark.parametrize("line", LINES, ids=ids)
def test_boundaries_are_exact_and_at_rest(line):
    for t in (line.t_start - 1.0, line.t_start):
        reference = line.sample(t)
        assert reference.t == t
        np.testing.assert_array_equal(reference.pose.homogeneous, line.start.homogeneous)
        np.testing.assert_array_equal(reference.twist, np.zeros(6))
        np.testing.assert_array_equal(reference.acceleration, np.zeros(6))
    for t in (line.duration, line.duration + 1.0):
        reference = line.sample(t)
        # exp(log(R₀ᵀR₁)) reproduces R₁ to round-off; the translation is exact.
        np.testing.assert_allclose(reference.pose.rotation, line.goal.rotation, atol=1e-12)
        np.testing.assert_array_equal(reference.pose.translation, line.goal.translation)
        np.testing.assert_array_equal(reference.twist, np.zeros(6))
        np.testing.assert_array_equal(reference.acceleration, np.zeros(6))


def test_is_a_cartesian_trajectory():
    line = LINES[0]
    assert isinstance(line, CartesianTrajectory)
    assert line.duration == pytest.approx(1.75)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    angle=st.one_of(st.floats(0.0, 1e-6), st.floats(0.0, np.pi - 1e-2), st.just(np.pi - 1e-2)),
)
def test_property_twist_is_consistent_with_the_pose(seed, angle):
    """Any pair of poses, including near-identity and near-half-turn rotations."""
    rng = np.random.default_rng(seed)
    start = random_pose(rng)
    goal = pin.SE3(
        start.rotation @ pin.exp3(angle * np.array([0.0, 0.6, 0.8])),
        start.translation + rng.uniform(-1, 1, 3),
    )
    line = LineTrajectory(start, goal, QuinticScaling(1.0))
    assert line.rotation_angle == pytest.approx(angle, abs=1e-9)
    assert_derivatives_match(line, np.array([0.2, 0.5, 0.77]))


def test_bad_arguments():
    good = pin.SE3.Identity()
    with pytest.raises(ValueError, match=r"start must be a pinocchio\.SE3"):
        LineTrajectory(np.eye(4), good, QuinticScaling(1.0))
    not_a_rotation = pin.SE3(np.diag([1.0, 1.0, 2.0]), np.zeros(3))
    with pytest.raises(ValueError, match=r"goal\.rotation is not a rotation matrix"):
        LineTrajectory(good, not_a_rotation, QuinticScaling(1.0))
    with pytest.raises(ValueError, match="non-finite translation"):
        LineTrajectory(good, pin.SE3(np.eye(3), np.array([0.0, np.nan, 0.0])), QuinticScaling(1.0))
    with pytest.raises(ValueError, match="scaling must be a TimeScaling"):
        LineTrajectory(good, good, 1.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="t_start must be a finite time"):
        LineTrajectory(good, good, QuinticScaling(1.0), t_start=np.inf)
