"""Joint sensor models: encoders with quantisation and noise, velocity with noise."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roboctl.types import FloatArray


@dataclass(frozen=True)
class JointSensors:
    """How joint positions and velocities are measured.

    The defaults are ideal sensors. Noise is Gaussian, drawn from a generator seeded with
    ``seed``, so a run is reproducible.

    Attributes:
        encoder_resolution: Encoder quantum [rad]; 0 for none. Positions are rounded to it.
        position_noise_std: Standard deviation of additive position noise [rad].
        velocity_noise_std: Standard deviation of additive velocity noise [rad/s].
        seed: Seed of the noise generator.
    """

    encoder_resolution: float = 0.0
    position_noise_std: float = 0.0
    velocity_noise_std: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("encoder_resolution", "position_noise_std", "velocity_noise_std"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {value}")

    @classmethod
    def from_counts(
        cls,
        counts_per_rev: int,
        *,
        position_noise_std: float = 0.0,
        velocity_noise_std: float = 0.0,
        seed: int = 0,
    ) -> JointSensors:
        """Sensors with an encoder of ``counts_per_rev`` counts per revolution.

        Args:
            counts_per_rev: Encoder counts per joint revolution (after any gearing).
            position_noise_std: Position noise [rad].
            velocity_noise_std: Velocity noise [rad/s].
            seed: Noise seed.
        """
        if counts_per_rev <= 0:
            raise ValueError(f"counts_per_rev must be positive, got {counts_per_rev}")
        return cls(
            encoder_resolution=2 * np.pi / counts_per_rev,
            position_noise_std=position_noise_std,
            velocity_noise_std=velocity_noise_std,
            seed=seed,
        )

    @property
    def is_ideal(self) -> bool:
        """Whether readings equal the true state."""
        return (
            self.encoder_resolution == 0
            and self.position_noise_std == 0
            and (self.velocity_noise_std == 0)
        )

    def generator(self) -> np.random.Generator:
        """A fresh noise generator at the configured seed."""
        return np.random.default_rng(self.seed)

    def measure(
        self, q: FloatArray, v: FloatArray, rng: np.random.Generator
    ) -> tuple[FloatArray, FloatArray]:
        """Sensor readings ``(q_meas [rad], v_meas [rad/s])`` of the true ``(q, v)``."""
        # New arrays either way, each made once: by the noise's addition or the encoder's
        # rounding where there is one (the same arithmetic as a copy and ``+=``), else a copy.
        q_meas = q
        if self.position_noise_std > 0:
            q_meas = q + rng.normal(0.0, self.position_noise_std, q.shape)
        if self.encoder_resolution > 0:
            q_meas = np.round(q_meas / self.encoder_resolution) * self.encoder_resolution
        if q_meas is q:
            q_meas = q.copy()
        if self.velocity_noise_std > 0:
            v_meas = v + rng.normal(0.0, self.velocity_noise_std, v.shape)
        else:
            v_meas = v.copy()
        return q_meas, v_meas
