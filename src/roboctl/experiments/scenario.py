"""Scenario files: one TOML file describes a whole run.

A scenario names the robot, the plant and its perturbations, the sensors, the contact
environment, the reference (a joint trajectory or a task-space task), the estimator, the
controller with its gains and rate, the duration and the seed. Every flag of ``roboctl run``
maps to one field (see :data:`CLI_FIELDS`). Validation reports one line per problem with the
field's path, what was expected and, for a misspelt key, the closest valid name; unknown keys
are errors, never ignored.

Example::

    robot = "panda"
    duration = 5.0

    [plant]
    payload_kg = 2.0

    [controller]
    name = "adaptive"
"""

from __future__ import annotations

import dataclasses
import difflib
import enum
import math
import sys
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import tomli_w

from roboctl.errors import RoboctlError

if TYPE_CHECKING:
    # Not imported at run time: the command line reads this module's fields to build its
    # flags, and must not pay for NumPy to answer --help.
    from roboctl.plants.sensors import JointSensors
    from roboctl.runtime.run_log import RunLog

if typing.TYPE_CHECKING:
    from roboctl.experiments.setup import Setup
    from roboctl.models.description import RobotDescription

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


class VelocityEstimatorKind(enum.Enum):
    """Which joint-velocity estimator sits between the encoders and the controller."""

    NONE = "none"
    FINITE_DIFFERENCE = "finite_difference"
    BUTTERWORTH = "butterworth"
    KALMAN = "kalman"


class JointTrajectoryKind(enum.Enum):
    """Which joint-space reference a run follows (all from ``home`` toward the default
    target; see :func:`roboctl.experiments.setup.joint_trajectory`).

    ``minjerk`` is an alias of ``quintic``: the rest-to-rest minimum-jerk profile *is* the
    quintic with zero boundary velocity and acceleration (Flash & Hogan), so both names give
    the same run; a scenario that says ``minjerk`` reads back as ``quintic``. ``step`` holds
    the target from t = 0 while the arm starts at home: the classic step response (settling
    time, overshoot, ITAE), and what a gain tuning against a step specification runs.
    """

    QUINTIC = "quintic"
    MINJERK = "quintic"  # an alias (see the class docstring)
    TRAPEZOID = "trapezoid"
    SPLINE = "spline"
    SINE = "sine"
    FOURIER = "fourier"
    STEP = "step"

    @classmethod
    def _missing_(cls, value: object) -> JointTrajectoryKind | None:
        return cls.QUINTIC if value == "minjerk" else None


class PlantKind(enum.Enum):
    """Which plant a run uses."""

    MUJOCO = "mujoco"
    RIGID_BODY = "rigid"


class TaskKind(enum.Enum):
    """Which task-space task a run performs (see
    :func:`roboctl.experiments.setup.task_trajectory`)."""

    LINE = "line"
    CIRCLE = "circle"
    PRESS = "press"


class TaskAxesKind(enum.Enum):
    """Which task coordinates a task-space law controls (see
    :class:`roboctl.controllers.task_space.TaskAxes`)."""

    AUTO = "auto"
    FULL = "full"
    POSITION = "position"


class ScenarioError(RoboctlError, ValueError):
    """A scenario that cannot be run; one line per problem, each naming its field path.

    Attributes:
        problems: The individual one-line messages.
    """

    def __init__(self, problems: list[str]) -> None:
        self.problems = tuple(problems)
        super().__init__("\n".join(problems))


class CollisionKind(enum.Enum):
    """Collision geometry of a plant generated from a URDF (see
    :class:`roboctl.plants.mujoco_model.CollisionGeometry`)."""

    NONE = "none"
    MESHES = "meshes"


