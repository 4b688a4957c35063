"""Independent-joint PID control with derivative on measurement and anti-windup."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from roboctl._numba import kernel
from roboctl._validation import check_state, positive_period
from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import (
    _broadcast_fields,
    _gain_vector,
    _matching_sizes,
    _positive_number,
    gain_inertia,
    mode_speed_ups,
)
from roboctl.controllers.joint.pd_gravity import _size_error
from roboctl.controllers.references import joint_reference
from roboctl.errors import InvalidGains
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand

_FIELDS = ("kp", "ki", "kd", "derivative_time_constant", "tracking_gain")


class AntiWindup(enum.Enum):
    """What the PID integral does while the output torque is saturated."""

    NONE = "none"
    """Integrate regardless (windup: for comparison only)."""
    CLAMPING = "clamping"
    """Conditional integration: hold the integral of a joint whose output is saturated and
    whose error would drive it further into saturation."""
    BACK_CALCULATION = "back_calculation"
    """Bleed the integral by ``Kt (τ_sat − τ_unsat)`` (Åström & Hägglund's tracking)."""


@dataclass(frozen=True, kw_only=True)
class PIDGains:
    """Per-joint PID gains (a scalar is used for every joint).

    Attributes:
        kp: Proportional gain [N·m/rad], positive.
        ki: Integral gain [N·m/(rad·s)], non-negative (0 gives PD).
        kd: Derivative gain on the measured velocity [N·m·s/rad], non-negative.
        derivative_time_constant: ``Tf`` [s] of the first-order low-pass on the measured
            velocity, non-negative (0: no filter).
        tracking_gain: ``Kt`` [1/s] of back-calculation anti-windup, non-negative; only
            :attr:`AntiWindup.BACK_CALCULATION` uses it, and needs it positive.
    """

    kp: FloatArray
    ki: FloatArray
    kd: FloatArray
    derivative_time_constant: FloatArray
    tracking_gain: FloatArray

    def __post_init__(self) -> None:
        vectors = {
            name: _gain_vector(name, getattr(self, name), allow_zero=name != "kp")
            for name in _FIELDS
        }
        _matching_sizes(vectors)
        for name, vector in vectors.items():
            object.__setattr__(self, name, vector)

    def for_dof(self, dof: int) -> PIDGains:
        """The gains broadcast to ``dof`` joints; InvalidGains if they do not fit."""
        return PIDGains(**_broadcast_fields(self, _FIELDS, dof))

    @classmethod
    def defaults(
        cls, model: RobotModel, *, natural_frequency: float = 20.0, q: FloatArray | None = None
    ) -> PIDGains:
        """Gains that place the three closed-loop poles of each joint, taken alone with
        inertia ``Mii`` (mass-matrix diagonal at ``q``, default home; lowered where a light
        coupled mode would move far faster, :func:`~roboctl.controllers.gains.gain_inertia`),
        at ``−ω``: ``Mii s³ + Kd s² + Kp s + Ki = Mii (s + ω)³``, so ``Kp = 3ω² Mii``,
        ``Ki = ω³ Mii``, ``Kd = 3ω Mii``. The velocity filter sits 25× above,
        ``Tf = 1/(25ω)`` (2 ms at the default ω = 20 rad/s, a few degrees of phase at
        crossover), and back-calculation tracks with ``Kt = 1/√(Ti·Td) = ω/√3`` (Åström &
        Hägglund's rule). At 1 kHz, ``dt·λ(M⁻¹Kd) ≤ 0.06·16 ≈ 1`` on every arm, inside the
        sampling limit of 2 (one joint alone: 0.06).

        On the coupled arm, mode ``j`` has ``s³ + 3ωλⱼ s² + 3ω²λⱼ s + ω³λⱼ``
        (:func:`~roboctl.controllers.gains.mode_speed_ups`), stable only for ``λⱼ > 1/9``
        (Routh). ``Ki`` is lowered by ``3 λ_min`` where the slowest mode has ``λ_min < 1/3``,
        which keeps a margin of three.

        Args:
            model: The robot (its inertia sets the torque scale).
            natural_frequency: ``ω`` [rad/s].
            q: Configuration [rad] whose inertia sets the scale.
        """
        omega = _positive_number("natural_frequency", natural_frequency)
        q = model.home if q is None else model.check_q(q)
        inertia = gain_inertia(model, q)
        # With Ki = β ω³ D, mode j is stable for β < 9 λⱼ (Routh; see above): β = 3 λ_min.
        slowest = float(mode_speed_ups(model.mass_matrix(q), inertia)[0])
        integral = min(1.0, 3.0 * slowest)
        return cls(
            kp=3.0 * omega**2 * inertia,
            ki=integral * omega**3 * inertia,
            kd=3.0 * omega * inertia,
            derivative_time_constant=np.full(model.dof, 1.0 / (25.0 * omega)),
            tracking_gain=np.full(model.dof, omega / math.sqrt(3.0)),
        )


class PIDController:
    """Independent-joint PID: ``τ = sat(Kp e + I − Kd q̇_f)``, ``e = q_ref − q``, ``İ = Ki e``.

    * Derivative on measurement: the damping acts on the low-pass filtered measured velocity
      ``q̇_f`` (``Tf q̇_f' = q̇ − q̇_f``, discretised exactly for the control period), not on
      ``ė``, so a setpoint step gives no derivative kick.
    * Output saturation at the model's torque limits ``±model.limits.torque_max``.
    * Anti-windup by :class:`AntiWindup`. The integral is kept as a torque [N·m] and updated
      after the output, by forward Euler: ``I ← I + dt (Ki e + Kt (τ − u))`` for
      back-calculation, with ``u`` the unsaturated and ``τ`` the saturated output.

    No dynamics model is used (``requires`` is only JOINT_REFERENCE, not MODEL): the integral
    removes constant loads such as gravity at a setpoint. The model only gives the joint count
    and torque limits.

    Args:
        model: The robot (joint count and torque limits).
        gains: Per-joint gains.
        control_period: Time between calls to :meth:`compute` [s].
        anti_windup: Integral behaviour under saturation.

    Raises:
        InvalidGains: For gains that do not fit the robot, or a zero tracking gain with
            back-calculation on a joint with integral action.
        ValueError: For a control period that is not a positive number of seconds.
    """

    requires: Capability = Capability.JOINT_REFERENCE

    def __init__(
        self,
        model: RobotModel,
        gains: PIDGains,
        *,
        control_period: float,
        anti_windup: AntiWindup = AntiWindup.BACK_CALCULATION,
    ) -> None:
        period = positive_period(control_period)
        if not isinstance(anti_windup, AntiWindup):
            raise TypeError(
                f"anti_windup must be an AntiWindup member, got {anti_windup!r}; "
                f"choose one of {', '.join(m.name for m in AntiWindup)}"
            )
        self.model = model
        self.gains = gains.for_dof(model.dof)
        untracked = (self.gains.tracking_gain == 0) & (self.gains.ki > 0)
        if anti_windup is AntiWindup.BACK_CALCULATION and untracked.any():
            raise InvalidGains(
                "tracking_gain",
                "must be positive for back-calculation anti-windup on every joint with "
                f"integral action, got {self.gains.tracking_gain.tolist()}; raise it or choose "
                "AntiWindup.CLAMPING, which needs none",
            )
        self.control_period = period
        self.anti_windup = anti_windup
        dt = self.control_period
        # A joint without integral action (Ki = 0, PD) has no integrator to bleed: tracking it
        # would leave a stray offset behind after a saturation.
        kt_dt = np.where(self.gains.ki > 0, self.gains.tracking_gain * dt, 0.0)
        tf = self.gains.derivative_time_constant
        # Exact discretisation of Tf q̇_f' = q̇ − q̇_f over one period; Tf = 0 gives α = 1.
        # (exact for a velocity held over the period, as the plant's sample is).
        alpha = np.where(tf > 0, -np.expm1(-dt / np.where(tf > 0, tf, 1.0)), 1.0)
        tau_max = model.limits.torque_max
        # One constants array, rows [Kp, Kd, Ki dt, Kt dt, α, −τ_max, τ_max], and one memory
        # array, rows [I, q̇_f]: a tick is one kernel call of five arrays (each array argument
        # costs ≈ 0.1 µs in Numba's dispatch) for the NumPy code's ten calls.
        self._constants = np.array(
            [self.gains.kp, self.gains.kd, self.gains.ki * dt, kt_dt, alpha, -tau_max, tau_max]
        )
        self._memory = np.zeros((2, model.dof))
        self._anti_windup_mode = _ANTI_WINDUP_MODES[anti_windup]

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.model.dof

    @property
    def integral(self) -> FloatArray:
        """The integral term ``I`` [N·m] (a copy)."""
        integral: FloatArray = self._memory[0].copy()
        return integral

    def reset(self, state: RobotState) -> None:
        """Zero the integral and start the velocity filter at ``state.v`` (no transient)."""
        check_state("PIDController", state, self.model.dof)
        self._memory[0] = 0.0
        self._memory[1] = state.v

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m], saturated at the torque limits; MissingJointReference for
        anything but a JointReference."""
        ref = joint_reference(ref, "PIDController")
        tau: FloatArray = _empty(self._memory.shape[1])
        q, v, mode = state.q, state.v, self._anti_windup_mode
        if _pid_tick(self._constants, q, v, ref.q, mode, self._memory, tau):
            raise _size_error("PIDController", tau.size, q, v, ref.q)
        return TorqueCommand(tau)


_empty = np.empty  # a module global: one attribute lookup less per call on the hot path
#: The kernel's code for each AntiWindup variant.
_ANTI_WINDUP_MODES = {AntiWindup.NONE: 0, AntiWindup.CLAMPING: 1, AntiWindup.BACK_CALCULATION: 2}


@kernel
def _pid_tick(
    constants: FloatArray,
    q: FloatArray,
    v: FloatArray,
    q_ref: FloatArray,
    anti_windup: int,
    memory: FloatArray,
    tau: FloatArray,
) -> int:
    """One PID tick in place: filter ``q̇`` into ``memory[1]``, ``tau = sat(Kp e + I − Kd q̇_f)``,
    then the integral ``memory[0]`` by the ``anti_windup`` code (0 always, 1 conditional, 2
    back-calculation); constants rows as ``PIDController._constants``, in the NumPy code's
    order of operations. Returns 0, or the 1-based position of the first of ``q, v, q_ref`` of
    another length than ``tau`` (then nothing is written)."""
    n = tau.size
    if q.size != n:
        return 1
    if v.size != n:
        return 2
    if q_ref.size != n:
        return 3
    for i in range(n):
        e = q_ref[i] - q[i]
        v_f = memory[1, i] + constants[4, i] * (v[i] - memory[1, i])
        memory[1, i] = v_f
        u = constants[0, i] * e + memory[0, i] - constants[1, i] * v_f
        saturated = np.minimum(np.maximum(u, constants[5, i]), constants[6, i])
        tau[i] = saturated
        increment = constants[2, i] * e
        if anti_windup == 1:
            # Frozen where saturated and the increment has the output's sign (Ki ≥ 0, so e's).
            if u != saturated and e * u > 0:
                increment = 0.0
        elif anti_windup == 2:
            increment += constants[3, i] * (saturated - u)
        memory[0, i] += increment
    return 0
