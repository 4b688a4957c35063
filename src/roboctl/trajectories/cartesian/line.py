"""Straight-line position with geodesic (SLERP) orientation between two tool poses."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from roboctl.trajectories.cartesian._checks import check_pose, check_scaling, check_time
from roboctl.trajectories.cartesian.time_scaling import TimeScaling
from roboctl.types import CartesianReference


class LineTrajectory:
    """Move the tool from ``start`` to ``goal`` along a straight line while its orientation
    turns about one fixed axis (the SO(3) geodesic, i.e. SLERP).

    With ``s = s(t − t_start)`` from ``scaling``:

    * position ``p(s) = p₀ + s (p₁ − p₀)`` [m], world frame;
    * rotation ``R(s) = R₀ exp(s φ)`` with ``φ = log(R₀ᵀ R₁)`` (body axes of the start pose);
      the angle from the start grows as ``s |φ|`` about the constant world axis ``R₀ φ``.
      ``log`` picks the shorter way round (``|φ| ≤ π``); at exactly π the axis is ambiguous.

    Because ``exp(s φ) φ = φ``, the world angular velocity is ``ω = ṡ R₀ φ`` and its derivative
    ``ω̇ = s̈ R₀ φ``; the linear velocity is ``ṡ (p₁ − p₀)`` and the acceleration
    ``s̈ (p₁ − p₀)``. The reference is at rest at both ends for rest-to-rest scalings.

    Args:
        start: Tool pose in the world at ``t_start``.
        goal: Tool pose in the world at ``t_start + scaling.duration``.
        scaling: Time law ``s(t)`` (e.g. :class:`QuinticScaling`, :class:`TrapezoidalScaling`).
        t_start: Time [s] the motion starts; ``start`` is held before it.
    """

    def __init__(
        self, start: pin.SE3, goal: pin.SE3, scaling: TimeScaling, t_start: float = 0.0
    ) -> None:
        self.start = check_pose("start", start)
        self.goal = check_pose("goal", goal)
        self.scaling = check_scaling(scaling)
        self.t_start = check_time("t_start", t_start)
        self._p0 = np.array(self.start.translation)
        self._R0 = np.array(self.start.rotation)
        self._delta_p = np.array(self.goal.translation) - self._p0
        self._phi_body = np.array(pin.log3(self._R0.T @ self.goal.rotation))
        # [Δp; R₀φ]: the twist is ṡ times this and the acceleration s̈ times it.
        self._direction = np.concatenate([self._delta_p, self._R0 @ self._phi_body])

    @property
    def rotation_angle(self) -> float:
        """Total rotation angle ``|log(R₀ᵀ R₁)|`` [rad] from start to goal, in ``[0, π]``."""
        return float(np.linalg.norm(self._phi_body))

    @property
    def duration(self) -> float:
        """End time of the motion [s] (``t_start + scaling.duration``)."""
        return self.t_start + self.scaling.duration

    def sample(self, t: float) -> CartesianReference:
        """Tool pose, world-aligned twist and acceleration at time ``t`` [s]."""
        s, s_dot, s_ddot = self.scaling.evaluate(t - self.t_start)
        pose = pin.SE3(self._R0 @ pin.exp3(s * self._phi_body), self._p0 + s * self._delta_p)
        d = self._direction
        return CartesianReference(t=t, pose=pose, twist=s_dot * d, acceleration=s_ddot * d)