@dataclass(frozen=True, kw_only=True)
class RobotSettings:
    """The robot: a built-in one, a robot file, or a DH table, and how to load it.

    In a scenario file either ``robot = "panda"`` (a built-in name or a file path) or a
    ``[robot]`` table::

        [robot]
        file = "ur5_robot.urdf"
        package_paths = ["/opt/ros/humble/share"]
        locked_joints = { finger_joint = 0.0 }
        tool_frame = "tool0"
        home = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]

    Attributes:
        name: A built-in robot (``roboctl robots``), or the name of a file's or table's robot;
            a path here is read as ``file`` (the short form ``robot = "arm.urdf"``).
        file: MJCF (``.xml``) or URDF (``.urdf``) file; relative paths are relative to the
            scenario file.
        package_paths: Directories searched first for ``package://`` URIs.
        locked_joints: Joints held at a position [rad or m] and left to no law (grippers).
        tool_frame: The task frame (default: the file's tool, else its last link).
        tool_offset: Tool centre point [m] in the tool frame's axes (x, y, z); empty for none.
        home: Home posture [rad], one value per driven joint; empty for the default.
        dh: A DH table (see :meth:`roboctl.models.dh.DHTable.from_dict`) instead of a file.
        collision: Collision geometry of a URDF's plant: none, or its ``<collision>`` shapes.
    """

    name: str = "panda"
    file: str = ""
    package_paths: list[str] = field(default_factory=list)
    locked_joints: dict[str, float] = field(default_factory=dict)
    tool_frame: str = ""
    tool_offset: list[float] = field(default_factory=list)
    home: list[float] = field(default_factory=list)
    dh: dict[str, Any] = field(default_factory=dict)
    collision: CollisionKind = CollisionKind.NONE

    @classmethod
    def named(cls, text: str) -> RobotSettings:
        """The short form: a built-in name, or a file path."""
        if _looks_like_path(text):
            return cls(name=Path(text).stem, file=text)
        return cls(name=text)

    @property
    def short_form(self) -> str | None:
        """``robot = "…"`` when nothing but a name or a file is set, else ``None``."""
        short = self.file or self.name
        # Only where reading it back gives these settings (a file's robot is named after it).
        return short if RobotSettings.named(short) == self else None

    def problems(self, path: str) -> list[str]:
        """Shape problems (what needs the file is checked when the setup is built)."""
        problems = []
        if self.file and self.dh:
            problems.append(f"{path}dh: a robot is a file or a DH table, not both; remove one")
        if self.tool_offset and len(self.tool_offset) != 3:
            problems.append(
                f"{path}tool_offset: expected three numbers [m] (x, y, z), got {self.tool_offset}"
            )
        urdf = self.file.lower().endswith(".urdf") and not self.dh
        if self.package_paths and not (urdf and self.collision is CollisionKind.MESHES):
            problems.append(
                f"{path}package_paths: only a URDF's collision meshes (collision = 'meshes') "
                "are looked up in packages; remove it"
            )
        if self.collision is not CollisionKind.NONE and not urdf:
            problems.append(
                f"{path}collision: only a plant generated from a URDF takes its collision "
                "shapes (MJCF files keep their own geoms); remove it"
            )
        if self.locked_joints and not (self.file or self.dh):
            problems.append(
                f"{path}locked_joints: the built-in robots drive every joint; lock joints of "
                "a robot file (robot.file)"
            )
        if self.dh:
            from roboctl.models.dh import DHTable, DHTableError

            try:
                DHTable.from_dict(self.dh, f"{path}dh")
            except DHTableError as e:
                problems += list(e.problems)
        elif not self.file and Path(self.name).is_dir():
            problems.append(
                f"{path}name: {self.name!r} is a folder; give the robot's file inside it "
                "(.urdf or MJCF .xml) or a built-in name"
            )
        elif not self.file and self.name not in _builtin_names():
            from roboctl.errors import UnknownName

            unknown = UnknownName("robot", self.name, _builtin_names())
            problems.append(f"{path}name: {unknown}; or give a robot file or a DH table")
        return problems

    def description(self) -> RobotDescription:
        """The robot description these settings name.

        Raises:
            RobotDescriptionError: For a file or table that cannot be loaded as asked.
        """
        from roboctl.models.builtin import robot_description

        return robot_description(
            self.file or self.name,
            name=self.name,
            dh=self.dh or None,
            package_paths=self.package_paths,
            locked_joints=self.locked_joints,
            tool_frame=self.tool_frame or None,
            tool_offset=self.tool_offset or None,
            home=self.home or None,
        )


def _looks_like_path(text: str) -> bool:
    return any(c in text for c in "/\\") or text.lower().endswith((".xml", ".urdf"))


def _builtin_names() -> list[str]:
    from roboctl.models.catalog import BUILTIN_CATALOG

    return list(BUILTIN_CATALOG)


