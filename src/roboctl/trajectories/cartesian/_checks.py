"""Argument checks for Cartesian trajectories' constructors (never called per sample)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from roboctl.trajectories.cartesian.time_scaling import TimeScaling
from roboctl.types import FloatArray

# A rotation matrix built from user data or a chain of products is orthonormal to ~1e-15;
# 1e-9 accepts every such matrix and rejects anything that is not a rotation.
_ROTATION_TOLERANCE = 1e-9


def check_rotation(name: str, value: object) -> FloatArray:
    """Return ``value`` as a (3, 3) float rotation matrix, or raise a one-line ValueError."""
    R = np.array(value, dtype=float)
    if R.shape != (3, 3) or not np.isfinite(R).all():
        raise ValueError(f"{name} must be a finite (3, 3) rotation matrix, got shape {R.shape}")
    if (
        np.abs(R.T @ R - np.eye(3)).max() > _ROTATION_TOLERANCE
        or abs(np.linalg.det(R) - 1.0) > _ROTATION_TOLERANCE
    ):
        raise ValueError(
            f"{name} is not a rotation matrix (Rᵀ R ≠ I or det R ≠ 1); build it with "
            "pin.exp3, pin.Quaternion(...).matrix() or pin.SE3.Random().rotation"
        )
    return R


def check_pose(name: str, value: object) -> pin.SE3:
    """Return a copy of ``value`` if it is a finite ``pin.SE3`` with a proper rotation."""
    if not isinstance(value, pin.SE3):
        raise ValueError(
            f"{name} must be a pinocchio.SE3 (tool pose in the world), got {type(value).__name__}"
        )
    translation = np.array(value.translation, dtype=float)
    if not np.isfinite(translation).all():
        raise ValueError(f"{name} has a non-finite translation {translation.tolist()} m")
    return pin.SE3(check_rotation(f"{name}.rotation", value.rotation), translation)


def check_scaling(value: object) -> TimeScaling:
    """Return ``value`` if it is a TimeScaling with a positive finite duration."""
    if not isinstance(value, TimeScaling):
        raise ValueError(
            f"scaling must be a TimeScaling (e.g. QuinticScaling(duration)), "
            f"got {type(value).__name__}"
        )
    if not (math.isfinite(value.duration) and value.duration > 0):
        raise ValueError(f"scaling.duration must be positive and finite, got {value.duration}")
    return value


def check_time(name: str, value: float) -> float:
    """Return ``value`` as a float if finite."""
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite time in seconds, got {value}")
    return float(value)
