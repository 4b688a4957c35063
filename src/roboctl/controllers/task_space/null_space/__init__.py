"""Null-space tasks for redundant arms: secondary objectives as joint torques ``τ₀`` that the
operational-space controller projects so they never disturb the tool."""

from roboctl.controllers.task_space.null_space.capsule import (
    PANDA_CAPSULES,
    Capsule,
    segment_closest_points,
)
from roboctl.controllers.task_space.null_space.joint_limit_avoidance import JointLimitAvoidance
from roboctl.controllers.task_space.null_space.null_space_task import NullSpaceTask
from roboctl.controllers.task_space.null_space.posture import PostureTask
from roboctl.controllers.task_space.null_space.self_collision_avoidance import (
    CapsuleDistances,
    SelfCollisionAvoidance,
)
from roboctl.controllers.task_space.null_space.singularity_avoidance import SingularityAvoidance

__all__ = [
    "PANDA_CAPSULES",
    "Capsule",
    "CapsuleDistances",
    "JointLimitAvoidance",
    "NullSpaceTask",
    "PostureTask",
    "SelfCollisionAvoidance",
    "SingularityAvoidance",
    "segment_closest_points",
]
