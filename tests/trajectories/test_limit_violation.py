"""TrajectoryLimitViolation and what every joint trajectory promises the Trajectory protocol."""

from __future__ import annotations

import math

import numpy as np
import pytest

from roboctl.errors import DimensionMismatch, RoboctlError, TrajectoryLimitViolation
from roboctl.models import load_robot
from roboctl.trajectories.cubic import CubicTrajectory
from roboctl.trajectories.fourier import FourierTrajectory
from roboctl.trajectories.minimum_jerk import MinimumJerkTrajectory
from roboctl.trajectories.quintic import QuinticTrajectory
from roboctl.trajectories.sinusoid import SinusoidTrajectory
from roboctl.trajectories.spline import SplineTrajectory
from roboctl.trajectories.trajectory import Trajectory
from roboctl.trajectories.trapezoidal import TrapezoidalTrajectory


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def test_message_names_the_joint_the_limit_and_the_time(panda):
    # Joint 3 alone moves Δ in T: its speed peaks at 1.875 Δ / T = 2.41 rad/s at T/2 = 0.734 s.
    T = 1.468
    delta = 2.41 * T / 1.875
    start = panda.home.copy()
    start[3] = -2.5
    goal = start.copy()
    goal[3] += delta
    with pytest.raises(TrajectoryLimitViolation) as caught:
        QuinticTrajectory(start, goal, T, limits=panda.limits)
    assert str(caught.value) == (
        "joint index 3 velocity 2.41 rad/s exceeds its limit ±2.175 rad/s at t=0.734 s; "
        "lengthen the duration or lower the boundary velocities/accelerations"
    )
    error = caught.value
    assert (error.joint, error.quantity, error.limit) == (3, "velocity", 2.175)
    assert error.value == pytest.approx(2.41)
    assert error.t == pytest.approx(0.734)
    assert isinstance(error, RoboctlError)
    assert isinstance(error, ValueError)


def test_position_and_acceleration_messages(panda):
    start = panda.home.copy()
    goal = start.copy()
    goal[3] = -3.2  # below joint 3's lower limit −3.0718 rad, reached at the end (t = 2 s)
    with pytest.raises(
        TrajectoryLimitViolation,
        match=(
            r"^joint index 3 position -3\.2 rad is below its lower limit -3\.0718 rad "
            r"at t=2\.000 s; keep the positions inside"
        ),
    ):
        MinimumJerkTrajectory(start, goal, 2.0, limits=panda.limits)
    goal = start.copy()
    goal[5] += 0.4  # 0.4 rad in 0.35 s: (10/√3)·0.4/0.35² = 18.9 rad/s² < 20, speed 2.14 < 2.61
    MinimumJerkTrajectory(start, goal, 0.35, limits=panda.limits)
    with pytest.raises(
        TrajectoryLimitViolation,
        match=(
            r"^joint index 5 acceleration 2[0-9.]+ rad/s² exceeds its limit ±20 rad/s² "
            r"at t=0\.07[0-9] s"
        ),
    ):
        MinimumJerkTrajectory(start, goal, 0.33, limits=panda.limits)


def test_limits_for_another_robot_are_a_dimension_error(panda):
    with pytest.raises(DimensionMismatch, match="limits"):
        SinusoidTrajectory(np.zeros(3), 0.1, 1.0, limits=panda.limits)
    with pytest.raises(DimensionMismatch, match="limits"):
        FourierTrajectory(np.zeros(3), np.ones((3, 2)), np.ones((3, 2)), 0.1, limits=panda.limits)


def all_trajectories(panda):
    home, L = panda.home, panda.limits
    goal = home + 0.3
    return {
        "cubic": CubicTrajectory(home, goal, 2.0, 0.5, limits=L),
        "quintic": QuinticTrajectory(home, goal, 2.0, 0.5, limits=L),
        "minimum_jerk": MinimumJerkTrajectory.within_limits(home, goal, L, 0.5),
        "trapezoidal": TrapezoidalTrajectory.within_limits(home, goal, L, 0.5),
        "spline": SplineTrajectory([0.5, 1.5, 2.5], [home, home + 0.2, goal], limits=L),
        "sinusoid": SinusoidTrajectory(home, 0.1, 0.5, limits=L),
        "fourier": FourierTrajectory.random_within_limits(L, 4, 0.2, 0),
    }


@pytest.mark.parametrize("name", list(all_trajectories(load_robot("panda"))))
def test_every_trajectory_meets_the_protocol(name, panda):
    trajectory = all_trajectories(panda)[name]
    assert isinstance(trajectory, Trajectory)
    assert trajectory.dof == 7
    ref = trajectory.sample(1.0)
    assert ref.t == 1.0
    for array in (ref.q, ref.v, ref.a):
        assert array.shape == (7,)
        assert array.dtype == np.float64
    if math.isinf(trajectory.duration):
        return  # periodic: no hold
    # Before the start the first pose is held at rest, after the end the last one.
    before, first = trajectory.sample(-10.0), trajectory.sample(0.5)
    after, last = (
        trajectory.sample(trajectory.duration + 10.0),
        trajectory.sample(trajectory.duration),
    )
    np.testing.assert_allclose(before.q, first.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(after.q, last.q, rtol=0, atol=1e-12)
    for held in (before, after):
        np.testing.assert_array_equal(held.v, 0.0)
        np.testing.assert_array_equal(held.a, 0.0)