@dataclass(frozen=True, kw_only=True)
class PlantSettings:
    """The simulated robot and the model error it carries.

    Attributes:
        kind: ``mujoco`` (realistic) or ``rigid`` (the exact rigid-body model).
        timestep: Integration step [s].
        friction: Simulate the robot's published joint friction (and let the joint laws that
            compensate friction compensate it; a frictionless plant gets no compensation).
        mass_scale: Factor on every link mass and inertia, unknown to the controller.
        payload_kg: Point mass at the tool [kg], unknown to the controller.
        actuation_delay_ticks: Control ticks between a command and its effect.
    """

    kind: PlantKind = PlantKind.MUJOCO
    timestep: float = 1e-3
    friction: bool = True
    mass_scale: float = 1.0
    payload_kg: float = 0.0
    actuation_delay_ticks: int = 0

    def problems(self, path: str) -> list[str]:
        """Range problems of these settings."""
        return _positive(path, self, "timestep", "mass_scale") + _non_negative(
            path, self, "payload_kg", "actuation_delay_ticks"
        )


@dataclass(frozen=True, kw_only=True)
class SensorSettings:
    """How the robot's state and the tool wrench are measured.

    Attributes:
        encoder_counts: Encoder counts per joint revolution; 0 for ideal encoders.
        encoder_noise_rad: Position noise standard deviation [rad].
        velocity_noise_rad_s: Velocity-reading noise standard deviation [rad/s].
        ft_noise_n: Force-sensor noise standard deviation [N] (torques get a tenth, [N·m]).
    """

    encoder_counts: int = 0
    encoder_noise_rad: float = 0.0
    velocity_noise_rad_s: float = 0.0
    ft_noise_n: float = 0.0

    def problems(self, path: str) -> list[str]:
        """Range problems of these settings."""
        return _non_negative(
            path, self, "encoder_counts", "encoder_noise_rad", "velocity_noise_rad_s", "ft_noise_n"
        )

    def joint_sensors(self, seed: int) -> JointSensors:
        """The plant's joint sensor model."""
        from roboctl.plants.sensors import JointSensors

        resolution = 2 * math.pi / self.encoder_counts if self.encoder_counts else 0.0
        return JointSensors(
            encoder_resolution=resolution,
            position_noise_std=self.encoder_noise_rad,
            velocity_noise_std=self.velocity_noise_rad_s,
            seed=seed,
        )


@dataclass(frozen=True, kw_only=True)
class EnvironmentSettings:
    """The contact surface of contact tasks (a table under the tool).

    Attributes:
        stiffness_n_per_m: Surface stiffness [N/m].
        damping_n_s_per_m: Surface damping [N·s/m].
        friction: Coulomb coefficient [-].
    """

    stiffness_n_per_m: float = 5e4
    damping_n_s_per_m: float = 200.0
    friction: float = 0.3

    def problems(self, path: str) -> list[str]:
        """Range problems of these settings."""
        return _positive(path, self, "stiffness_n_per_m") + _non_negative(
            path, self, "damping_n_s_per_m", "friction"
        )


class NoTask(enum.Enum):
    """Marker for "no task-space task": the run follows a joint trajectory."""

    NONE = "none"


@dataclass(frozen=True, kw_only=True)
class ReferenceSettings:
    """What the robot should do.

    Attributes:
        trajectory: Joint-space reference (used when ``task`` is ``none``).
        task: ``none`` for joint motion, else a task-space task (``line``, ``circle``,
            ``press``).
        force_n: Target normal force of contact tasks [N].
    """

    trajectory: JointTrajectoryKind = JointTrajectoryKind.QUINTIC
    task: TaskKind | NoTask = NoTask.NONE
    force_n: float = 10.0

    def problems(self, path: str) -> list[str]:
        """Range problems of these settings."""
        return _non_negative(path, self, "force_n")


@dataclass(frozen=True, kw_only=True)
class EstimatorSettings:
    """The state estimator between the sensors and the controller.

    Attributes:
        velocity: Joint-velocity estimator from the encoders; ``none`` uses the plant's
            velocity reading.
    """

    velocity: VelocityEstimatorKind = VelocityEstimatorKind.NONE

    def problems(self, path: str) -> list[str]:
        """Range problems of these settings (none)."""
        del path
        return []


