"""PD control with gravity compensation and optional friction compensation."""

from __future__ import annotations

import enum

import numpy as np
import pinocchio as pin

from roboctl._validation import check_state
from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import PDGains
from roboctl.controllers.references import joint_reference
from roboctl.errors import DimensionMismatch
from roboctl.models.friction import JointFriction
from roboctl.models.robot_model import RobotModel
from roboctl.types import Reference, RobotState, TorqueCommand


class FrictionVelocity(enum.Enum):
    """The joint velocity a friction compensation ``τ_f(q̇)`` is evaluated at."""

    REFERENCE = "reference"
    """``τ_f(q̇_ref)``, the default: pure feedforward. It adds no velocity feedback, so it
    cannot destabilise the loop, and sensor noise never passes through the friction law
    (Gaz's sigmoid is steepest at rest, ``φ1 φ2 / 4`` ≈ 0.7–2 N·m·s/rad on the Panda; small
    next to a typical ``Kd``, but it is gain added on noise for nothing). It is off by the
    friction difference while the arm lags the reference, and it is zero at a setpoint."""
    MEASURED = "measured"
    """``τ_f(q̇)``: cancels the friction the joints actually feel, also off the reference and
    at rest under disturbances; but it is positive velocity feedback of slope ``τ_f'(q̇)``
    (it removes the joints' own friction damping) and feeds velocity noise through the law."""


class PDGravityController:
    """``τ = Kp (q_ref − q) + Kd (q̇_ref − q̇) + g(q) [+ τ_f(q̇_ref or q̇)]``.

    For a constant setpoint and an exact gravity model, ``V = ½ eᵀ Kp e + ½ q̇ᵀ M q̇`` has
    ``V̇ = −q̇ᵀ Kd q̇ ≤ 0``, so the arm settles at the setpoint with zero steady-state error
    (Takegaki & Arimoto, 1981). Tracking a moving reference leaves an error that grows with
    speed, since the law has no feedforward of ``M q̈_ref + C q̇_ref``; unmodelled joint
    friction adds to it, which the optional friction term removes.

    Args:
        model: The model whose gravity is compensated.
        gains: Joint stiffness [N·m/rad] and damping [N·m·s/rad] (torque units, e.g.
            :meth:`PDGains.critically_damped`).
        friction: Friction law to compensate (e.g. ``robot_description("panda").friction``,
            Gaz et al.'s sigmoid); ``None`` for no friction compensation.
        friction_velocity: Which velocity the friction law is evaluated at (default: the
            reference's, see :class:`FrictionVelocity`).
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
        self._kp = self.gains.kp
        self._kd = self.gains.kd
        self.friction = _checked_friction(model, friction, friction_velocity)
        self.friction_velocity = friction_velocity
        self._friction_on_reference = friction_velocity is FrictionVelocity.REFERENCE
        # The law's own Pinocchio workspace, called directly on the hot path: the model's
        # per-call argument checks and copies cost as much as the dynamics on a 7-joint arm
        # (the state is checked at reset, and the engine checks every layer's joints before
        # the first tick).
        self._pin_model = model.pinocchio_model
        self._data = self._pin_model.createData()

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.model.dof

    def reset(self, state: RobotState) -> None:
        """Check the state fits the model; the law has no memory to clear."""
        check_state("PDGravityController", state, self.model.dof)

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m]; MissingJointReference for anything but a JointReference."""
        ref = joint_reference(ref, "PDGravityController")
        q = state.q
        tau = pin.computeGeneralizedGravity(self._pin_model, self._data, q)  # a fresh array
        tau += self._kp * (ref.q - q)
        tau += self._kd * (ref.v - state.v)
        if self.friction is not None:
            tau += self.friction.torque(ref.v if self._friction_on_reference else state.v)
        return TorqueCommand(tau)

    def lyapunov(self, state: RobotState, q_setpoint: np.ndarray) -> float:
        """``V = ½ eᵀ Kp e + ½ q̇ᵀ M(q) q̇`` [J] for a constant setpoint ``q_setpoint``."""
        e = q_setpoint - state.q
        M = self.model.mass_matrix(state.q)
        return float(0.5 * e @ (self._kp * e) + 0.5 * state.v @ M @ state.v)


def _checked_friction(
    model: RobotModel, friction: JointFriction | None, velocity: FrictionVelocity
) -> JointFriction | None:
    """``friction`` if it fits ``model`` and ``velocity`` is a FrictionVelocity, else a
    one-line error (shared with the computed-torque law)."""
    if not isinstance(velocity, FrictionVelocity):
        raise TypeError(
            f"friction_velocity must be a FrictionVelocity member, got {velocity!r}; "
            f"choose one of {', '.join(m.name for m in FrictionVelocity)}"
        )
    if friction is not None and friction.dof != model.dof:
        raise DimensionMismatch("friction", (model.dof,), (friction.dof,))
    return friction
