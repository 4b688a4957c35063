"""A circular arc of the tool position, with fixed or tangent-following orientation."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from roboctl._validation import ArrayLike, as_vector
from roboctl.trajectories.cartesian._checks import (
    check_rotation,
    check_scaling,
    check_time,
)
from roboctl.trajectories.cartesian.circle_orientation import CircleOrientation
from roboctl.trajectories.cartesian.time_scaling import TimeScaling
from roboctl.types import CartesianReference

# A direction whose component in the circle's plane is below this fraction of its length is
# too close to the axis to define the zero angle reliably.
_MIN_IN_PLANE = 1e-6


class CircleTrajectory:
    """Move the tool origin along an arc of a circle, ``θ = θ₀ + s Δθ``.

    The circle has centre ``c`` [m], unit axis ``n`` and radius ``r`` [m], all in the world
    frame. Angles are measured about ``n`` (right hand) from the in-plane unit vector ``u``
    (``reference_direction`` projected onto the plane), with ``w = n × u``:
    ``p(θ) = c + r (cos θ u + sin θ w)``. By the chain rule, with ``θ̇ = ṡ Δθ`` and
    ``θ̈ = s̈ Δθ``: ``ṗ = p'(θ) θ̇`` and ``p̈ = p''(θ) θ̇² + p'(θ) θ̈``, where
    ``p'(θ) = r (−sin θ u + cos θ w)`` and ``p'' = −r (cos θ u + sin θ w)``.

    Orientation: with :attr:`CircleOrientation.FIXED` the tool keeps ``rotation``; with
    :attr:`CircleOrientation.TANGENT` it is ``R(θ) = exp((θ − θ₀) n) rotation``, so
    ``ω = θ̇ n`` and ``ω̇ = θ̈ n`` (world axes).

    Args:
        center: Centre of the circle [m], world frame, (3,).
        axis: Normal of the circle's plane, world frame, (3,); normalised here. A positive
            ``sweep_angle`` turns counter-clockwise about it.
        radius: Radius [m], positive.
        start_angle: Angle ``θ₀`` [rad] of the start point, from ``u`` about ``axis``.
        sweep_angle: Signed arc ``Δθ`` [rad] travelled; ``2π`` is a full circle.
        scaling: Time law ``s(t)`` (e.g. :class:`QuinticScaling`).
        rotation: Tool rotation [-] in the world at the start point, (3, 3); identity if
            ``None``.
        orientation: Orientation law along the arc.
        reference_direction: World direction (3,) of angle zero, projected onto the plane;
            ``None`` picks world x (world y if the axis is within ~25° of x).
        t_start: Time [s] the motion starts; the start pose is held before it.
    """

    def __init__(
        self,
        center: ArrayLike,
        axis: ArrayLike,
        radius: float,
        start_angle: float,
        sweep_angle: float,
        scaling: TimeScaling,
        *,
        rotation: ArrayLike | None = None,
        orientation: CircleOrientation = CircleOrientation.FIXED,
        reference_direction: ArrayLike | None = None,
        t_start: float = 0.0,
    ) -> None:
        self.center = as_vector("center", center, 3).copy()
        n = as_vector("axis", axis, 3)
        norm = float(np.linalg.norm(n))
        if norm == 0.0:
            raise ValueError("axis must be a non-zero world vector normal to the circle's plane")
        self.axis = n / norm
        if not (math.isfinite(radius) and radius > 0):
            raise ValueError(f"radius must be a positive number of metres, got {radius}")
        self.radius = float(radius)
        self.start_angle = check_time("start_angle", start_angle)
        self.sweep_angle = check_time("sweep_angle", sweep_angle)
        self.scaling = check_scaling(scaling)
        if not isinstance(orientation, CircleOrientation):
            raise ValueError(
                f"orientation must be a CircleOrientation "
                f"({', '.join(o.name for o in CircleOrientation)}), got {orientation!r}"
            )
        self.orientation = orientation
        self.rotation = np.eye(3) if rotation is None else check_rotation("rotation", rotation)
        self.t_start = check_time("t_start", t_start)
        self._u = self._zero_angle_direction(reference_direction)
        self._w = np.cross(self.axis, self._u)
        self._zeros3 = np.zeros(3)

    def _zero_angle_direction(self, reference_direction: ArrayLike | None) -> np.ndarray:
        if reference_direction is None:
            x = np.array([1.0, 0.0, 0.0])
            reference = x if abs(self.axis @ x) < 0.9 else np.array([0.0, 1.0, 0.0])
        else:
            reference = as_vector("reference_direction", reference_direction, 3)
        in_plane = reference - (reference @ self.axis) * self.axis
        length = float(np.linalg.norm(in_plane))
        if length <= _MIN_IN_PLANE * float(np.linalg.norm(reference)) or length == 0.0:
            raise ValueError(
                "reference_direction is parallel to axis; pass a direction that has a "
                "component in the circle's plane"
            )
        return in_plane / length

    @property
    def duration(self) -> float:
        """End time of the motion [s] (``t_start + scaling.duration``)."""
        return self.t_start + self.scaling.duration

    def point(self, angle: float) -> np.ndarray:
        """Position [m] in the world of the circle's point at ``angle`` [rad] (about the
        axis, from the zero-angle direction)."""
        return self.center + self.radius * (math.cos(angle) * self._u + math.sin(angle) * self._w)

    def sample(self, t: float) -> CartesianReference:
        """Tool pose, world-aligned twist and acceleration at time ``t`` [s]."""
        s, s_dot, s_ddot = self.scaling.evaluate(t - self.t_start)
        sweep = self.sweep_angle
        theta = self.start_angle + s * sweep
        theta_dot = s_dot * sweep
        theta_ddot = s_ddot * sweep
        c, si = math.cos(theta), math.sin(theta)
        r, u, w = self.radius, self._u, self._w
        radial = r * (c * u + si * w)  # p − c
        tangent = r * (c * w - si * u)  # dp/dθ
        linear_velocity = theta_dot * tangent
        linear_acceleration = theta_ddot * tangent - (theta_dot * theta_dot) * radial
        if self.orientation is CircleOrientation.TANGENT:
            n = self.axis
            R = pin.exp3((s * sweep) * n) @ self.rotation
            angular_velocity = theta_dot * n
            angular_acceleration = theta_ddot * n
        else:
            R = self.rotation
            angular_velocity = angular_acceleration = self._zeros3
        return CartesianReference(
            t=t,
            pose=pin.SE3(R, self.center + radial),
            twist=np.concatenate((linear_velocity, angular_velocity)),
            acceleration=np.concatenate((linear_acceleration, angular_acceleration)),
        )