@dataclass(frozen=True, kw_only=True)
class ControllerSettings:
    """The control law.

    Attributes:
        name: Registered controller name (``roboctl.experiments.registry.CONTROLLERS``);
            empty for the default law of the reference (:data:`DEFAULT_JOINT_LAW` for joint
            motion, :data:`DEFAULT_TASK_LAW` for a task).
        control_period: Controller period [s], a multiple of the plant timestep.
        gains: Gain overrides by field name of the law's gain set: a number (applied to every
            joint) or a list with one value per joint.
        trials: Repetitions for a law that learns over trials (``ilc``); 1 otherwise.
        policy: Folder of a trained policy (``policy`` only; ``roboctl train --out``).
        task_axes: Task coordinates of a task-space law: the full pose, the tool position
            only, or ``auto`` (position only on arms with fewer than six joints).
    """

    name: str = ""
    control_period: float = 1e-3
    gains: dict[str, float | list[float] | list[list[float]]] = field(default_factory=dict)
    trials: int = 1
    policy: str = ""
    task_axes: TaskAxesKind = field(default_factory=lambda: TaskAxesKind.AUTO)

    def problems(self, path: str) -> list[str]:
        """Name and range problems of these settings."""
        from roboctl.experiments.law_catalog import LAWS

        problems = _positive(path, self, "control_period", "trials")
        if self.name and self.name not in LAWS:
            problems.append(_unknown(f"{path}name", self.name, list(LAWS), "controller"))
        return problems


#: Log formats a run can be written in besides its ``.npz`` (see ``roboctl.logs``).
LOG_FORMATS = ("mcap", "rosbag2", "csv")


@dataclass(frozen=True, kw_only=True)
class OutputSettings:
    """What a run writes besides its metrics, into the folder of ``roboctl run --out``.

    Attributes:
        video: Render an MP4 of the run from its logged states (after the run; headless).
        fps: Video frame rate [Hz].
        width: Video width [pixels], even (H.264).
        height: Video height [pixels], even.
        formats: Log formats to write besides the ``.npz``: ``mcap``, ``rosbag2``, ``csv``.
    """

    video: bool = False
    fps: float = 30.0
    width: int = 640
    height: int = 480
    formats: list[str] = field(default_factory=list)

    def problems(self, path: str) -> list[str]:
        """Range problems of these settings."""
        problems = _positive(path, self, "fps", "width", "height")
        for name in ("width", "height"):
            value = getattr(self, name)
            if value > 0 and value % 2:
                problems.append(f"{path}{name}: must be even (H.264 video), got {value}")
        defaults = OutputSettings()
        if not self.video:
            for name in ("fps", "width", "height"):
                if getattr(self, name) != getattr(defaults, name):
                    problems.append(f"{path}{name}: only a video has it; set {path}video = true")
        for name in self.formats:
            if name not in LOG_FORMATS:
                problems.append(_unknown(f"{path}formats", name, list(LOG_FORMATS), "log format"))
        return problems


#: The law a joint run uses when the scenario names none.
DEFAULT_JOINT_LAW = "pd_gravity"
#: The law a task run uses when the scenario names none: it tracks the tool without needing a
#: force sensor, on free-space and contact tasks alike.
DEFAULT_TASK_LAW = "cartesian_impedance"


class ModelKnowledge(enum.Enum):
    """How well the controller's model matches the robot, for strategy selection."""

    INFERRED = "inferred"
    """Decide from the scenario: uncertain when the plant carries payload or mass error."""
    KNOWN = "known"
    UNCERTAIN = "uncertain"
    NONE = "none"
    """No usable model: model-free laws only."""


