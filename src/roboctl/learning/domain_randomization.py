"""DomainRandomization: a seeded distribution of plants, one drawn per training episode."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roboctl.learning.plant_parameters import PlantParameters

Interval = tuple[float, float]


def _interval(name: str, value: Interval, *, positive: bool = False) -> Interval:
    low, high = (float(x) for x in value)
    bad = not (np.isfinite(low) and np.isfinite(high) and low <= high)
    if bad or (low <= 0 if positive else low < 0):
        sign = "positive" if positive else "non-negative"
        raise ValueError(f"{name} must be a ({sign} low, high) pair with low <= high, got {value}")
    return low, high


@dataclass(frozen=True, kw_only=True)
class DomainRandomization:
    """Uniform ranges the plant's parameters are drawn from at every episode reset.

    A policy that has met many plants during training does not overfit to the one simulator
    it was trained on (Tobin et al. 2017; Peng et al. 2018): the masses, the unknown payload,
    the joint friction, the actuation latency and the sensor noise all change per episode.

    Attributes:
        mass_scale: Range of the factor on every body's mass and inertia [-].
        payload_mass: Range of the unknown tool payload [kg].
        viscous_friction: Range of viscous friction [N·m·s/rad] (same on every joint).
        coulomb_friction: Range of Coulomb friction [N·m] (same on every joint).
        delay_ticks: Inclusive range of the actuation delay [control ticks].
        position_noise_std: Range of the encoder noise [rad].
        velocity_noise_std: Range of the velocity noise [rad/s].
    """

    mass_scale: Interval = (0.8, 1.2)
    payload_mass: Interval = (0.0, 2.0)
    viscous_friction: Interval = (0.0, 0.5)
    coulomb_friction: Interval = (0.0, 0.5)
    delay_ticks: tuple[int, int] = (0, 1)
    position_noise_std: Interval = (0.0, 1e-3)
    velocity_noise_std: Interval = (0.0, 1e-2)

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "mass_scale", _interval("mass_scale", self.mass_scale, positive=True)
        )
        for name in (
            "payload_mass",
            "viscous_friction",
            "coulomb_friction",
            "position_noise_std",
            "velocity_noise_std",
        ):
            object.__setattr__(self, name, _interval(name, getattr(self, name)))
        low, high = self.delay_ticks
        if int(low) != low or int(high) != high or not 0 <= low <= high:
            raise ValueError(
                f"delay_ticks must be a (low, high) pair of whole ticks, 0 <= low <= high, "
                f"got {self.delay_ticks}"
            )
        object.__setattr__(self, "delay_ticks", (int(low), int(high)))

    def sample(self, rng: np.random.Generator) -> PlantParameters:
        """One plant drawn from the ranges with ``rng`` (the same generator state gives the
        same plant, sensor-noise seed included)."""
        return PlantParameters(
            mass_scale=float(rng.uniform(*self.mass_scale)),
            payload_mass=float(rng.uniform(*self.payload_mass)),
            viscous_friction=float(rng.uniform(*self.viscous_friction)),
            coulomb_friction=float(rng.uniform(*self.coulomb_friction)),
            delay_ticks=int(rng.integers(self.delay_ticks[0], self.delay_ticks[1] + 1)),
            position_noise_std=float(rng.uniform(*self.position_noise_std)),
            velocity_noise_std=float(rng.uniform(*self.velocity_noise_std)),
            noise_seed=int(rng.integers(2**31)),
        )
