"""The task-space runs behind ``roboctl run --task``: free-space tracking and pressing."""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from roboctl.controllers.registry import GainValue, build_controller
from roboctl.experiments.metrics import TaskSummary as TaskSummary
from roboctl.experiments.metrics import task_summary as task_summary
from roboctl.models.builtin import robot_description
from roboctl.models.robot_model import Payload, RobotModel
from roboctl.plants.contact import table
from roboctl.plants.delayed_plant import DelayedPlant
from roboctl.plants.force_sensor import ForceTorqueSensor
from roboctl.plants.mujoco_plant import MujocoPlant
from roboctl.plants.plant import Plant
from roboctl.plants.sensors import JointSensors
from roboctl.runtime.run_log import RunLog
from roboctl.runtime.simulate import simulate
from roboctl.trajectories.cartesian.cartesian_trajectory import CartesianTrajectory
from roboctl.trajectories.cartesian.circle import CircleTrajectory
from roboctl.trajectories.cartesian.line import LineTrajectory
from roboctl.trajectories.cartesian.quintic_scaling import QuinticScaling
from roboctl.trajectories.task_space import TaskSpaceTrajectory

#: Gap [m] between the tool and the table at the start of the press task.
PRESS_GAP = 5e-3
#: How far [m] the press task slides along the table.
PRESS_SLIDE = 0.2
#: Depth [m] below the table surface of the press task's pose reference: stiffness-based laws
#: (impedance) press by aiming below the surface; hybrid control ignores the normal component.
PRESS_DEPTH = 5e-3
#: Length [m] of the free-space line task and radius [m] of the circle task.
LINE_LENGTH, CIRCLE_RADIUS = 0.15, 0.05


class TaskKind(enum.Enum):
    """Which task-space task a run performs."""

    LINE = "line"
    CIRCLE = "circle"
    PRESS = "press"


@dataclass(frozen=True, kw_only=True)
class TaskMotionRun:
    """A task-space run on the MuJoCo plant, from the robot's home pose.

    * ``LINE``: a 15 cm straight line (along world y) in the first half of ``duration``, then
      a hold; orientation fixed.
    * ``CIRCLE``: one full turn of a 5 cm circle in the horizontal plane through the tool.
    * ``PRESS``: a table 5 mm below the tool; approach, press with ``force_n``, slide 20 cm
      along y (from 1.5 s, over half the remaining time), hold.

    Attributes:
        robot: Built-in robot name or MJCF path (it needs a tool site).
        controller: Registered task-space controller name.
        task: Which task.
        duration: Simulated time [s].
        control_period: Controller period [s].
        plant_timestep: Plant step [s] (contact tasks use a quarter of it, for stiff tables).
        force_n: Desired normal force [N] for contact tasks.
        wall_stiffness: Table stiffness [N/m] for contact tasks.
        ft_noise: Force-sensor noise standard deviation [N] (torque noise 1/10 of it [N·m]).
        friction: Simulate the robot's published joint friction.
        gains: Gain overrides by name.
        payload_kg: Unknown point mass at the plant's tool [kg].
        mass_scale: Unknown factor on the plant's link masses.
        wall_damping: Surface damping [N·s/m] for contact tasks.
        wall_friction: Surface Coulomb coefficient [-] for contact tasks.
        sensors: Joint sensor model.
        actuation_delay_ticks: Control ticks between a command and its effect on the plant.
    """

    robot: str = "panda"
    controller: str = "hybrid"
    task: TaskKind = TaskKind.LINE
    duration: float = 6.0
    control_period: float = 1e-3
    plant_timestep: float = 1e-3
    force_n: float = 10.0
    wall_stiffness: float = 5e4
    ft_noise: float = 0.0
    friction: bool = True
    gains: Mapping[str, GainValue] = field(default_factory=dict)
    payload_kg: float = 0.0
    mass_scale: float = 1.0
    wall_damping: float = 200.0
    wall_friction: float = 0.3
    sensors: JointSensors = field(default_factory=JointSensors)
    actuation_delay_ticks: int = 0

    def build(self) -> tuple[RobotModel, Plant, TaskSpaceTrajectory]:
        """The controller's model, the plant and the reference of this run."""
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration must be a positive number of seconds, got {self.duration}")
        description = robot_description(self.robot)
        model = description.build_model()
        start = model.frame_pose(model.home)
        environment = []
        timestep = self.plant_timestep
        cartesian: CartesianTrajectory
        if self.task is TaskKind.PRESS:
            surface_height = start.translation[2] - PRESS_GAP
            environment.append(
                table(
                    height=surface_height,
                    stiffness=self.wall_stiffness,
                    damping=self.wall_damping,
                    friction=self.wall_friction,
                )
            )
            timestep = self.plant_timestep / 4  # stiff penalty contact wants a finer step
            start = pin.SE3(
                start.rotation,
                np.array([*start.translation[:2], surface_height - PRESS_DEPTH]),
            )
            slide = pin.SE3(start.rotation, start.translation + np.array([0.0, PRESS_SLIDE, 0.0]))
            motion_time = max((self.duration - 1.5) / 2, 0.1)
            cartesian = LineTrajectory(start, slide, QuinticScaling(motion_time), t_start=1.5)
        elif self.task is TaskKind.LINE:
            goal = pin.SE3(start.rotation, start.translation + np.array([0.0, LINE_LENGTH, 0.0]))
            cartesian = LineTrajectory(start, goal, QuinticScaling(self.duration / 2))
        else:
            center = start.translation - np.array([CIRCLE_RADIUS, 0.0, 0.0])
            cartesian = CircleTrajectory(
                center, np.array([0.0, 0.0, 1.0]), CIRCLE_RADIUS, 0.0, 2 * math.pi,
                QuinticScaling(self.duration * 0.8), rotation=start.rotation,
            )  # fmt: skip
        payload = Payload(mass=self.payload_kg) if self.payload_kg > 0 else None
        sensor = ForceTorqueSensor(
            force_noise_std=self.ft_noise, torque_noise_std=self.ft_noise / 10
        )
        plant: Plant = MujocoPlant(
            description,
            timestep=timestep,
            friction=description.friction if self.friction else None,
            sensors=self.sensors,
            environment=environment,
            force_sensor=sensor,
            mass_scale=self.mass_scale,
            payload=payload,
        )
        if self.actuation_delay_ticks:
            plant = DelayedPlant(plant, self.actuation_delay_ticks)
        return model, plant, TaskSpaceTrajectory(cartesian, model.home)

    def run(self, *, log_path: str | Path | None = None) -> tuple[RunLog, TaskSummary]:
        """Build, run, optionally save the log; return it with its task metrics."""
        model, plant, reference = self.build()
        controller = build_controller(
            self.controller,
            model,
            control_period=self.control_period,
            gains=self.gains,
            friction=None,
            target_force=self.force_n,
        )
        log = simulate(
            plant,
            controller,
            reference,
            duration=self.duration,
            control_period=self.control_period,
            metadata={
                "robot": model.name,
                "controller_name": self.controller,
                "task": self.task.value,
            },
        )
        if log_path is not None:
            log.save(log_path)
        contact = self.task is TaskKind.PRESS
        summary = task_summary(
            log,
            model,
            normal=np.array([0.0, 0.0, 1.0]) if contact else None,
            target_force=self.force_n if contact else None,
        )
        return log, summary
