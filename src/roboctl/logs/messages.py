"""The ROS 2 messages of a run log, built once for every ROS format (MCAP and rosbag2).

One place names the topics and fills the messages; the writers only store the bytes. Each
message is serialised to CDR once, by the ``rosbags`` typestore of ROS 2 Humble (the message
definitions are identical in Humble, Iron and Jazzy), so the MCAP file and the rosbag2 folder
carry byte-identical messages.

Topics (every stamp is the tick time ``log.t`` [s] as ``sec`` + ``nanosec``; frame ``world``):

* ``/joint_states`` (``sensor_msgs/msg/JointState``): ``q_measured`` [rad], ``v_measured``
  [rad/s], and as effort the applied torque ``tau_applied`` [N·m].
* ``/joint_states/estimated``: ``q_estimated``, ``v_estimated`` (no effort).
* ``/joint_states/reference``: ``q_ref``, ``v_ref`` (no effort).
* ``/joint_states/true``: ``q``, ``v``, the simulator's truth (no effort).
* ``/wrench`` (``geometry_msgs/msg/WrenchStamped``): the F/T reading ``wrench_measured``
  [N, N·m], only when the run had a sensor (not all NaN).
* ``/wrench/true`` (``geometry_msgs/msg/WrenchStamped``): ``wrench`` [N, N·m].
* ``/tool_pose`` (``geometry_msgs/msg/PoseStamped``): the tool frame's pose [m] from
  ``model.frame_pose(q, tool_frame)``; only with a model.
* ``/tool_pose/target`` (``geometry_msgs/msg/PoseStamped``): ``task_position_ref`` [m] and
  ``task_rotation_ref``, on the ticks where the position is not NaN.
* ``/tf`` (``tf2_msgs/msg/TFMessage``): every link frame and the tool frame, parent ``world``;
  only with a model.
* ``/torque`` (``std_msgs/msg/Float64MultiArray``): ``tau_applied`` [N·m], one entry per joint
  (one layout dimension labelled ``joints``).
* ``/torque/commanded`` (``std_msgs/msg/Float64MultiArray``): ``tau`` [N·m].
* ``/compute_time`` (``std_msgs/msg/Float64``): ``compute_time`` [s].

Both wrenches are expressed in world axes at the tool origin (as the RunLog holds them), so
their frame is ``world``. A target without an orientation (a position-only task) carries the
identity quaternion. Float64MultiArray has no header: its time is the message's log time.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
import pinocchio as pin
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from roboctl.errors import RoboctlError
from roboctl.models.robot_model import RobotModel
from roboctl.runtime.run_log import RunLog
from roboctl.types import FloatArray

WORLD_FRAME = "world"

JOINT_STATE = "sensor_msgs/msg/JointState"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"
FLOAT64 = "std_msgs/msg/Float64"

#: Keys of ``RunLog.metadata`` copied one by one into the file metadata (the whole metadata is
#: also stored, JSON-encoded, under ``run_metadata``).
METADATA_KEYS = (
    "robot",
    "joint_names",
    "controller",
    "gains",
    "scenario",
    "roboctl_version",
    "tool_frame",
)


@cache
def typestore() -> Typestore:
    """The ROS 2 Humble message types (no ROS installation needed)."""
    return get_typestore(Stores.ROS2_HUMBLE)


def message_definition(msgtype: str) -> str:
    """The ``ros2msg`` text definition of ``msgtype``, with its dependencies appended."""
    text, _ = typestore().generate_msgdef(msgtype, ros_version=2)
    return text


def stamp_ns(t: float) -> int:
    """Tick time ``t`` [s] as integer nanoseconds, rounded to the nearest nanosecond."""
    return round(t * 1e9)


class LogExportError(RoboctlError, ValueError):
    """A run log that cannot be exported as asked (bad decimation, wrong path kind, ...)."""


@dataclass(frozen=True)
class Topic:
    """One topic of the export.

    Attributes:
        name: Topic name (``/joint_states``).
        msgtype: ROS 2 message type (``sensor_msgs/msg/JointState``).
        ticks: Indices of the log ticks that carry a message on this topic.
    """

    name: str
    msgtype: str
    ticks: tuple[int, ...]


@dataclass(frozen=True)
class _Builder:
    topic: Topic
    build: Callable[[int, Any], Any]


def joint_names(log: RunLog, model: RobotModel | None) -> list[str]:
    """Joint names: ``log.metadata["joint_names"]``, else the model's, else ``joint1…n``."""
    n = log.q.shape[1] if log.q.ndim == 2 else 0
    names = log.metadata.get("joint_names")
    if names is None and model is not None and len(model.joint_names) == n:
        names = list(model.joint_names)
    if names is None:
        names = [f"joint{i + 1}" for i in range(n)]
    names = [str(name) for name in names]
    if len(names) != n:
        raise LogExportError(
            f"the log has {n} joints but its metadata names {len(names)}: {names}; "
            "fix metadata['joint_names']"
        )
    return names