@dataclass(frozen=True, kw_only=True)
class FactsSettings:
    """What the user knows about the setup, for ``roboctl advise``.

    Attributes:
        model: How well the rigid-body model is known.
        disturbances: Whether unmodelled disturbances (forces, torque ripple) are expected.
    """

    model: ModelKnowledge = ModelKnowledge.INFERRED
    disturbances: bool = False

    def problems(self, path: str) -> list[str]:
        """Range problems of these settings (none)."""
        del path
        return []


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """A complete, validated description of one run (see the module docstring).

    Attributes:
        robot: The robot (a built-in name, a file or a DH table; see RobotSettings).
        duration: Simulated time [s].
        seed: Seed of every random draw in the run (sensor noise).
        plant: The simulated robot and its model error.
        sensors: Joint and force sensing.
        environment: The contact surface of contact tasks.
        reference: The joint trajectory or task.
        estimator: The state estimator.
        controller: The control law.
        facts: What is known about the setup (used by ``roboctl advise`` only).
        output: Video and log formats written with the run (``roboctl run --out``).
        safety: Run the law behind the safety layer (limits, watchdogs, safe hold, brakes),
            as a real robot would; ``false`` opts out, and the run's log records it.
    """

    robot: RobotSettings = field(default_factory=RobotSettings)
    duration: float = 5.0
    seed: int = 0
    safety: bool = True
    plant: PlantSettings = field(default_factory=PlantSettings)
    sensors: SensorSettings = field(default_factory=SensorSettings)
    environment: EnvironmentSettings = field(default_factory=EnvironmentSettings)
    reference: ReferenceSettings = field(default_factory=ReferenceSettings)
    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    facts: FactsSettings = field(default_factory=FactsSettings)
    output: OutputSettings = field(default_factory=OutputSettings)

    def problems(self) -> list[str]:
        """Every range or cross-field problem, one line each (empty when runnable).

        A setting that does not apply to this kind of run (a contact surface without a contact
        task, a force-sensor noise without a force sensor, a joint trajectory on a task run) is
        a problem, never silently ignored. What needs the robot loaded (its files, the gains
        against its joints, the controller's requirements) is checked when the setup is built
        (:func:`roboctl.experiments.setup.build_setup`), before anything runs.
        """
        from roboctl.experiments.law_catalog import LAWS, task_space_laws

        problems = _positive("", self, "duration")
        for section in _SECTIONS:
            problems += getattr(self, section).problems(f"{section}.")
        if problems:
            return problems
        task = self.reference.task if isinstance(self.reference.task, TaskKind) else None
        law, entry = self.law, LAWS[self.law]
        if task is not None and not entry.task_space:
            problems.append(
                f"controller.name: {law!r} tracks joints, but reference.task = "
                f"{task.value!r} needs a task-space law; pick one of: "
                f"{', '.join(task_space_laws())}"
            )
        if task is None and entry.task_space:
            problems.append(
                f"reference.task: {law!r} tracks a tool reference; set it to "
                f"one of: {', '.join(kind.value for kind in TaskKind)}"
            )
        if self.controller.trials > 1 and not entry.learns:
            learners = [name for name, e in LAWS.items() if e.learns]
            problems.append(
                f"controller.trials: {law!r} does not learn over trials; "
                f"{self.controller.trials} trials need one of: {', '.join(learners)}"
            )
        if self.controller.policy and not entry.needs_artifact:
            problems.append(
                "controller.policy: only the 'policy' law runs a trained policy; remove it or "
                "set controller.name = 'policy'"
            )
        problems += self._inapplicable(task)
        return problems

    @property
    def law(self) -> str:
        """The controller's registry name: ``controller.name``, or the reference's default."""
        if self.controller.name:
            return self.controller.name
        return DEFAULT_TASK_LAW if isinstance(self.reference.task, TaskKind) else DEFAULT_JOINT_LAW

    def _inapplicable(self, task: TaskKind | None) -> list[str]:
        """Settings changed from their defaults that this kind of run would not use."""
        defaults = Scenario()
        problems = []
        contact = task is TaskKind.PRESS
        rigid = self.plant.kind is PlantKind.RIGID_BODY
        if task is not None and self.reference.trajectory != defaults.reference.trajectory:
            problems.append(
                "reference.trajectory: a task run follows its task's tool reference; remove it "
                "or set reference.task = 'none'"
            )
        if not contact:
            for name in ("stiffness_n_per_m", "damping_n_s_per_m", "friction"):
                if getattr(self.environment, name) != getattr(defaults.environment, name):
                    problems.append(
                        f"environment.{name}: only the contact task has a surface; set "
                        "reference.task = 'press' or remove it"
                    )
            if self.reference.force_n != defaults.reference.force_n:
                problems.append(
                    "reference.force_n: only the contact task has a force target; set "
                    "reference.task = 'press' or remove it"
                )
        elif rigid:
            problems.append(
                "plant.kind: the rigid-body plant has no contact; the press task needs 'mujoco'"
            )
        if task is None and self.controller.task_axes is not defaults.controller.task_axes:
            problems.append(
                "controller.task_axes: a joint run has no task coordinates; remove it or set "
                "reference.task"
            )
        if task is None:
            for name in ("tool_frame", "tool_offset"):
                if getattr(self.robot, name):
                    problems.append(
                        f"robot.{name}: a joint run has no tool task; remove it or set "
                        "reference.task"
                    )
        if (task is None or rigid) and self.sensors.ft_noise_n != defaults.sensors.ft_noise_n:
            where = "joint runs" if task is None else "the rigid-body plant"
            problems.append(
                f"sensors.ft_noise_n: {where} have no force/torque sensor (task runs on the "
                "mujoco plant do); remove it"
            )
        return problems

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Scenario:
        """Build and validate a scenario from nested mappings (as TOML gives them).

        Raises:
            ScenarioError: Listing every problem found, one per line.
        """
        problems: list[str] = []
        scenario = _build(cls, data, "", problems)
        if scenario is not None and not problems:
            problems = scenario.problems()
        if problems or not isinstance(scenario, Scenario):
            raise ScenarioError(problems)
        return scenario

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (enums as their values), the inverse of :meth:`from_dict`."""
        plain: dict[str, Any] = _plain(self)
        short = self.robot.short_form
        if short is not None:
            plain["robot"] = short
        return plain

    def to_toml(self) -> str:
        """The scenario as TOML text (tomli-w: every string escaped as TOML defines it)."""
        return tomli_w.dumps(self.to_dict())

    def save(self, path: str | Path) -> Path:
        """Write the scenario as a TOML file."""
        path = Path(path)
        path.write_text(self.to_toml(), encoding="utf-8")
        return path

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A copy with dotted-path fields replaced, e.g. ``{"plant.mass_scale": 1.2}``.

        Raises:
            ScenarioError: For unknown paths or invalid values.
        """
        data = self.to_dict()
        problems: list[str] = []
        for path, value in overrides.items():
            keys = path.split(".")
            node: Any = data
            schema: Any = Scenario
            for i, key in enumerate(keys[:-1]):
                sub = _section_type(schema, key)
                gains = schema is ControllerSettings and key == "gains"
                if sub is None and not (gains and i == len(keys) - 2):
                    where = ".".join(keys[: i + 1])
                    if gains:
                        problems.append(
                            f"{path}: gains are named one level down; set one as "
                            f"{where}.NAME=VALUE (e.g. controller.gains.kp=400)"
                        )
                    elif key in _keys(schema):
                        problems.append(
                            f"{path}: {where} is a value, not a table; set it as {where}=VALUE"
                        )
                    else:
                        problems.append(_unknown(where, key, _keys(schema), "key"))
                    break
                if key == "robot" and isinstance(node.get(key), str):
                    node[key] = _plain(RobotSettings.named(node[key]))  # short form → table
                node = node.setdefault(key, {})
                schema = sub
            else:
                node[keys[-1]] = value
        if problems:
            raise ScenarioError(problems)
        return Scenario.from_dict(data)


