"""A simulated wrist force/torque sensor."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from roboctl.types import FloatArray

#: Rated force range [N] of the default sensor: a wrist sensor for a 3–7 kg payload arm
#: (ATI Mini45: 290 N in x and y; the norm is bounded here, so the lower, lateral figure).
RATED_FORCE = 290.0
#: Rated moment range [N·m] of the default sensor (ATI Mini45: 10 N·m about x and y).
RATED_MOMENT = 10.0


@dataclass(frozen=True)
class ForceTorqueSensor:
    """How the tool wrench is measured: truth plus a constant bias plus seeded Gaussian noise.

    The simulated reading is already expressed in world axes at the tool origin (a real
    sensor reads in its own frame; see ``roboctl.estimators.ForceTorqueConditioner``).

    Attributes:
        force_noise_std: Standard deviation of each force component [N].
        torque_noise_std: Standard deviation of each torque component [N·m].
        bias: Constant offset added to every reading [N, N·m], (6,).
        seed: Seed of the noise generator.
        rated_force: Force norm [N] up to which readings are calibrated; beyond it the
            sensor (and the arm) is overloaded: the safety layer's default ``force_max``.
        rated_moment: Moment norm [N·m] of the rated range: the default ``moment_max``.
    """

    force_noise_std: float = 0.0
    torque_noise_std: float = 0.0
    bias: FloatArray = field(default_factory=lambda: np.zeros(6))
    seed: int = 0
    rated_force: float = RATED_FORCE
    rated_moment: float = RATED_MOMENT

    def __post_init__(self) -> None:
        for name in ("force_noise_std", "torque_noise_std"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {value}")
        for name in ("rated_force", "rated_moment"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(
                    f"{name} must be a positive number (the sensor's rated range), got {value}"
                )
        bias = np.asarray(self.bias, dtype=float)
        if bias.shape != (6,) or not np.isfinite(bias).all():
            raise ValueError(f"bias must be 6 finite numbers [N, N·m], got {bias.tolist()}")
        object.__setattr__(self, "bias", bias)

    def generator(self) -> np.random.Generator:
        """A fresh noise generator at the configured seed."""
        return np.random.default_rng(self.seed)

    def measure(self, wrench: FloatArray, rng: np.random.Generator) -> FloatArray:
        """A reading of the true ``wrench`` [N, N·m]."""
        reading = wrench + self.bias
        if self.force_noise_std > 0 or self.torque_noise_std > 0:
            std = np.repeat([self.force_noise_std, self.torque_noise_std], 3)
            reading = reading + rng.normal(0.0, 1.0, 6) * std
        return reading
