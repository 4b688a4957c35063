"""Joint impedance: a spring–damper per joint about a moving joint reference."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from roboctl._numba import kernel
from roboctl._validation import ArrayLike, check_state
from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import (
    _broadcast_fields,
    _gain_vector,
    _matching_sizes,
    _positive_number,
    gain_inertia,
)
from roboctl.controllers.joint._polarised import PolarisedDynamics
from roboctl.controllers.joint.pd_gravity import _check_sizes, _size_error
from roboctl.controllers.references import joint_reference
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand

_FIELDS = ("stiffness", "damping")


class JointImpedanceFeedforward(enum.Enum):
    """What the joint impedance law adds to its spring–damper."""

    PD_PLUS = "pd_plus"
    """``M(q) q̈_d + C(q, q̇) q̇_d + g(q)`` (Paden & Panja's PD+), the default: the closed loop
    is ``M ë + (C + D) ė + K e = τ_ext`` about the moving reference, so the robot shows the
    commanded joint impedance while it tracks, and ``V = ½ ėᵀ M ė + ½ eᵀ K e`` obeys
    ``V̇ = −ėᵀ D ė + ėᵀ τ_ext`` (``Ṁ − 2C`` skew-symmetric)."""
    GRAVITY = "gravity"
    """``g(q)`` only, the simpler form: the same stiffness at rest, but a moving reference is
    tracked with an error that grows with speed (no inertial feedforward)."""


def check_feedforward(feedforward: object) -> None:
    """A one-line TypeError unless ``feedforward`` is a :class:`JointImpedanceFeedforward`."""
    if not isinstance(feedforward, JointImpedanceFeedforward):
        raise TypeError(
            f"feedforward must be a JointImpedanceFeedforward member, got {feedforward!r}; "
            f"choose one of {', '.join(m.name for m in JointImpedanceFeedforward)}"
        )


@dataclass(frozen=True, kw_only=True)
class JointImpedanceGains:
    """Joint stiffness and damping (a scalar is used for every joint).

    Attributes:
        stiffness: ``K`` per joint [N·m/rad], positive.
        damping: ``D`` per joint [N·m·s/rad], non-negative.
    """

    stiffness: FloatArray
    damping: FloatArray

    def __post_init__(self) -> None:
        k = _gain_vector("stiffness", self.stiffness, allow_zero=False)
        d = _gain_vector("damping", self.damping, allow_zero=True)
        _matching_sizes({"stiffness": k, "damping": d})
        object.__setattr__(self, "stiffness", k)
        object.__setattr__(self, "damping", d)

    def for_dof(self, dof: int) -> JointImpedanceGains:
        """The gains broadcast to ``dof`` joints; InvalidGains if they do not fit."""
        return JointImpedanceGains(**_broadcast_fields(self, _FIELDS, dof))

    @classmethod
    def critically_damped(
        cls,
        model: RobotModel,
        *,
        natural_frequency: float = 10.0,
        damping_ratio: float = 1.0,
        q: ArrayLike | None = None,
    ) -> JointImpedanceGains:
        """``K = ω² Mii``, ``D = 2ζω Mii`` with ``Mii`` the diagonal of ``M`` at ``q``
        (default: home): each joint alone rings at ``ω`` with damping ratio ``ζ``.

        Args:
            model: The robot model.
            natural_frequency: ``ω`` [rad/s], positive.
            damping_ratio: ``ζ``, non-negative.
            q: Configuration [rad] whose inertia sets the scale.
        """
        omega = _positive_number("natural_frequency", natural_frequency)
        zeta = _positive_number("damping_ratio", damping_ratio, allow_zero=True)
        inertia = gain_inertia(model, q)
        return cls(stiffness=omega**2 * inertia, damping=2.0 * zeta * omega * inertia)

    @classmethod
    def defaults(cls, model: RobotModel) -> JointImpedanceGains:
        """Critically damped at ``ω = 10`` rad/s per joint, inertia-scaled at home: a
        compliant arm (on the Panda 13–150 N·m/rad) that still tracks slow references."""
        return cls.critically_damped(model)


class JointImpedanceController:
    """``τ = K (q_d − q) + D (q̇_d − q̇) + M(q) q̈_d + C(q, q̇) q̇_d + g(q)`` (PD+), or the
    simpler ``τ = K (q_d − q) + D (q̇_d − q̇) + g(q)`` (see :class:`JointImpedanceFeedforward`).

    Under an external joint torque ``τ_ext`` at rest on a setpoint, both settle at
    ``q − q_d = K⁻¹ τ_ext``: the joints show the commanded stiffness. One dynamics evaluation
    (``M``, ``C``, ``g`` together) per tick for PD+; one gravity pass for the simple form.

    Args:
        model: The robot model.
        gains: Joint stiffness and damping.
        feedforward: PD+ (default) or gravity only.
    """

    requires: Capability = Capability.MODEL | Capability.JOINT_REFERENCE

    def __init__(
        self,
        model: RobotModel,
        gains: JointImpedanceGains,
        *,
        feedforward: JointImpedanceFeedforward = JointImpedanceFeedforward.PD_PLUS,
    ) -> None:
        check_feedforward(feedforward)
        self.model = model
        self.gains = gains.for_dof(model.dof)
        self.feedforward = feedforward
        self._K = self.gains.stiffness
        self._pd_plus = feedforward is JointImpedanceFeedforward.PD_PLUS
        self._dynamics = PolarisedDynamics(model)
        # The gravity-only form's Pinocchio workspace, called directly on the hot path.
        self._pin_model = model.pinocchio_model
        self._data = self._pin_model.createData()
        # Rows [K, D], and the kernel's outputs [½ (q̇ + q̇_d), −½ ė, spring–damper torque]
        # as views made once: a tick's kernel call passes two arrays for four.
        self._constants = np.array([self.gains.stiffness, self.gains.damping])
        self._work = np.zeros((3, model.dof))
        self._half_sum, self._half_difference, self._spring = self._work

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.model.dof

    def reset(self, state: RobotState) -> None:
        """Check the state fits the model; the law has no memory to clear."""
        check_state("JointImpedanceController", state, self.model.dof)

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m]; MissingJointReference for anything but a JointReference."""
        ref = joint_reference(ref, "JointImpedanceController")
        q = state.q
        if _impedance_terms(self._constants, q, state.v, ref.q, ref.v, ref.a, self._work):
            raise _size_error("JointImpedanceController", self.model.dof, q, state.v, *ref[1:])
        if self._pd_plus:
            # M q̈_d + C(q, q̇) q̇_d + g in two RNEA passes, x₋ = −½ ė and x₊ = x₋ + q̇_d
            # = ½ (q̇ + q̇_d) (see PolarisedDynamics): no M, C or g formed.
            tau = self._dynamics.torque(q, self._half_sum, self._half_difference, ref.a)
        else:
            tau = pin.computeGeneralizedGravity(self._pin_model, self._data, q)  # a fresh array
        tau += self._spring
        return TorqueCommand(tau)

    def lyapunov(self, state: RobotState, ref: Reference) -> float:
        """``V = ½ ėᵀ M(q) ė + ½ eᵀ K e`` [J] with ``e = q − q_d``, ``ė = q̇ − q̇_d``."""
        ref = joint_reference(ref, "JointImpedanceController")
        e = state.q - ref.q
        e_dot = state.v - ref.v
        M = self.model.mass_matrix(state.q)
        return float(0.5 * e_dot @ M @ e_dot + 0.5 * e @ (self._K * e))


@kernel
def _impedance_terms(
    constants: FloatArray,
    q: FloatArray,
    v: FloatArray,
    q_ref: FloatArray,
    v_ref: FloatArray,
    a_ref: FloatArray,
    work: FloatArray,
) -> int:
    """``work`` rows ``[x₊, x₋, K e + D ė]`` with ``ė = v_ref − v``, ``x₋ = −½ ė`` and
    ``x₊ = x₋ + v_ref`` (constants rows ``[K, D]``): one compiled call for the NumPy code's
    six, in its order of operations. Returns 0, or as
    :func:`~roboctl.controllers.joint.pd_gravity._check_sizes` (``a_ref`` is only checked)."""
    status = _check_sizes(q, v, q_ref, v_ref, a_ref, work.shape[1])
    if status:
        return status
    for i in range(q.size):
        de = v_ref[i] - v[i]
        half_difference = de * -0.5
        work[0, i] = half_difference + v_ref[i]
        work[1, i] = half_difference
        work[2, i] = constants[0, i] * (q_ref[i] - q[i]) + constants[1, i] * de
    return 0
