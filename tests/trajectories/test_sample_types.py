"""Every sample of a joint trajectory has one array type, at rest and in motion.

The laws' compiled kernels (roboctl._numba) compile once per argument type: a trajectory whose
held samples were read-only and whose moving ones were not made a law compile again the
moment the motion ended, mid-run (a tick stalled by up to a quarter of a second).
"""

from __future__ import annotations

import numba
import pytest

from roboctl.experiments.scenario import JointTrajectoryKind
from roboctl.experiments.setup import joint_trajectory
from roboctl.models import load_robot


@pytest.mark.parametrize("kind", list(JointTrajectoryKind))
def test_samples_in_motion_and_at_rest_share_one_array_type(kind: JointTrajectoryKind) -> None:
    model = load_robot("planar2")
    duration = 2.0
    trajectory = joint_trajectory(kind, model, duration)
    # Before the start (a hold), in the motion, at its end, and long after (a hold again).
    times = (-0.5, 0.01, 0.3 * duration, 0.5 * duration, duration, 10.0 * duration)
    types = {
        (name, numba.typeof(getattr(trajectory.sample(t), name)))
        for t in times
        for name in ("q", "v", "a")
    }
    assert len(types) == 3, sorted(map(str, types))
