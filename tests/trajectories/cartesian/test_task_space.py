"""TaskSpaceTrajectory: a Cartesian trajectory sampled as a TaskReference, with the posture
and, for contact tasks, the desired wrench and the surface normal."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.capability import Capability
from roboctl.errors import NonFiniteValue
from roboctl.trajectories.cartesian import LineTrajectory, QuinticScaling
from roboctl.trajectories.task_space import PoseHold, TaskSpaceTrajectory
from roboctl.types import TaskReference

from .helpers import random_pose

POSTURE = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])  # [rad]


def line(seed: int = 3) -> LineTrajectory:
    rng = np.random.default_rng(seed)
    return LineTrajectory(random_pose(rng), random_pose(rng), QuinticScaling(1.0), t_start=0.2)


def test_samples_carry_the_tool_motion_and_the_posture():
    cartesian = line()
    trajectory = TaskSpaceTrajectory(cartesian, POSTURE)
    assert trajectory.provides == Capability.TASK_REFERENCE
    assert trajectory.dof == 7
    assert trajectory.duration == cartesian.duration
    for t in (0.0, 0.5, 0.9, 2.0):
        sample, tool = trajectory.sample(t), cartesian.sample(t)
        assert isinstance(sample, TaskReference)
        assert sample.t == t
        np.testing.assert_array_equal(sample.pose.homogeneous, tool.pose.homogeneous)
        np.testing.assert_array_equal(sample.twist, tool.twist)
        np.testing.assert_array_equal(sample.acceleration, tool.acceleration)
        np.testing.assert_array_equal(sample.posture, POSTURE)
        assert sample.wrench is None
        assert sample.normal is None
        assert sample.target_force is None  # free space


def test_the_contact_target_is_constant_and_the_normal_normalised():
    # A tilted normal given unnormalised (length 5): the samples carry the unit normal, the
    # wrench as given, and the normal force wrench · n = 6·0.6 + 8·0.8 = 10 N (to round-off).
    trajectory = TaskSpaceTrajectory(
        PoseHold(random_pose(np.random.default_rng(1))), POSTURE,
        wrench=[6.0, 0.0, 8.0, 0.1, 0.0, 0.0], normal=[3.0, 0.0, 4.0],
    )  # fmt: skip
    first, later = trajectory.sample(0.0), trajectory.sample(7.0)
    np.testing.assert_allclose(first.normal, [0.6, 0.0, 0.8], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(first.wrench, [6.0, 0.0, 8.0, 0.1, 0.0, 0.0])
    assert first.target_force == pytest.approx(10.0, rel=1e-12)
    # Shared, read-only arrays: every sample is the same value, and nobody can change it.
    assert later.normal is first.normal
    assert later.wrench is first.wrench
    assert later.posture is first.posture
    for array in (first.normal, first.wrench, first.posture):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0


def test_the_inputs_are_copied():
    posture, wrench = POSTURE.copy(), np.array([0.0, 0.0, 10.0, 0.0, 0.0, 0.0])
    trajectory = TaskSpaceTrajectory(PoseHold(random_pose(np.random.default_rng(2))), posture,
                                     wrench=wrench, normal=[0.0, 0.0, 1.0])  # fmt: skip
    posture[:] = 0.0
    wrench[:] = 0.0
    np.testing.assert_array_equal(trajectory.sample(0.0).posture, POSTURE)
    assert trajectory.sample(0.0).target_force == 10.0


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        (
            {"wrench": [0.0, 0.0, 10.0]},
            ValueError,
            r"wrench must have shape \(6,\), got shape \(3,\)",
        ),
        ({"wrench": [0, 0, np.nan, 0, 0, 0]}, NonFiniteValue, "wrench has non-finite"),
        ({"wrench": "ten newtons"}, ValueError, "wrench must be 6 numbers"),
        ({"normal": [0.0, 1.0]}, ValueError, r"normal must have shape \(3,\)"),
        ({"normal": [0.0, 0.0, np.inf]}, NonFiniteValue, "normal has non-finite"),
        ({"normal": [0.0, 0.0, 0.0]}, ValueError, "normal must be a non-zero vector"),
        (
            {"wrench": [0, 0, -5.0, 0, 0, 0], "normal": [0, 0, 1]},
            ValueError,
            "a surface can only push",
        ),
    ],
)
def test_bad_contact_targets_are_one_line_errors(kwargs, error, match):
    with pytest.raises(error, match=match) as info:
        TaskSpaceTrajectory(line(), POSTURE, **kwargs)
    assert "\n" not in str(info.value)


def test_bad_posture_and_tool_motion_are_one_line_errors():
    with pytest.raises(ValueError, match="posture must be a joint vector") as info:
        TaskSpaceTrajectory(line(), np.zeros((2, 3)))
    assert "\n" not in str(info.value)
    with pytest.raises(NonFiniteValue, match="posture"):
        TaskSpaceTrajectory(line(), [0.0, np.nan])
    with pytest.raises(TypeError, match="cartesian must be a CartesianTrajectory"):
        TaskSpaceTrajectory(POSTURE, POSTURE)  # type: ignore[arg-type]
