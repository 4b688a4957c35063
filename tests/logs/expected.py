"""What each topic must carry, computed from the RunLog (and the model) independently of the
writer, and the check of decoded messages against it. Decoded messages from
``mcap_ros2`` and from ``rosbags`` have the same field names, so one check serves both."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from roboctl.models.robot_model import RobotModel
from roboctl.runtime.run_log import RunLog

# Orientations travel as quaternions: the matrix rebuilt from the decoded quaternion differs from
# the logged one by the rounding of the matrix→quaternion→matrix conversion, a few 1e-16.
ROTATION_TOL = 1e-12

JOINT_TOPICS = {
    "/joint_states": ("q_measured", "v_measured", "tau_applied"),
    "/joint_states/estimated": ("q_estimated", "v_estimated", None),
    "/joint_states/reference": ("q_ref", "v_ref", None),
    "/joint_states/true": ("q", "v", None),
}


def expected_topics(
    log: RunLog, model: RobotModel | None, decimation: int = 1
) -> dict[str, list[int]]:
    """Topic → the log ticks it must carry."""
    ticks = list(range(0, log.steps, decimation))
    topics = dict.fromkeys(JOINT_TOPICS, ticks)
    if not np.isnan(log.wrench_measured).all():
        topics["/wrench"] = ticks
    topics["/wrench/true"] = ticks
    if model is not None:
        topics["/tool_pose"] = ticks
        topics["/tf"] = ticks
    target = [k for k in ticks if np.isfinite(log.task_position_ref[k]).all()]
    if target:
        topics["/tool_pose/target"] = target
    topics["/torque"] = ticks
    topics["/torque/commanded"] = ticks
    topics["/compute_time"] = ticks
    return topics


def stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _rotation(q: Any) -> np.ndarray:
    quat = pin.Quaternion(float(q.w), float(q.x), float(q.y), float(q.z))
    return np.array(quat.toRotationMatrix())


def _check_pose(pose: Any, position: np.ndarray, rotation: np.ndarray) -> None:
    p = pose.position
    np.testing.assert_array_equal([p.x, p.y, p.z], position)
    np.testing.assert_allclose(_rotation(pose.orientation), rotation, rtol=0, atol=ROTATION_TOL)


def check_message(
    topic: str, message: Any, k: int, log: RunLog, model: RobotModel | None, names: list[str]
) -> None:
    """The decoded ``message`` of ``topic`` equals the log's tick ``k``.

    Values copied from the log are float64 end to end (CDR float64), so they must be equal
    exactly; only orientations (quaternions) are compared to ``ROTATION_TOL``.
    """
    if hasattr(message, "header"):
        # The stamp is the tick time rounded to the nanosecond: within 1 ns of log.t.
        assert abs(stamp_ns(message.header) - log.t[k] * 1e9) <= 1.0
    if topic in JOINT_TOPICS:
        q_name, v_name, effort_name = JOINT_TOPICS[topic]
        assert list(message.name) == names
        np.testing.assert_array_equal(message.position, getattr(log, q_name)[k])
        np.testing.assert_array_equal(message.velocity, getattr(log, v_name)[k])
        effort = [] if effort_name is None else getattr(log, effort_name)[k]
        np.testing.assert_array_equal(message.effort, effort)
    elif topic in ("/wrench", "/wrench/true"):
        w = message.wrench
        values = [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]
        series = log.wrench_measured if topic == "/wrench" else log.wrench
        np.testing.assert_array_equal(values, series[k])
        assert message.header.frame_id == "world"
    elif topic == "/tool_pose":
        assert model is not None
        pose = model.frame_pose(log.q[k], model.tool_frame)
        _check_pose(message.pose, pose.translation, pose.rotation)
        assert message.header.frame_id == "world"
    elif topic == "/tool_pose/target":
        _check_pose(message.pose, log.task_position_ref[k], log.task_rotation_ref[k].reshape(3, 3))
    elif topic == "/tf":
        assert model is not None
        children = [tf.child_frame_id for tf in message.transforms]
        assert model.tool_frame in children
        assert len(children) == len(set(children)) >= 2
        for tf in message.transforms:
            assert tf.header.frame_id == "world"
            assert stamp_ns(tf.header) == stamp_ns(message.transforms[0].header)
            pose = model.frame_pose(log.q[k], tf.child_frame_id)
            t = tf.transform.translation
            np.testing.assert_allclose([t.x, t.y, t.z], pose.translation, rtol=0, atol=0)
            np.testing.assert_allclose(
                _rotation(tf.transform.rotation), pose.rotation, rtol=0, atol=ROTATION_TOL
            )
    elif topic in ("/torque", "/torque/commanded"):
        series = log.tau_applied if topic == "/torque" else log.tau
        np.testing.assert_array_equal(message.data, series[k])
        assert message.layout.dim[0].label == "joints"
        assert message.layout.dim[0].size == len(names)
    elif topic == "/compute_time":
        assert message.data == log.compute_time[k]
    else:
        raise AssertionError(f"unexpected topic {topic}")
