"""PlantParameters: one concrete plant (masses, payload, friction, delay, sensor noise)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from roboctl.experiments.scenario import PlantKind
from roboctl.experiments.setup import build_plant
from roboctl.models.description import RobotDescription
from roboctl.models.friction import ViscousCoulombFriction
from roboctl.models.robot_model import RobotModel
from roboctl.plants.delayed_plant import DelayStart
from roboctl.plants.plant import SimulatedPlant
from roboctl.plants.rigid_body_plant import RigidBodyIntegrator
from roboctl.plants.sensors import JointSensors


class PlantArguments(NamedTuple):
    """A :class:`PlantParameters` draw as plant-builder arguments: what
    :func:`~roboctl.experiments.setup.build_plant` takes (and, per world, the batched plant's
    :class:`~roboctl.batch.plant.WorldPerturbation`).

    Attributes:
        mass_scale: Factor on every body's mass and rotational inertia [-].
        payload_kg: Point mass at the tool [kg], 0 for none.
        friction: Viscous–Coulomb joint friction [N·m·s/rad, N·m]; ``None`` when both are 0.
        sensors: Joint sensors with the noise [rad, rad/s] and its seed.
        delay_ticks: Actuation delay [control ticks].
        delay_start: What the drives apply until the first command has come through: zero
            torque (a policy must not learn to lean on a phantom hold).
    """

    mass_scale: float
    payload_kg: float
    friction: ViscousCoulombFriction | None
    sensors: JointSensors
    delay_ticks: int
    delay_start: DelayStart


@dataclass(frozen=True, kw_only=True)
class PlantParameters:
    """The robot as it really is, relative to the controller's nominal model.

    The defaults are the nominal plant: exact model, no payload, no friction, no delay, ideal
    sensors. A domain randomisation draws one of these per episode; a held-out instance stands
    in for the real robot.

    Attributes:
        mass_scale: Factor on every body's mass and rotational inertia [-], positive.
        payload_mass: Point mass at the tool [kg] the controller does not know about, ≥ 0.
        viscous_friction: Viscous joint friction ``f_v`` [N·m·s/rad] on every joint, ≥ 0.
        coulomb_friction: Coulomb joint friction ``f_c`` [N·m] on every joint, ≥ 0.
        delay_ticks: Actuation delay [control ticks], ≥ 0.
        position_noise_std: Encoder noise [rad], ≥ 0.
        velocity_noise_std: Velocity noise [rad/s], ≥ 0.
        noise_seed: Seed of the sensor noise.
    """

    mass_scale: float = 1.0
    payload_mass: float = 0.0
    viscous_friction: float = 0.0
    coulomb_friction: float = 0.0
    delay_ticks: int = 0
    position_noise_std: float = 0.0
    velocity_noise_std: float = 0.0
    noise_seed: int = 0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.mass_scale) and self.mass_scale > 0):
            raise ValueError(f"mass_scale must be a positive factor, got {self.mass_scale}")
        for name in (
            "payload_mass",
            "viscous_friction",
            "coulomb_friction",
            "position_noise_std",
            "velocity_noise_std",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite non-negative number, got {value}")
        if isinstance(self.delay_ticks, bool) or int(self.delay_ticks) != self.delay_ticks:
            raise ValueError(f"delay_ticks must be a whole number of ticks, got {self.delay_ticks}")
        if self.delay_ticks < 0:
            raise ValueError(f"delay_ticks must be 0 or more, got {self.delay_ticks}")
        object.__setattr__(self, "delay_ticks", int(self.delay_ticks))
        object.__setattr__(self, "noise_seed", int(self.noise_seed))

    def plant_arguments(self, dof: int) -> PlantArguments:
        """These parameters as the plant builders' arguments for a robot of ``dof`` joints
        (the one mapping: the single environment's plant and the batch's worlds use it)."""
        friction = None
        if self.viscous_friction > 0 or self.coulomb_friction > 0:
            friction = ViscousCoulombFriction(
                viscous=np.full(dof, self.viscous_friction),
                coulomb=np.full(dof, self.coulomb_friction),
            )
        return PlantArguments(
            mass_scale=self.mass_scale,
            payload_kg=self.payload_mass,
            friction=friction,
            sensors=JointSensors(
                position_noise_std=self.position_noise_std,
                velocity_noise_std=self.velocity_noise_std,
                seed=self.noise_seed,
            ),
            delay_ticks=self.delay_ticks,
            delay_start=DelayStart.ZERO_TORQUE,
        )

    def build(
        self,
        description: RobotDescription,
        model: RobotModel,
        *,
        timestep: float = 1e-3,
        kind: PlantKind = PlantKind.RIGID_BODY,
        integrator: RigidBodyIntegrator = RigidBodyIntegrator.SEMI_IMPLICIT_EULER,
    ) -> SimulatedPlant:
        """This plant, built by :func:`~roboctl.experiments.setup.build_plant` from
        :meth:`plant_arguments`: ``model`` scaled and loaded, with these friction and
        sensors, behind a delay when ``delay_ticks`` (the drives start disabled).

        Args:
            description: The robot ``model`` was built from.
            model: The nominal model the parameters are relative to (not modified).
            timestep: Integration step [s].
            kind: The physics (``EnvConfig.plant_kind``): the rigid-body model (default) or
                MuJoCo (the batched environments' physics).
            integrator: Integration scheme of the rigid-body plant (semi-implicit Euler: 3-4×
                cheaper than RK4 and energy-stable, which is what an RL sample budget wants);
                MuJoCo uses its own.
        """
        arguments = self.plant_arguments(model.dof)
        return build_plant(
            description,
            model,
            kind=kind,
            timestep=timestep,
            friction=arguments.friction,
            mass_scale=arguments.mass_scale,
            payload_kg=arguments.payload_kg,
            sensors=arguments.sensors,
            delay_ticks=arguments.delay_ticks,
            delay_start=arguments.delay_start,
            integrator=integrator,
        )