def file_metadata(log: RunLog) -> dict[str, str]:
    """The run's metadata as string pairs (JSON-encoded where not already a string)."""
    out: dict[str, str] = {}
    for key in METADATA_KEYS:
        value = log.metadata.get(key)
        if value is None:
            continue
        out[key] = value if isinstance(value, str) else json.dumps(value)
    out["run_metadata"] = json.dumps(log.metadata)
    out["ticks"] = str(log.steps)
    return out


def _quaternion(rotation: FloatArray) -> tuple[float, float, float, float]:
    quat = pin.Quaternion(np.ascontiguousarray(rotation))
    return float(quat.x), float(quat.y), float(quat.z), float(quat.w)


class MessagePlan:
    """The topics of one log and, tick by tick, their serialised messages.

    Args:
        log: The run log.
        model: The robot model, for the tool pose and the link frames (``/tool_pose``, ``/tf``).
        decimation: Keep every ``decimation``-th tick (1: every tick).

    Raises:
        LogExportError: For a decimation below 1, or joint names or a model that do not fit
            the log.
    """

    def __init__(self, log: RunLog, model: RobotModel | None = None, decimation: int = 1) -> None:
        if isinstance(decimation, bool) or not isinstance(decimation, int) or decimation < 1:
            raise LogExportError(
                f"decimation must be an integer >= 1 (1 keeps every tick), got {decimation!r}"
            )
        n = log.q.shape[1] if log.q.ndim == 2 else 0
        if model is not None and model.dof != n:
            raise LogExportError(
                f"the model has {model.dof} joints but the log has {n}: "
                "pass the model of the robot that made the run (or none)"
            )
        self.log = log
        self.model = model
        self.decimation = decimation
        self.joint_names = joint_names(log, model)
        self.ticks = tuple(range(0, log.steps, decimation))
        self.metadata = file_metadata(log)
        store = typestore()
        self._types = store.types
        self._serialize = store.serialize_cdr
        self._builders = self._make_builders()

    @property
    def topics(self) -> list[Topic]:
        """The topics this log fills, in a fixed order."""
        return [b.topic for b in self._builders]

    # -- message pieces ------------------------------------------------------------------------

    def _header(self, k: int, frame_id: str = "") -> Any:
        ns = stamp_ns(float(self.log.t[k]))
        sec, nanosec = divmod(ns, 1_000_000_000)
        types = self._types
        return types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
            frame_id=frame_id,
        )

    def _joint_state(self, q: FloatArray, v: FloatArray, effort: FloatArray | None) -> Any:
        empty = np.empty(0)
        names = self.joint_names

        def build(k: int, _: Any) -> Any:
            return self._types[JOINT_STATE](
                header=self._header(k),
                name=names,
                position=np.array(q[k], dtype=np.float64),
                velocity=np.array(v[k], dtype=np.float64),
                effort=empty if effort is None else np.array(effort[k], dtype=np.float64),
            )

        return build

    def _wrench(self, series: FloatArray) -> Callable[[int, Any], Any]:
        types = self._types
        vector3 = types["geometry_msgs/msg/Vector3"]

        def build(k: int, _: Any) -> Any:
            w = series[k]
            return types[WRENCH_STAMPED](
                header=self._header(k, WORLD_FRAME),
                wrench=types["geometry_msgs/msg/Wrench"](
                    force=vector3(x=float(w[0]), y=float(w[1]), z=float(w[2])),
                    torque=vector3(x=float(w[3]), y=float(w[4]), z=float(w[5])),
                ),
            )

        return build

    def _pose(self, position: FloatArray, quat: tuple[float, float, float, float]) -> Any:
        types = self._types
        return types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](
                x=float(position[0]), y=float(position[1]), z=float(position[2])
            ),
            orientation=types["geometry_msgs/msg/Quaternion"](
                x=quat[0], y=quat[1], z=quat[2], w=quat[3]
            ),
        )

    def _array(self, series: FloatArray) -> Callable[[int, Any], Any]:
        types = self._types
        n = series.shape[1]
        layout = types["std_msgs/msg/MultiArrayLayout"](
            dim=[types["std_msgs/msg/MultiArrayDimension"](label="joints", size=n, stride=n)],
            data_offset=0,
        )

        def build(k: int, _: Any) -> Any:
            return types[FLOAT64_MULTI_ARRAY](
                layout=layout, data=np.array(series[k], dtype=np.float64)
            )

        return build

    # -- topics --------------------------------------------------------------------------------

    def _make_builders(self) -> list[_Builder]:
        log, types = self.log, self._types
        every = self.ticks
        builders: list[_Builder] = []

        def add(
            name: str, msgtype: str, build: Callable[[int, Any], Any], ticks: Sequence[int]
        ) -> None:
            builders.append(_Builder(Topic(name, msgtype, tuple(ticks)), build))

        add(
            "/joint_states",
            JOINT_STATE,
            self._joint_state(log.q_measured, log.v_measured, log.tau_applied),
            every,
        )
        add(
            "/joint_states/estimated",
            JOINT_STATE,
            self._joint_state(log.q_estimated, log.v_estimated, None),
            every,
        )
        add(
            "/joint_states/reference",
            JOINT_STATE,
            self._joint_state(log.q_ref, log.v_ref, None),
            every,
        )
        add("/joint_states/true", JOINT_STATE, self._joint_state(log.q, log.v, None), every)
        if not np.isnan(log.wrench_measured).all():
            add("/wrench", WRENCH_STAMPED, self._wrench(log.wrench_measured), every)
        add("/wrench/true", WRENCH_STAMPED, self._wrench(log.wrench), every)

        if self.model is not None:
            add("/tool_pose", POSE_STAMPED, self._tool_pose, every)
        target = [k for k in every if np.isfinite(log.task_position_ref[k]).all()]
        if target:
            add("/tool_pose/target", POSE_STAMPED, self._target_pose, target)
        if self.model is not None:
            add("/tf", TF_MESSAGE, self._tf, every)

        add("/torque", FLOAT64_MULTI_ARRAY, self._array(log.tau_applied), every)
        add("/torque/commanded", FLOAT64_MULTI_ARRAY, self._array(log.tau), every)

        def compute_time(k: int, _: Any) -> Any:
            return types[FLOAT64](data=float(log.compute_time[k]))

        add("/compute_time", FLOAT64, compute_time, every)
        return builders

    def _tool_pose(self, k: int, data: Any) -> Any:
        placement = data.oMf[self._tool_id]
        return self._types[POSE_STAMPED](
            header=self._header(k, WORLD_FRAME),
            pose=self._pose(placement.translation, _quaternion(placement.rotation)),
        )

    def _target_pose(self, k: int, _: Any) -> Any:
        rotation = self.log.task_rotation_ref[k]
        quat = (
            _quaternion(rotation.reshape(3, 3))
            if np.isfinite(rotation).all()
            else (0.0, 0.0, 0.0, 1.0)
        )
        return self._types[POSE_STAMPED](
            header=self._header(k, WORLD_FRAME),
            pose=self._pose(self.log.task_position_ref[k], quat),
        )

    def _tf(self, k: int, data: Any) -> Any:
        types = self._types
        vector3 = types["geometry_msgs/msg/Vector3"]
        header = self._header(k, WORLD_FRAME)
        transforms = []
        for fid, name in self._tf_frames:
            placement = data.oMf[fid]
            p = placement.translation
            x, y, z, w = _quaternion(placement.rotation)
            transforms.append(
                types["geometry_msgs/msg/TransformStamped"](
                    header=header,
                    child_frame_id=name,
                    transform=types["geometry_msgs/msg/Transform"](
                        translation=vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                        rotation=types["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
                    ),
                )
            )
        return types[TF_MESSAGE](transforms=transforms)

    # -- kinematics ----------------------------------------------------------------------------

    @property
    def tool_frame(self) -> str | None:
        """The frame ``/tool_pose`` reports: ``metadata["tool_frame"]`` if the model has it."""
        if self.model is None:
            return None
        name = self.log.metadata.get("tool_frame")
        if isinstance(name, str) and name in self.model.frame_names:
            return name
        return self.model.tool_frame

    def _prepare_kinematics(self) -> Any:
        assert self.model is not None
        pin_model = self.model.pinocchio_model
        self._tool_id = self.model.frame_id(self.tool_frame or self.model.tool_frame)
        frames: list[tuple[int, str]] = []
        seen: set[str] = set()
        for fid, frame in enumerate(pin_model.frames):
            is_link = frame.type == pin.FrameType.BODY or fid == self._tool_id
            if is_link and frame.name not in (WORLD_FRAME, "universe") and frame.name not in seen:
                frames.append((fid, frame.name))
                seen.add(frame.name)
        self._tf_frames = frames
        return pin_model, pin_model.createData()

    def link_frames(self) -> list[str]:
        """Names of the frames ``/tf`` carries (empty without a model)."""
        if self.model is None:
            return []
        self._prepare_kinematics()
        return [name for _, name in self._tf_frames]

    # -- messages ------------------------------------------------------------------------------

    def messages(self) -> Iterator[tuple[Topic, int, bytes]]:
        """``(topic, stamp [ns], CDR bytes)`` for every message, tick by tick in time order."""
        kinematics = self._prepare_kinematics() if self.model is not None else None
        on_tick: list[tuple[_Builder, set[int] | None]] = [
            (b, None if b.topic.ticks == self.ticks else set(b.topic.ticks)) for b in self._builders
        ]
        q = self.log.q
        serialize = self._serialize
        for k in self.ticks:
            data = None
            if kinematics is not None:
                pin_model, data = kinematics
                pin.framesForwardKinematics(pin_model, data, np.array(q[k], dtype=np.float64))
            ns = stamp_ns(float(self.log.t[k]))
            for builder, ticks in on_tick:
                if ticks is not None and k not in ticks:
                    continue
                message = builder.build(k, data)
                yield builder.topic, ns, bytes(serialize(message, builder.topic.msgtype))


def metadata_from_strings(values: Mapping[str, str]) -> dict[str, Any]:
    """Inverse of the file metadata: the run's metadata dict from ``run_metadata``."""
    return dict(json.loads(values["run_metadata"])) if "run_metadata" in values else {}
