"""Published joint limits of a robot."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roboctl._validation import as_vector
from roboctl.types import FloatArray

_LIMITS = (
    "position_min",
    "position_max",
    "velocity_max",
    "torque_max",
    "acceleration_max",
    "jerk_max",
    "torque_rate_max",
)


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits; ``inf`` where a limit is not published.

    Attributes:
        position_min: Lower joint positions [rad], shape (n,).
        position_max: Upper joint positions [rad], shape (n,).
        velocity_max: Velocity magnitudes [rad/s], shape (n,).
        torque_max: Torque magnitudes [N·m], shape (n,).
        acceleration_max: Acceleration magnitudes [rad/s²], shape (n,).
        jerk_max: Jerk magnitudes [rad/s³], shape (n,).
        torque_rate_max: Torque-rate magnitudes [N·m/s], shape (n,).
        soft_position_min: Where the safety layer's lower position wall starts [rad], (n,)
            (a URDF's ``<safety_controller>``); ``None`` for its default margin.
        soft_position_max: Where the upper wall starts [rad], (n,); ``None`` likewise.
    """

    position_min: FloatArray
    position_max: FloatArray
    velocity_max: FloatArray
    torque_max: FloatArray
    acceleration_max: FloatArray
    jerk_max: FloatArray
    torque_rate_max: FloatArray
    soft_position_min: FloatArray | None = None
    soft_position_max: FloatArray | None = None

    def __post_init__(self) -> None:
        n = np.size(self.position_min)
        for name in _LIMITS:
            value = as_vector(name, getattr(self, name), n, finite=False)
            if np.isnan(value).any():
                raise ValueError(f"joint limit {name} contains NaN: {value.tolist()}")
            if name != "position_min" and name != "position_max" and (value <= 0).any():
                raise ValueError(f"joint limit {name} must be positive, got {value.tolist()}")
            object.__setattr__(self, name, value)
        if (self.soft_position_min is None) != (self.soft_position_max is None):
            raise ValueError("give both soft_position_min and soft_position_max, or neither")
        if self.soft_position_min is not None and self.soft_position_max is not None:
            lo = as_vector("soft_position_min", self.soft_position_min, n, finite=False)
            hi = as_vector("soft_position_max", self.soft_position_max, n, finite=False)
            if not ((self.position_min <= lo) & (lo < hi) & (hi <= self.position_max)).all():
                raise ValueError(
                    "soft position limits must lie inside the position limits, lower below "
                    f"upper; got [{lo.tolist()}, {hi.tolist()}]"
                )
            object.__setattr__(self, "soft_position_min", lo)
            object.__setattr__(self, "soft_position_max", hi)
        if (self.position_min >= self.position_max).any():
            raise ValueError(
                "position_min must be below position_max for every joint, got "
                f"{self.position_min.tolist()} and {self.position_max.tolist()}"
            )

    @classmethod
    def unlimited(cls, dof: int) -> JointLimits:
        """Limits that never bind, for robots without published limits."""
        inf = np.full(dof, np.inf)
        return cls(-inf, inf, inf, inf, inf, inf, inf)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return int(self.position_min.size)

    def contains_position(self, q: FloatArray) -> bool:
        """Whether joint positions ``q`` [rad] lie within the position limits."""
        return bool(((q >= self.position_min) & (q <= self.position_max)).all())
