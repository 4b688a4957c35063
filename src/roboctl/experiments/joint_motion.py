"""The default joint-space run behind ``roboctl run`` and ``roboctl demo``."""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.ilc_update import IterativeLearningUpdate
from roboctl.controllers.joint.pd_gravity import PDGravityController
from roboctl.controllers.registry import GainValue, build_controller, with_overrides
from roboctl.estimators.estimator import Estimator
from roboctl.estimators.finite_difference import (
    FilteredDifferenceEstimator,
    FiniteDifferenceEstimator,
)
from roboctl.estimators.kalman import KalmanVelocityEstimator
from roboctl.models.builtin import robot_description
from roboctl.models.description import RobotDescription
from roboctl.models.robot_model import Payload, RobotModel
from roboctl.plants.delayed_plant import DelayedPlant
from roboctl.plants.mujoco_plant import MujocoPlant
from roboctl.plants.plant import Plant
from roboctl.plants.rigid_body_plant import RigidBodyPlant
from roboctl.plants.sensors import JointSensors
from roboctl.runtime.run_log import RunLog
from roboctl.runtime.simulate import simulate
from roboctl.runtime.trials import TrialResult, run_trials
from roboctl.trajectories.fourier import FourierTrajectory
from roboctl.trajectories.minimum_jerk import MinimumJerkTrajectory
from roboctl.trajectories.quintic import QuinticTrajectory
from roboctl.trajectories.sinusoid import SinusoidTrajectory
from roboctl.trajectories.spline import SplineTrajectory
from roboctl.trajectories.trajectory import Trajectory
from roboctl.trajectories.trapezoidal import TrapezoidalTrajectory

#: Size of the default move on every joint [rad].
DEFAULT_MOVE = 0.25
#: Distance kept from the joint limits by the default move [rad].
LIMIT_MARGIN = 0.1
#: Bandwidth [rad/s] of the PD + gravity feedback under iterative learning control.
ILC_NATURAL_FREQUENCY = 20.0


class VelocityEstimatorKind(enum.Enum):
    """Which joint-velocity estimator sits between the encoders and the controller."""

    NONE = "none"
    FINITE_DIFFERENCE = "finite_difference"
    BUTTERWORTH = "butterworth"
    KALMAN = "kalman"


class JointTrajectoryKind(enum.Enum):
    """Which joint-space reference the run follows (all from ``home`` toward ``target``)."""

    QUINTIC = "quintic"
    TRAPEZOID = "trapezoid"
    MINJERK = "minjerk"
    SPLINE = "spline"
    SINE = "sine"
    FOURIER = "fourier"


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
        trajectory: The joint reference (see :meth:`reference`).
        actuation_delay_ticks: Control ticks between a command and its effect on the plant.
        policy: Folder of a trained policy, for the ``policy`` controller.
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
    gains: Mapping[str, GainValue] = field(default_factory=dict)
    payload_kg: float = 0.0
    mass_scale: float = 1.0
    trajectory: JointTrajectoryKind = JointTrajectoryKind.QUINTIC
    actuation_delay_ticks: int = 0
    policy: str = ""

    def reference(self, model: RobotModel) -> Trajectory:
        """The joint reference, all within the robot's limits (checked at construction).

        * quintic / minjerk / trapezoid: ``home → target`` in the first half, then a hold;
        * spline: through two via points past and short of the target, same timing;
        * sine: between ``home`` and ``target`` at 1/duration Hz (starting at rest);
        * fourier: a 5-harmonic excitation around ``home`` with period ``duration``, scaled
          to half the published velocity/acceleration limits (1 rad/s, 2 rad/s² where none
          are published).
        """
        home, target, half = model.home, self.target(model), self.duration / 2
        limits, kind = model.limits, self.trajectory
        delta = target - home
        if kind is JointTrajectoryKind.QUINTIC:
            return QuinticTrajectory(home, target, half, limits=limits)
        if kind is JointTrajectoryKind.MINJERK:
            return MinimumJerkTrajectory(home, target, half, limits=limits)
        if kind is JointTrajectoryKind.TRAPEZOID:
            # LSPB over `half` with a blend of a third of it: v = 1.5 D/T, a = 4.5 D/T².
            distance = max(float(np.abs(delta).max()), 1e-9)
            return TrapezoidalTrajectory(
                home, target, 1.5 * distance / half, 4.5 * distance / half**2, limits=limits
            )
        if kind is JointTrajectoryKind.SPLINE:
            lo = limits.position_min + LIMIT_MARGIN
            hi = limits.position_max - LIMIT_MARGIN
            via = [np.clip(home + f * delta, lo, hi) for f in (0.6, 1.3)]
            times = [0.0, half / 3, 2 * half / 3, half]
            return SplineTrajectory(np.array(times), np.array([home, *via, target]), limits=limits)
        if kind is JointTrajectoryKind.SINE:
            return SinusoidTrajectory(
                home + delta / 2, delta / 2, 1.0 / self.duration, -np.pi / 2, limits=limits
            )
        gentle = dataclasses.replace(
            limits,
            velocity_max=0.5 * np.minimum(limits.velocity_max, 2.0),
            acceleration_max=0.5 * np.minimum(limits.acceleration_max, 4.0),
        )
        return FourierTrajectory.random_within_limits(
            gentle, harmonics=5, base_frequency=1.0 / self.duration, seed=0, q0=home
        )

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
        """The plant, with the configured friction, sensors, model error and delay."""
        plant = self._plant(description, model)
        if self.actuation_delay_ticks:
            return DelayedPlant(plant, self.actuation_delay_ticks)
        return plant

    def _plant(self, description: RobotDescription, model: RobotModel) -> Plant:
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
            policy=self.policy,
        )
        plant = self.build_plant(description, model)
        self._check_duration()
        reference = self.reference(model)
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

    def run_learning(self, trials: int) -> TrialResult:
        """Iterative learning control: ``trials`` repetitions of the reference with PD +
        gravity feedback (the configured gains) and a P-type learned feed-forward."""
        description = robot_description(self.robot)
        model = description.build_model()
        self._check_duration()
        gains = with_overrides(
            PDGains.critically_damped(model, natural_frequency=ILC_NATURAL_FREQUENCY), self.gains
        )
        update = IterativeLearningUpdate.matched_to_pd(
            gains, natural_frequency=ILC_NATURAL_FREQUENCY, control_period=self.control_period
        )
        return run_trials(
            self.build_plant(description, model),
            PDGravityController(model, gains),
            self.reference(model),
            update,
            trials=trials,
            duration=self.duration,
            control_period=self.control_period,
            metadata={"robot": model.name, "controller_name": "ilc"},
        )

    def _check_duration(self) -> None:
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration must be a positive number of seconds, got {self.duration}")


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
