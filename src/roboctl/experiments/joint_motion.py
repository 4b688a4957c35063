"""The default joint-space run behind ``roboctl run`` and ``roboctl demo``."""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from roboctl.controllers.registry import build_controller
from roboctl.estimators.estimator import Estimator
from roboctl.estimators.finite_difference import (
    FilteredDifferenceEstimator,
    FiniteDifferenceEstimator,
)
from roboctl.estimators.kalman import KalmanVelocityEstimator
from roboctl.models.builtin import robot_description
from roboctl.models.description import RobotDescription
from roboctl.models.robot_model import Payload, RobotModel
from roboctl.plants.mujoco_plant import MujocoPlant
from roboctl.plants.plant import Plant
from roboctl.plants.rigid_body_plant import RigidBodyPlant
from roboctl.plants.sensors import JointSensors
from roboctl.runtime.run_log import RunLog
from roboctl.runtime.simulate import simulate
from roboctl.trajectories.quintic import QuinticTrajectory

#: Size of the default move on every joint [rad].
DEFAULT_MOVE = 0.25
#: Distance kept from the joint limits by the default move [rad].
LIMIT_MARGIN = 0.1


class VelocityEstimatorKind(enum.Enum):
    """Which joint-velocity estimator sits between the encoders and the controller."""

    NONE = "none"
    FINITE_DIFFERENCE = "finite_difference"
    BUTTERWORTH = "butterworth"
    KALMAN = "kalman"


class PlantKind(enum.Enum):
    """Which plant a run uses."""

    MUJOCO = "mujoco"
    RIGID_BODY = "rigid"


@dataclass(frozen=True, kw_only=True)
class JointMotionRun:
    """A joint-space move from the robot's home pose and back to rest, on one plant.

    The reference is a rest-to-rest quintic from ``home`` to ``home ± DEFAULT_MOVE`` (signs
    alternating joint by joint, kept ``LIMIT_MARGIN`` inside the limits) during the first half
    of ``duration``, then a hold: the run shows both tracking and regulation.

    Attributes:
        robot: Built-in robot name or MJCF/URDF path.
        controller: Registered controller name.
        duration: Simulated time [s].
        plant: Which plant simulates the robot.
        control_period: Controller period [s].
        plant_timestep: Plant integration step [s].
        friction: Simulate the robot's published friction (if any) on the plant.
        sensors: Joint sensor model of the plant.
        velocity_estimator: Estimator of the joint velocity from the encoder positions;
            ``NONE`` hands the controller the plant's velocity reading.
        gains: Gain overrides by name for the controller (e.g. ``{"kp": 400.0}``).
        payload_kg: Point mass [kg] at the tool of the plant, unknown to the controller.
        mass_scale: Factor on every link mass and inertia of the plant, unknown to the
            controller.
    """

    robot: str = "panda"
    controller: str = "pd_gravity"
    duration: float = 5.0
    plant: PlantKind = PlantKind.MUJOCO
    control_period: float = 1e-3
    plant_timestep: float = 1e-3
    friction: bool = True
    sensors: JointSensors = field(default_factory=JointSensors)
    velocity_estimator: VelocityEstimatorKind = VelocityEstimatorKind.NONE
    gains: Mapping[str, float] = field(default_factory=dict)
    payload_kg: float = 0.0
    mass_scale: float = 1.0

    def estimator(self) -> Estimator | None:
        """The configured velocity estimator, tuned to the encoder model."""
        kind, period = self.velocity_estimator, self.control_period
        if kind is VelocityEstimatorKind.NONE:
            return None
        if kind is VelocityEstimatorKind.FINITE_DIFFERENCE:
            return FiniteDifferenceEstimator(period)
        if kind is VelocityEstimatorKind.BUTTERWORTH:
            return FilteredDifferenceEstimator(period)
        quantum = self.sensors.encoder_resolution
        # σ² = Δ²/12 + σ_n²; a floor keeps the Riccati equation well posed for ideal encoders.
        sigma = max(np.sqrt(quantum**2 / 12 + self.sensors.position_noise_std**2), 1e-7)
        return KalmanVelocityEstimator(period, measurement_noise_std=sigma)

    def target(self, model: RobotModel) -> np.ndarray:
        """The pose [rad] the move goes to."""
        signs = np.where(np.arange(model.dof) % 2 == 0, 1.0, -1.0)
        lo = model.limits.position_min + LIMIT_MARGIN
        hi = model.limits.position_max - LIMIT_MARGIN
        return np.clip(model.home + signs * DEFAULT_MOVE, lo, hi)

    def build_plant(self, description: RobotDescription, model: RobotModel) -> Plant:
        """The plant, with the configured friction, sensors and model error."""
        if not (np.isfinite(self.payload_kg) and self.payload_kg >= 0):
            raise ValueError(f"payload_kg must be a non-negative mass [kg], got {self.payload_kg}")
        payload = Payload(mass=self.payload_kg) if self.payload_kg > 0 else None
        friction = description.friction if self.friction else None
        if self.plant is PlantKind.MUJOCO:
            return MujocoPlant(
                description,
                timestep=self.plant_timestep,
                friction=friction,
                sensors=self.sensors,
                mass_scale=self.mass_scale,
                payload=payload,
            )
        if not (np.isfinite(self.mass_scale) and self.mass_scale > 0):
            raise ValueError(f"mass_scale must be a positive factor, got {self.mass_scale}")
        truth = model.perturbed(
            mass_scale=self.mass_scale, inertia_scale=self.mass_scale, payload=payload
        )
        return RigidBodyPlant(
            truth, timestep=self.plant_timestep, friction=friction, sensors=self.sensors
        )

    def run(self, *, log_path: str | Path | None = None) -> RunLog:
        """Build everything, run, optionally save the log, and return it."""
        description = robot_description(self.robot)
        model = description.build_model()
        controller = build_controller(
            self.controller,
            model,
            control_period=self.control_period,
            gains=self.gains,
            friction=description.friction,
        )
        plant = self.build_plant(description, model)
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration must be a positive number of seconds, got {self.duration}")
        reference = QuinticTrajectory(model.home, self.target(model), duration=self.duration / 2)
        log = simulate(
            plant,
            controller,
            reference,
            duration=self.duration,
            control_period=self.control_period,
            estimator=self.estimator(),
            metadata={"robot": model.name, "controller_name": self.controller},
        )
        if log_path is not None:
            log.save(log_path)
        return log


def demo_run() -> JointMotionRun:
    """The demo: PD + gravity on the Panda, MuJoCo plant with Gaz friction, 20-bit encoders
    and 1 mrad/s velocity noise."""
    return JointMotionRun(
        robot="panda",
        controller="pd_gravity",
        duration=5.0,
        friction=True,
        sensors=JointSensors.from_counts(2**20, velocity_noise_std=1e-3, seed=0),
    )