#: ``roboctl run`` flags and the scenario field each one sets.
CLI_FIELDS: dict[str, str] = {
    "robot": "robot",
    "package_path": "robot.package_paths",
    "lock": "robot.locked_joints",
    "tool_frame": "robot.tool_frame",
    "collision": "robot.collision",
    "duration": "duration",
    "seed": "seed",
    "plant": "plant.kind",
    "timestep": "plant.timestep",
    "no_friction": "plant.friction",
    "no_safety": "safety",
    "mass_scale": "plant.mass_scale",
    "payload_kg": "plant.payload_kg",
    "actuation_delay": "plant.actuation_delay_ticks",
    "encoder_counts": "sensors.encoder_counts",
    "encoder_noise": "sensors.encoder_noise_rad",
    "ft_noise": "sensors.ft_noise_n",
    "wall_stiffness": "environment.stiffness_n_per_m",
    "trajectory": "reference.trajectory",
    "task": "reference.task",
    "force_n": "reference.force_n",
    "velocity_estimator": "estimator.velocity",
    "controller": "controller.name",
    "control_period": "controller.control_period",
    "gain": "controller.gains",
    "trials": "controller.trials",
    "policy": "controller.policy",
    "task_axes": "controller.task_axes",
    "video": "output.video",
    "fps": "output.fps",
    "width": "output.width",
    "height": "output.height",
    "format": "output.formats",
}


