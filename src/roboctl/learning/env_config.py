"""EnvConfig: everything that defines a learning environment, saved next to a trained policy."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from roboctl.errors import UnknownName
from roboctl.experiments.scenario import PlantKind
from roboctl.learning.action_mode import ActionMode
from roboctl.learning.domain_randomization import DomainRandomization
from roboctl.learning.plant_parameters import PlantParameters
from roboctl.learning.task_kind import TaskKind
from roboctl.models.builtin import BUILTIN_ROBOTS

_POSITIVE = (
    "episode_duration",
    "control_period",
    "plant_timestep",
    "residual_fraction",
    "error_scale",
    "max_error",
    "reach_radius",
    "natural_frequency",
    "acceleration_scale",
)


@dataclass(frozen=True, kw_only=True)
class EnvConfig:
    """A learning environment: robot, task, action meaning, reward weights and plant.

    The same config rebuilds the observation and the action map when a trained policy runs
    as a controller, so it is saved (as JSON) next to every policy.

    Attributes:
        robot: Built-in robot name (``planar2`` is fast; ``panda`` is available).
        task: Reach a joint target or track a joint trajectory.
        action_mode: Whole torque or residual on a base controller.
        episode_duration: Episode length [s]; the episode is truncated after it.
        control_period: Policy and base-controller period [s], a multiple of
            ``plant_timestep``.
        plant_timestep: Plant integration step [s].
        torque_scale: Torque [N·m] per joint for a unit action; ``None`` takes the published
            torque limit where finite, else ``acceleration_scale · M_ii(home)``.
        residual_fraction: ``ρ``: residual torque bound as a fraction of ``torque_scale``.
        error_scale: ``σ_e`` [rad]: the joint error that costs as much as a full-scale action
            does with ``torque_weight`` = 1.
        torque_weight: ``c``: weight of the squared normalised action in the cost.
        max_error: Largest joint error [rad] before the episode terminates as failed.
        reach_radius: Half-width [rad] of the box around home that reach targets come from.
        track_amplitude: Range of tracking amplitudes [rad].
        track_frequency: Range of tracking frequencies [Hz].
        natural_frequency: ``ω`` [rad/s] of the base controller's critically damped gains.
        acceleration_scale: [rad/s²] that sets ``torque_scale`` on robots without published
            torque limits.
        plant: The plant when no randomisation is given (e.g. an unknown payload).
        plant_kind: The single environment's physics: ``RIGID_BODY`` (default: the exact
            rigid-body model, Pinocchio, semi-implicit Euler) or ``MUJOCO`` (MuJoCo's
            integrator and joint model: the physics of the batched environments, which
            always simulate MuJoCo and ignore this field). Choose ``MUJOCO`` to evaluate a
            policy trained on the batch on the physics it was trained on.
        randomization: Per-episode plant distribution; ``None`` always uses ``plant``.
    """

    robot: str = "planar2"
    task: TaskKind = TaskKind.TRACK
    action_mode: ActionMode = ActionMode.TORQUE
    episode_duration: float = 2.0
    control_period: float = 0.01
    plant_timestep: float = 1e-3
    torque_scale: tuple[float, ...] | None = None
    residual_fraction: float = 0.25
    error_scale: float = 0.1
    torque_weight: float = 0.01
    max_error: float = 1.0
    reach_radius: float = 0.5
    track_amplitude: tuple[float, float] = (0.1, 0.4)
    track_frequency: tuple[float, float] = (0.2, 0.8)
    natural_frequency: float = 20.0
    acceleration_scale: float = 20.0
    plant: PlantParameters = PlantParameters()  # noqa: RUF009 (frozen: safe to share)
    randomization: DomainRandomization | None = None
    plant_kind: PlantKind = PlantKind.RIGID_BODY

    def __post_init__(self) -> None:
        if self.robot not in BUILTIN_ROBOTS:
            raise UnknownName("robot", self.robot, BUILTIN_ROBOTS)
        for name, kind in (
            ("task", TaskKind),
            ("action_mode", ActionMode),
            ("plant_kind", PlantKind),
        ):
            if not isinstance(getattr(self, name), kind):
                raise TypeError(
                    f"{name} must be a {kind.__name__} member, got {getattr(self, name)!r}; "
                    f"choose one of {', '.join(m.name for m in kind)}"
                )
        for name in _POSITIVE:
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite positive number, got {value}")
        if not (np.isfinite(self.torque_weight) and self.torque_weight >= 0):
            raise ValueError(f"torque_weight must be non-negative, got {self.torque_weight}")
        ratio = self.control_period / self.plant_timestep
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            suggestion = max(round(ratio), 1) * self.plant_timestep
            raise ValueError(
                f"control_period {self.control_period} s is not a multiple of plant_timestep "
                f"{self.plant_timestep} s; choose e.g. {suggestion:g} s"
            )
        if self.episode_duration < self.control_period:
            raise ValueError(
                f"episode_duration {self.episode_duration} s is shorter than one control period"
            )
        if self.torque_scale is not None:
            scale = tuple(float(x) for x in self.torque_scale)
            if not scale or not all(np.isfinite(x) and x > 0 for x in scale):
                raise ValueError(f"torque_scale must be positive torques [N·m], got {scale}")
            object.__setattr__(self, "torque_scale", scale)
        for name in ("track_amplitude", "track_frequency"):
            low, high = (float(x) for x in getattr(self, name))
            if not (np.isfinite(high) and 0 <= low <= high):
                raise ValueError(f"{name} must be a (low, high) pair, 0 <= low <= high")
            object.__setattr__(self, name, (low, high))

    @property
    def substeps(self) -> int:
        """Plant steps per control tick."""
        return round(self.control_period / self.plant_timestep)

    @property
    def steps_per_episode(self) -> int:
        """Control ticks in a full episode."""
        return round(self.episode_duration / self.control_period)

    def to_json(self) -> str:
        """The config as a JSON document (enums by value)."""
        data = dataclasses.asdict(self)
        data["task"] = self.task.value
        data["action_mode"] = self.action_mode.value
        data["plant_kind"] = self.plant_kind.value
        return json.dumps(data, indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> EnvConfig:
        """The config a :meth:`to_json` document describes; ValueError for a bad document."""
        try:
            data: dict[str, Any] = json.loads(text)
            data["task"] = TaskKind(data["task"])
            data["action_mode"] = ActionMode(data["action_mode"])
            # Documents written before the field existed were rigid-body runs.
            data["plant_kind"] = PlantKind(data.get("plant_kind", PlantKind.RIGID_BODY.value))
            data["plant"] = PlantParameters(**data["plant"])
            if data.get("randomization") is not None:
                data["randomization"] = DomainRandomization(
                    **{k: tuple(v) for k, v in data["randomization"].items()}
                )
            for name in ("torque_scale", "track_amplitude", "track_frequency"):
                if data.get(name) is not None:
                    data[name] = tuple(data[name])
            return cls(**data)
        except (KeyError, TypeError, json.JSONDecodeError) as e:
            raise ValueError(
                f"not a roboctl EnvConfig document ({e}); save one with EnvConfig.to_json()"
            ) from e
