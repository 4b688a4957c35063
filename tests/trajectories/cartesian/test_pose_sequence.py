"""PoseSequenceTrajectory: exact waypoints at rest, line + SLERP between them, C² overall."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from roboctl.trajectories.cartesian import (
    CartesianTrajectory,
    PoseSequenceTrajectory,
    TrapezoidalScaling,
)

from .helpers import assert_derivatives_match, random_pose

DURATIONS = [0.5, 1.0, 0.7]


@pytest.fixture
def poses() -> list[pin.SE3]:
    rng = np.random.default_rng(5)
    return [random_pose(rng) for _ in range(len(DURATIONS) + 1)]


@pytest.fixture
def sequence(poses) -> PoseSequenceTrajectory:
    return PoseSequenceTrajectory(poses, DURATIONS, t_start=0.2)


def test_waypoints_are_reached_at_rest_on_schedule(sequence, poses):
    times = sequence.waypoint_times
    np.testing.assert_allclose(times, 0.2 + np.concatenate([[0], np.cumsum(DURATIONS)]), atol=1e-15)
    assert sequence.duration == times[-1]
    for t, pose in zip(times, poses, strict=True):
        reference = sequence.sample(t)
        np.testing.assert_allclose(reference.pose.homogeneous, pose.homogeneous, atol=1e-12)
        # Waypoint times are sums of durations, so the local time may miss T by ~1e-16 s:
        # the twist is then ~|ṡ'|·1e-16, well below 1e-12.
        np.testing.assert_allclose(reference.twist, np.zeros(6), atol=1e-12)
        # Minimum-jerk segments also end with zero acceleration.
        np.testing.assert_allclose(reference.acceleration, np.zeros(6), atol=1e-12)
    np.testing.assert_allclose(sequence.sample(-5.0).pose.homogeneous, poses[0].homogeneous)
    np.testing.assert_allclose(
        sequence.sample(9.0).pose.homogeneous, poses[-1].homogeneous, atol=1e-12
    )


def test_each_segment_is_a_straight_line_between_its_waypoints(sequence, poses):
    times = sequence.waypoint_times
    for i in range(len(DURATIONS)):
        p0, p1 = poses[i].translation, poses[i + 1].translation
        direction = (p1 - p0) / np.linalg.norm(p1 - p0)
        for t in np.linspace(times[i], times[i + 1], 301):
            offset = sequence.sample(t).pose.translation - p0
            along = offset @ direction
            assert np.linalg.norm(offset - along * direction) < 1e-9  # the bar [m]
            assert -1e-12 <= along <= np.linalg.norm(p1 - p0) + 1e-12


def test_continuous_through_waypoints(sequence):
    """Pose, twist and acceleration agree just before and just after every inner waypoint."""
    eps = 1e-9  # [s]: pose moves ≲ |twist|·eps = 0; twist ≲ |acc|·eps = 0; acc ≲ jerk·eps ≲ 1e-7
    for t in sequence.waypoint_times[1:-1]:
        before, after = sequence.sample(t - eps), sequence.sample(t + eps)
        np.testing.assert_allclose(before.pose.homogeneous, after.pose.homogeneous, atol=1e-12)
        np.testing.assert_allclose(before.twist, after.twist, atol=1e-12)
        np.testing.assert_allclose(before.acceleration, after.acceleration, atol=1e-6)


def test_twist_and_acceleration_match_finite_differences(sequence):
    # Inside the segments only: at a waypoint the jerk jumps (the third derivative of a
    # quintic is non-zero at its ends), so a central difference of the twist across it is
    # off by ~h·Δjerk; continuity there is tested above.
    times = np.concatenate(
        [
            t0 + np.linspace(0.02, 0.98, 13) * (t1 - t0)
            for t0, t1 in zip(
                sequence.waypoint_times[:-1], sequence.waypoint_times[1:], strict=True
            )
        ]
    )
    assert_derivatives_match(sequence, times)


def test_custom_rest_to_rest_scaling(poses):
    sequence = PoseSequenceTrajectory(poses, DURATIONS, scaling=TrapezoidalScaling)
    for t, pose in zip(sequence.waypoint_times, poses, strict=True):
        reference = sequence.sample(t)
        np.testing.assert_allclose(reference.pose.homogeneous, pose.homogeneous, atol=1e-12)
        np.testing.assert_array_equal(reference.twist, np.zeros(6))
    assert isinstance(sequence.segments[1].scaling, TrapezoidalScaling)
    assert sequence.segments[1].scaling.duration == DURATIONS[1]


def test_is_a_cartesian_trajectory(sequence):
    assert isinstance(sequence, CartesianTrajectory)


def test_bad_arguments(poses):
    with pytest.raises(ValueError, match="at least two poses"):
        PoseSequenceTrajectory(poses[:1], [])
    with pytest.raises(ValueError, match=r"one value per segment \(3\), got 2"):
        PoseSequenceTrajectory(poses, [1.0, 1.0])
    with pytest.raises(ValueError, match=r"durations\[1\] must be a positive"):
        PoseSequenceTrajectory(poses, [1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match=r"poses\[2\] must be a pinocchio"):
        PoseSequenceTrajectory([poses[0], poses[1], np.eye(4)], [1.0, 1.0])