class ScenarioResult(NamedTuple):
    """What running a scenario produced.

    Attributes:
        log: The run log (the last trial's for learning laws).
        metrics: Flat metrics, JSON-ready (the one vocabulary: names with units).
        trial_logs: Every trial's log for learning laws; empty otherwise.
        gains: The gains the controller actually used, as scenario values.
    """

    log: RunLog
    metrics: dict[str, Any]
    trial_logs: tuple[RunLog, ...] = ()
    gains: dict[str, Any] = {}  # noqa: RUF012 (NamedTuple default, never mutated)

    def used_scenario(self, scenario: Scenario) -> Scenario:
        """``scenario`` with the gains the run actually used written in (``--out``)."""
        data = scenario.to_dict()
        data["controller"]["gains"] = dict(self.gains)
        return Scenario.from_dict(data)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Raises:
        ScenarioError: For a missing file, bad TOML or invalid fields.
    """
    return load_scenario_and_tables(path, ())[0]


def load_scenario_and_tables(
    path: str | Path, tables: Sequence[str]
) -> tuple[Scenario, dict[str, Any]]:
    """A scenario file's scenario, and the named tables of other tools that share its file
    (``[tune]``), which are not scenario fields; a table the file lacks is left out.

    Raises:
        ScenarioError: For a missing file, bad TOML or invalid fields.
    """
    path = Path(path)
    if path.is_dir():
        raise ScenarioError([f"scenario {str(path)!r} is a folder; give a scenario TOML file"])
    if not path.is_file():
        raise ScenarioError([f"scenario file {str(path)!r} does not exist"])
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as e:
        raise ScenarioError(
            [f"{str(path)!r}: not UTF-8 text (byte {e.start}: {e.reason}); save it as UTF-8"]
        ) from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError([f"{path}: not valid TOML: {e}"]) from e
    others = {name: data.pop(name) for name in tables if name in data}
    return Scenario.from_dict(_robot_paths_from(path.parent, data)), others


def _robot_paths_from(folder: Path, data: dict[str, Any]) -> dict[str, Any]:
    """``data`` with the robot's relative file and package paths taken from ``folder`` (the
    scenario file's), where they exist there."""

    def located(text: Any) -> Any:
        if not isinstance(text, str) or not text or Path(text).is_absolute():
            return text
        candidate = folder / text
        return str(candidate) if candidate.exists() else text

    robot = data.get("robot")
    if isinstance(robot, str) and _looks_like_path(robot):
        return {**data, "robot": located(robot)}
    if isinstance(robot, dict):
        robot = dict(robot)
        if "file" in robot:
            robot["file"] = located(robot["file"])
        if isinstance(robot.get("package_paths"), list):
            robot["package_paths"] = [located(p) for p in robot["package_paths"]]
        return {**data, "robot": robot}
    return data


def run_scenario(scenario: Scenario, *, log_path: str | Path | None = None) -> ScenarioResult:
    """Build the scenario's setup, run it and compute its metrics (one vocabulary:
    :func:`roboctl.experiments.metrics.summarize`).

    Args:
        scenario: A validated scenario.
        log_path: Where to save the run log (``.npz``), if anywhere.

    Raises:
        ScenarioError: For a setting the robot or controller cannot honour (before the run).
    """
    from roboctl.experiments.setup import build_setup

    return run_setup(build_setup(scenario), log_path=log_path)


def run_setup(setup: Setup, *, log_path: str | Path | None = None) -> ScenarioResult:
    """Run a built setup and compute its metrics (what :func:`run_scenario` does once the
    setup is built; the caller keeps the setup, e.g. for what is written after the run).

    Args:
        setup: The setup (:func:`roboctl.experiments.setup.build_setup`).
        log_path: Where to save the run log (``.npz``), if anywhere.
    """
    from roboctl.experiments.metrics import summarize

    result = setup.run(log_path=log_path)
    metrics = summarize(result.log, setup.model).to_dict()
    return ScenarioResult(result.log, metrics, result.trial_logs, setup.gain_values())


# ----------------------------------------------------------------------------- internals

_SECTIONS = (
    "robot", "plant", "sensors", "environment", "reference", "estimator", "controller", "facts",
    "output",
)  # fmt: skip


def _keys(cls: Any) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)] if dataclasses.is_dataclass(cls) else []


def _section_type(cls: Any, key: str) -> Any:
    if not dataclasses.is_dataclass(cls):
        return None
    hint = typing.get_type_hints(cls).get(key)
    return hint if isinstance(hint, type) and dataclasses.is_dataclass(hint) else None


