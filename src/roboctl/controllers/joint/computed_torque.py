"""Computed-torque (inverse-dynamics) control, one recursive Newton–Euler pass per tick."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from roboctl._validation import check_state
from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.pd_gravity import (
    _NO_FRICTION,
    _OTHER_FRICTION,
    FrictionVelocity,
    _checked_friction,
    _outer_loop,
    _pd_constants,
    _size_error,
)
from roboctl.controllers.references import joint_reference
from roboctl.models.friction import JointFriction
from roboctl.models.robot_model import RobotModel
from roboctl.types import Reference, RobotState, TorqueCommand

#: Default natural frequency [rad/s] of the error dynamics (critically damped).
_NATURAL_FREQUENCY = 20.0


class ComputedTorqueController:
    """``τ = M(q) (q̈_ref + Kp e + Kd ė) + C(q, q̇) q̇ + g(q) [+ τ_f]``, ``e = q_ref − q``.

    Evaluated as one recursive Newton–Euler pass, ``τ = RNEA(q, q̇, q̈_ref + Kp e + Kd ė)``,
    which is exactly that sum (armature included) without forming ``M``. On an exact model the
    closed loop is ``M (ë + Kd ė + Kp e) = 0``, and ``M`` is invertible, so every joint's
    error obeys ``ë + Kd ė + Kp e = 0`` independently of the others.

    Args:
        model: The model whose inverse dynamics are used.
        gains: Outer-loop gains in acceleration units, ``Kp`` [1/s²] and ``Kd`` [1/s] (the law
            multiplies them by ``M(q)``, so they need no inertia scaling); see
            :meth:`default_gains` and :meth:`PDGains.from_natural_frequency`.
        friction: Friction law to compensate on top; ``None`` for none.
        friction_velocity: Which velocity the friction law is evaluated at (see
            :class:`~roboctl.controllers.joint.pd_gravity.FrictionVelocity`).
    """

    requires: Capability = Capability.MODEL | Capability.JOINT_REFERENCE

    def __init__(
        self,
        model: RobotModel,
        gains: PDGains,
        *,
        friction: JointFriction | None = None,
        friction_velocity: FrictionVelocity = FrictionVelocity.REFERENCE,
    ) -> None:
        self.model = model
        self.gains = gains.for_dof(model.dof)
        self.friction = _checked_friction(model, friction, friction_velocity)
        self.friction_velocity = friction_velocity
        self._constants, self._friction_mode = _pd_constants(
            self.gains, friction, friction_velocity
        )
        # A friction law the kernel cannot fuse is evaluated by its own ``torque`` after it.
        self._unfused_friction = friction if self._friction_mode == _OTHER_FRICTION else None
        self._fused_friction = self._friction_mode not in (_NO_FRICTION, _OTHER_FRICTION)
        self._on_reference = friction_velocity is FrictionVelocity.REFERENCE
        # The kernel's outputs, rows [q̈ of the outer loop, fused friction torque]; the rows
        # are views made once, so a tick passes them to Pinocchio and NumPy without slicing.
        self._work = np.zeros((2, model.dof))
        self._acceleration, self._friction_torque = self._work
        # The law's own Pinocchio workspace, called directly on the hot path: the model's
        # per-call argument checks and copies cost as much as the dynamics on a 7-joint arm
        # (the state is checked at reset, and the engine checks every layer's joints before
        # the first tick).
        self._pin_model = model.pinocchio_model
        self._data = self._pin_model.createData()

    @staticmethod
    def default_gains(model: RobotModel) -> PDGains:
        """Critically damped ``ω = 20`` [rad/s] on every joint of ``model``: ``Kp = 400``
        [1/s²], ``Kd = 40`` [1/s]. ``ω dt = 0.02`` at 1 kHz, so the zero-order hold barely
        shows. No inertia scaling: the law already multiplies by ``M(q)``."""
        return PDGains.from_natural_frequency(_NATURAL_FREQUENCY, 1.0).for_dof(model.dof)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.model.dof

    def reset(self, state: RobotState) -> None:
        """Check the state fits the model; the law has no memory to clear."""
        check_state("ComputedTorqueController", state, self.model.dof)

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m]; MissingJointReference for anything but a JointReference."""
        ref = joint_reference(ref, "ComputedTorqueController")
        q, v = state.q, state.v
        if _outer_loop(self._constants, q, v, ref.q, ref.v, ref.a, self._friction_mode, self._work):
            raise _size_error("ComputedTorqueController", self.model.dof, q, v, *ref[1:])
        tau = pin.rnea(self._pin_model, self._data, q, v, self._acceleration)  # a fresh array
        if self._fused_friction:
            tau += self._friction_torque
        elif self._unfused_friction is not None:
            tau += self._unfused_friction.torque(ref.v if self._on_reference else v)
        return TorqueCommand(tau)
