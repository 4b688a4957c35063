"""PlantParameters: one concrete plant (masses, payload, friction, delay, sensor noise)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roboctl.models.friction import ViscousCoulombFriction
from roboctl.models.robot_model import Payload, RobotModel
from roboctl.plants.delayed_plant import DelayedPlant, DelayStart
from roboctl.plants.plant import Plant
from roboctl.plants.rigid_body_plant import RigidBodyIntegrator, RigidBodyPlant
from roboctl.plants.sensors import JointSensors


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

    def plant_model(self, model: RobotModel) -> RobotModel:
        """The rigid-body model of this plant: ``model`` scaled and loaded (a copy)."""
        if self.mass_scale == 1.0 and self.payload_mass == 0.0:
            return model
        payload = Payload(mass=self.payload_mass) if self.payload_mass > 0 else None
        return model.perturbed(
            mass_scale=self.mass_scale, inertia_scale=self.mass_scale, payload=payload
        )

    def build(
        self,
        model: RobotModel,
        *,
        timestep: float = 1e-3,
        integrator: RigidBodyIntegrator = RigidBodyIntegrator.SEMI_IMPLICIT_EULER,
    ) -> Plant:
        """A :class:`RigidBodyPlant` of this plant (wrapped in a delay when ``delay_ticks``).

        Args:
            model: The nominal model the parameters are relative to.
            timestep: Integration step [s].
            integrator: Integration scheme (semi-implicit Euler: 3-4× cheaper than RK4 and
                energy-stable, which is what an RL sample budget wants).
        """
        friction = None
        if self.viscous_friction > 0 or self.coulomb_friction > 0:
            friction = ViscousCoulombFriction(
                viscous=np.full(model.dof, self.viscous_friction),
                coulomb=np.full(model.dof, self.coulomb_friction),
            )
        sensors = JointSensors(
            position_noise_std=self.position_noise_std,
            velocity_noise_std=self.velocity_noise_std,
            seed=self.noise_seed,
        )
        plant: Plant = RigidBodyPlant(
            self.plant_model(model),
            timestep=timestep,
            integrator=integrator,
            friction=friction,
            sensors=sensors,
        )
        if self.delay_ticks > 0:
            # Drives start disabled: a policy must not learn to lean on a phantom hold.
            plant = DelayedPlant(plant, self.delay_ticks, start=DelayStart.ZERO_TORQUE)
        return plant