def _unknown(path: str, name: str, known: list[str], what: str) -> str:
    close = difflib.get_close_matches(name, known, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"{path}: unknown {what} {name!r}{hint} (known: {', '.join(sorted(known))})"


def _build(cls: Any, data: Any, path: str, problems: list[str]) -> Any:
    """``cls(**data)`` with every key and type checked; problems appended, None on failure."""
    where = path.rstrip(".") or "scenario"
    if not isinstance(data, Mapping):
        problems.append(f"{where}: expected a table of settings, got {data!r}")
        return None
    hints = typing.get_type_hints(cls)
    known = _keys(cls)
    values: dict[str, Any] = {}
    before = len(problems)
    for key, raw in data.items():
        if key not in known:
            problems.append(_unknown(f"{path}{key}", key, known, "key"))
            continue
        value = _convert(hints[key], raw, f"{path}{key}", problems)
        if value is not _INVALID:
            values[key] = value
    if len(problems) > before:
        return None
    return cls(**values)


_INVALID = object()


def _convert(hint: Any, raw: Any, path: str, problems: list[str]) -> Any:
    """Check ``raw`` against the field type ``hint``; return the converted value."""
    if hint is RobotSettings and isinstance(raw, str):
        return RobotSettings.named(raw)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        built = _build(hint, raw, f"{path}.", problems)
        return _INVALID if built is None else built
    options = typing.get_args(hint) if typing.get_origin(hint) in (typing.Union, _UnionType) else ()
    if options:  # e.g. TaskKind | NoTask: try the enums in turn
        for option in options:
            if isinstance(option, type) and issubclass(option, enum.Enum):
                try:
                    return option(raw)
                except ValueError:
                    continue
        values = [m.value for o in options for m in o]
        problems.append(f"{path}: expected one of {values}, got {raw!r}")
        return _INVALID
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        try:
            return hint(raw)
        except ValueError:
            values = [m.value for m in hint]
            close = difflib.get_close_matches(str(raw), [str(v) for v in values], n=1)
            suggestion = f"; did you mean {close[0]!r}?" if close else ""
            problems.append(f"{path}: expected one of {values}, got {raw!r}{suggestion}")
            return _INVALID
    if typing.get_origin(hint) is list:
        item = typing.get_args(hint)[0]
        what = {float: "numbers", str: "strings"}[item]
        valid = _is_number if item is float else _is_string
        if not isinstance(raw, list) or not all(valid(v) for v in raw):
            problems.append(f"{path}: expected a list of {what}, got {raw!r}")
            return _INVALID
        return [item(v) for v in raw]
    if typing.get_args(hint) == (str, Any):  # a table read by its own loader (a DH table)
        if not isinstance(raw, Mapping):
            problems.append(f"{path}: expected a table, got {raw!r}")
            return _INVALID
        return dict(raw)
    if typing.get_args(hint) == (str, float):
        if not isinstance(raw, Mapping) or not all(_is_number(v) for v in raw.values()):
            problems.append(f"{path}: expected a table of name = number, got {raw!r}")
            return _INVALID
        return {str(k): float(v) for k, v in raw.items()}
    if typing.get_origin(hint) is dict:
        if not isinstance(raw, Mapping):
            problems.append(f"{path}: expected a table of name = number, got {raw!r}")
            return _INVALID
        gains: dict[str, float | list[float] | list[list[float]]] = {}
        for name, value in raw.items():
            if _is_number(value):
                gains[str(name)] = float(value)
            elif isinstance(value, list) and value and all(_is_number(v) for v in value):
                gains[str(name)] = [float(v) for v in value]  # one value per joint
            elif _is_matrix(value):
                gains[str(name)] = [[float(v) for v in row] for row in value]
            else:
                problems.append(
                    f"{path}.{name}: expected a number, a list of numbers (one per joint) or a "
                    f"matrix (a list of equal-length lists), got {value!r}"
                )
        return gains
    if hint is bool:
        if not isinstance(raw, bool):
            problems.append(f"{path}: expected true or false, got {raw!r}")
            return _INVALID
        return raw
    if hint is int:
        if isinstance(raw, bool) or not isinstance(raw, int):
            problems.append(f"{path}: expected an integer, got {raw!r}")
            return _INVALID
        return raw
    if hint is float:
        if isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw):
            problems.append(f"{path}: expected a finite number, got {raw!r}")
            return _INVALID
        return float(raw)
    if hint is str:
        if not isinstance(raw, str):
            problems.append(f"{path}: expected a string, got {raw!r}")
            return _INVALID
        return raw
    raise TypeError(f"unsupported scenario field type {hint!r} at {path}")  # a schema bug


_UnionType = type(int | str)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _is_string(value: Any) -> bool:
    return isinstance(value, str)


def _is_matrix(value: Any) -> bool:
    return (
        isinstance(value, list)
        and bool(value)
        and all(isinstance(row, list) and row and all(_is_number(v) for v in row) for row in value)
        and len({len(row) for row in value}) == 1
    )


def _positive(path: str, settings: object, *names: str) -> list[str]:
    return [
        f"{path}{name}: must be positive, got {getattr(settings, name)}"
        for name in names
        if not getattr(settings, name) > 0
    ]


def _non_negative(path: str, settings: object, *names: str) -> list[str]:
    return [
        f"{path}{name}: must be non-negative, got {getattr(settings, name)}"
        for name in names
        if not getattr(settings, name) >= 0
    ]


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value
