"""A simulated wrist force/torque sensor."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from roboctl.types import FloatArray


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
    """

    force_noise_std: float = 0.0
    torque_noise_std: float = 0.0
    bias: FloatArray = field(default_factory=lambda: np.zeros(6))
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("force_noise_std", "torque_noise_std"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {value}")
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
