"""PD control with gravity compensation and optional friction compensation."""

from __future__ import annotations

import enum

import numpy as np
import pinocchio as pin

from roboctl._numba import kernel
from roboctl._validation import check_state
from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import PDGains
from roboctl.controllers.references import joint_reference
from roboctl.errors import DimensionMismatch
from roboctl.models.friction import JointFriction, SigmoidFriction, sigmoid_term
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand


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
        self.friction = _checked_friction(model, friction, friction_velocity)
        self.friction_velocity = friction_velocity
        self._constants, self._friction_mode = _pd_constants(
            self.gains, friction, friction_velocity
        )
        # A friction law the kernel cannot fuse is evaluated by its own ``torque`` after it.
        self._unfused_friction = friction if self._friction_mode == _OTHER_FRICTION else None
        self._on_reference = friction_velocity is FrictionVelocity.REFERENCE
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
        q, v = state.q, state.v
        tau = pin.computeGeneralizedGravity(self._pin_model, self._data, q)  # a fresh array
        if _add_pd_terms(self._constants, q, v, ref.q, ref.v, self._friction_mode, tau):
            raise _size_error("PDGravityController", tau.size, q, v, ref.q, ref.v)
        if self._unfused_friction is not None:
            tau += self._unfused_friction.torque(ref.v if self._on_reference else v)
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


# The friction a joint law's kernel adds, chosen once at construction: none, Gaz's sigmoid
# (fused into the kernel) at the reference or the measured velocity, or any other
# JointFriction (its own ``torque`` call after the kernel).
_NO_FRICTION, _SIGMOID_AT_REFERENCE, _SIGMOID_AT_MEASURED, _OTHER_FRICTION = 0, 1, 2, 3
#: Rows of a law's constants array (see :func:`_pd_constants`) where the sigmoid's start.
_FRICTION_ROW = 2


def _pd_constants(
    gains: PDGains, friction: JointFriction | None, velocity: FrictionVelocity
) -> tuple[FloatArray, int]:
    """The kernels' constants, rows ``[Kp, Kd]`` then the sigmoid friction's
    :attr:`~roboctl.models.friction.SigmoidFriction.tanh_form` (zeros without one), and the
    friction mode; one array so that a kernel call passes one argument for all of them (each
    array argument costs ≈ 0.1 µs in Numba's dispatch)."""
    n = gains.kp.size
    constants = np.zeros((_FRICTION_ROW + 4, n))
    constants[0], constants[1] = gains.kp, gains.kd
    if friction is None:
        return constants, _NO_FRICTION
    if not isinstance(friction, SigmoidFriction):
        return constants, _OTHER_FRICTION
    constants[_FRICTION_ROW:] = friction.tanh_form
    on_reference = velocity is FrictionVelocity.REFERENCE
    return constants, _SIGMOID_AT_REFERENCE if on_reference else _SIGMOID_AT_MEASURED


#: What a joint law's kernel checks the length of, in this order (see :func:`_size_error`).
_INPUT_NAMES = ("state.q", "state.v", "reference.q", "reference.v", "reference.a")


def _size_error(law: str, dof: int, *inputs: FloatArray) -> DimensionMismatch:
    """The DimensionMismatch for the first of ``inputs`` (named by ``_INPUT_NAMES``) that
    has not ``dof`` entries: a kernel reports a wrong length instead of reading past an array
    (compiled code checks no bounds), and the law raises this."""
    for name, value in zip(_INPUT_NAMES, inputs, strict=False):
        if np.shape(value) != (dof,):
            return DimensionMismatch(f"{law} {name}", (dof,), np.shape(value))
    raise AssertionError("a kernel reported a wrong length that none of its inputs has")


_sigmoid = kernel(sigmoid_term)


@kernel
def _friction_term(
    constants: FloatArray, mode: int, v_ref: FloatArray, v: FloatArray, i: int
) -> float:
    """Joint ``i``'s fused friction torque [N·m] for ``mode`` (0 unless a sigmoid's)."""
    if mode == _SIGMOID_AT_REFERENCE:
        return _sigmoid(constants[_FRICTION_ROW:], v_ref[i], i)
    if mode == _SIGMOID_AT_MEASURED:
        return _sigmoid(constants[_FRICTION_ROW:], v[i], i)
    return 0.0


@kernel
def _add_pd_terms(
    constants: FloatArray,
    q: FloatArray,
    v: FloatArray,
    q_ref: FloatArray,
    v_ref: FloatArray,
    mode: int,
    tau: FloatArray,
) -> int:
    """``tau += Kp (q_ref − q) + Kd (v_ref − v) [+ τ_f]`` in place, in the NumPy code's order
    of operations (one compiled call for the five NumPy calls it replaces); 0, or the 1-based
    position of the first of ``q, v, q_ref, v_ref`` of another length than ``tau``."""
    n = tau.size
    if q.size != n:
        return 1
    if v.size != n:
        return 2
    if q_ref.size != n:
        return 3
    if v_ref.size != n:
        return 4
    for i in range(n):
        t = tau[i] + constants[0, i] * (q_ref[i] - q[i])
        t += constants[1, i] * (v_ref[i] - v[i])
        if mode != _NO_FRICTION:
            t += _friction_term(constants, mode, v_ref, v, i)
        tau[i] = t
    return 0


@kernel
def _outer_loop(
    constants: FloatArray,
    q: FloatArray,
    v: FloatArray,
    q_ref: FloatArray,
    v_ref: FloatArray,
    a_ref: FloatArray,
    friction_mode: int,
    work: FloatArray,
) -> int:
    """Computed torque's ``work[0] = Kp (q_ref − q) + Kd (v_ref − v) + a_ref`` and
    ``work[1]`` the fused friction torque (constants as :func:`_pd_constants`), in the NumPy
    code's order of operations: one compiled call for the five NumPy calls of the outer loop
    and the five of the friction law. Here, next to the kernel it calls, because Numba's disk
    cache notices a change of a kernel's own file only. Returns 0, or as :func:`_check_sizes`."""
    status = _check_sizes(q, v, q_ref, v_ref, a_ref, work.shape[1])
    if status:
        return status
    for i in range(q.size):
        a = constants[0, i] * (q_ref[i] - q[i])
        a += constants[1, i] * (v_ref[i] - v[i])
        a += a_ref[i]
        work[0, i] = a
        work[1, i] = _friction_term(constants, friction_mode, v_ref, v, i)
    return 0


@kernel
def _check_sizes(
    q: FloatArray, v: FloatArray, q_ref: FloatArray, v_ref: FloatArray, a_ref: FloatArray, n: int
) -> int:
    """0 if the five joint arrays of a tick have ``n`` entries, else the 1-based position of
    the first that has not (in ``_INPUT_NAMES``' order), for :func:`_size_error`."""
    if q.size != n:
        return 1
    if v.size != n:
        return 2
    if q_ref.size != n:
        return 3
    if v_ref.size != n:
        return 4
    if a_ref.size != n:
        return 5
    return 0
