"""Computed-torque (inverse-dynamics) control, one recursive Newton–Euler pass per tick."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import (
    _broadcast_fields,
    _gain_vector,
    _matching_sizes,
    _positive_number,
)
from roboctl.controllers.joint.pd_gravity import FrictionVelocity, _checked_friction
from roboctl.models.friction import JointFriction
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand

_FIELDS = ("kp", "kd")


@dataclass(frozen=True, kw_only=True)
class ComputedTorqueGains:
    """Outer-loop gains of computed torque, in acceleration units (the law multiplies them by
    ``M(q)``, so they need no inertia scaling). A scalar is used for every joint.

    Attributes:
        kp: ``Kp`` [1/s²], positive.
        kd: ``Kd`` [1/s], non-negative.
    """

    kp: FloatArray
    kd: FloatArray

    def __post_init__(self) -> None:
        kp = _gain_vector("kp", self.kp, allow_zero=False)
        kd = _gain_vector("kd", self.kd, allow_zero=True)
        _matching_sizes({"kp": kp, "kd": kd})
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "kd", kd)

    def for_dof(self, dof: int) -> ComputedTorqueGains:
        """The gains broadcast to ``dof`` joints; InvalidGains if they do not fit."""
        return ComputedTorqueGains(**_broadcast_fields(self, _FIELDS, dof))

    @classmethod
    def from_natural_frequency(
        cls, natural_frequency: float, damping_ratio: float = 1.0
    ) -> ComputedTorqueGains:
        """``Kp = ω²`` [1/s²], ``Kd = 2ζω`` [1/s]: each joint's error obeys
        ``ë + 2ζω ė + ω² e = 0`` on an exact model.

        Args:
            natural_frequency: ``ω`` [rad/s], positive.
            damping_ratio: ``ζ``, non-negative (1 is critical damping).
        """
        omega = _positive_number("natural_frequency", natural_frequency)
        zeta = _positive_number("damping_ratio", damping_ratio, allow_zero=True)
        return cls(kp=np.array([omega**2]), kd=np.array([2.0 * zeta * omega]))

    @classmethod
    def defaults(cls, model: RobotModel) -> ComputedTorqueGains:
        """Critically damped ``ω = 20`` rad/s on every joint of ``model``: ``ω dt = 0.02``
        at 1 kHz, so the zero-order hold barely shows. No inertia scaling: the law already
        multiplies by ``M(q)``."""
        gains = cls.from_natural_frequency(20.0, 1.0)
        return gains.for_dof(model.dof)


class ComputedTorqueController:
    """``τ = M(q) (q̈_ref + Kp e + Kd ė) + C(q, q̇) q̇ + g(q) [+ τ_f]``, ``e = q_ref − q``.

    Evaluated as one recursive Newton–Euler pass, ``τ = RNEA(q, q̇, q̈_ref + Kp e + Kd ė)``,
    which is exactly that sum (armature included) without forming ``M``. On an exact model the
    closed loop is ``M (ë + Kd ė + Kp e) = 0``, and ``M`` is invertible, so every joint's
    error obeys ``ë + Kd ė + Kp e = 0`` independently of the others.

    Args:
        model: The model whose inverse dynamics are used.
        gains: Outer-loop gains [1/s², 1/s].
        friction: Friction law to compensate on top; ``None`` for none.
        friction_velocity: Which velocity the friction law is evaluated at (see
            :class:`~roboctl.controllers.joint.pd_gravity.FrictionVelocity`).
    """

    requires: ClassVar[Capability] = Capability.MODEL

    def __init__(
        self,
        model: RobotModel,
        gains: ComputedTorqueGains,
        *,
        friction: JointFriction | None = None,
        friction_velocity: FrictionVelocity = FrictionVelocity.REFERENCE,
    ) -> None:
        self.model = model
        self.gains = gains.for_dof(model.dof)
        self._kp = self.gains.kp
        self._kd = self.gains.kd
        self.friction = _checked_friction(model, friction, friction_velocity)
        self.friction_velocity = friction_velocity
        self._friction_on_reference = friction_velocity is FrictionVelocity.REFERENCE

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.model.dof

    def reset(self, state: RobotState) -> None:
        """Check the state fits the model; the law has no memory to clear."""
        self.model.check_q(state.q)
        self.model.check_v(state.v)

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m]."""
        q, v = state.q, state.v
        a = self._kp * (ref.q - q)
        a += self._kd * (ref.v - v)
        a += ref.a
        tau = self.model.inverse_dynamics(q, v, a)
        if self.friction is not None:
            tau += self.friction.torque(ref.v if self._friction_on_reference else v)
        return TorqueCommand(tau)
