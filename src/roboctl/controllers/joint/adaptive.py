"""Adaptive computed-torque control (Slotine & Li, 1987) for any serial arm.

The law, with ``e = q_d − q`` and a diagonal ``Λ``::

    q̇_r = q̇_d + Λ e,   q̈_r = q̈_d + Λ ė,   s = ė + Λ e = q̇_r − q̇
    τ   = Y(q, q̇, q̇_r, q̈_r) π̂ + armature ⊙ q̈_r + K_D s
    π̂̇  = Γ (Yᵀ s − σ (π̂ − π̂₀)),  projected onto a box

``Y π = M(q) q̈_r + C(q, q̇) q̇_r + g(q)`` with ``C`` the Christoffel-consistent Coriolis
matrix. With ``σ = 0``, no projection active and true parameters ``π``, the function
``V = ½ sᵀ M s + ½ π̃ᵀ Γ⁻¹ π̃`` (``π̃ = π̂ − π``) has ``V̇ = −sᵀ K_D s ≤ 0`` (``Ṁ − 2C`` is
skew), so ``s → 0`` and hence ``e → 0``; the estimate converges to the truth only along a
persistently exciting motion.

The adapted vector ``θ`` need not be all of ``π``: a :class:`ParameterMap` writes
``π = offset + basis θ``, which covers all ``10 n`` inertial parameters, a payload's 10
parameters added to the known tool body, or a hand-picked base-parameter set such as
Slotine & Li's ``a₁..a₄`` of the two-link arm.
"""

from __future__ import annotations

import enum
import math
import weakref
from dataclasses import dataclass

import numpy as np

from roboctl._numba import kernel
from roboctl._validation import ArrayLike, as_vector, check_state, positive_period
from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import (
    _broadcast_fields,
    _gain_vector,
    _positive_number,
    gain_inertia,
)
from roboctl.controllers.joint._polarised import PolarisedDynamics
from roboctl.controllers.joint.pd_gravity import _check_sizes, _size_error
from roboctl.controllers.references import joint_reference
from roboctl.errors import DimensionMismatch, InvalidGains
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand

#: Inertial parameters per body in Pinocchio's order ``[m, mc, I (6)]``.
PARAMETERS_PER_BODY = 10

#: Fastest quasi-static parameter-error rate [1/s] that AdaptiveGains.defaults aims for over
#: its (deliberately strong) reference excitation; tuned on panda, where it gives Γ ≈ 2.
_DEFAULT_ADAPTATION_RATE = 2000.0

#: Rows of the estimate history allocated at first; the buffer doubles when it fills.
_INITIAL_HISTORY_ROWS = 1024


def slotine_li_regressor(
    model: RobotModel, q: ArrayLike, v: ArrayLike, v_r: ArrayLike, a_r: ArrayLike
) -> FloatArray:
    """Slotine–Li regressor ``Y`` (n, 10 n) with ``Y π = M(q) a_r + C(q, v) v_r + g(q)``.

    ``C`` is the Christoffel-consistent Coriolis matrix; ``π`` is
    :meth:`RobotModel.dynamic_parameters`; the armature term ``armature ⊙ a_r`` is not in
    ``Y`` (it is known). Built from two calls of Pinocchio's joint-torque regressor
    (polarisation of the Coriolis term, see
    :class:`~roboctl.controllers.joint._polarised.PolarisedDynamics`).

    Args:
        model: The robot model.
        q: Joint positions [rad].
        v: Joint velocities [rad/s].
        v_r: Reference velocity ``q̇_r`` [rad/s].
        a_r: Reference acceleration ``q̈_r`` [rad/s²].
    """
    q = model.check_q(q)
    v, v_r, a_r = model.check_v(v), model.check_v(v_r, "v_r"), model.check_v(a_r, "a_r")
    dynamics = _WORKSPACES.get(model)
    if dynamics is None:
        dynamics = _WORKSPACES[model] = PolarisedDynamics(model)
    return dynamics.regressor(q, 0.5 * (v + v_r), 0.5 * (v - v_r), a_r)


#: One pair of Pinocchio workspaces per model for :func:`slotine_li_regressor` (creating them
#: per call costs more than the regressor); entries go when their model does.
_WORKSPACES: weakref.WeakKeyDictionary[RobotModel, PolarisedDynamics] = weakref.WeakKeyDictionary()


class AdaptedParameters(enum.Enum):
    """Which inertial parameters an :class:`AdaptiveController` estimates."""

    ALL = enum.auto()
    """All ``10 n`` inertial parameters ``π`` (none known); ``θ = π``."""
    PAYLOAD = enum.auto()
    """The 10 inertial parameters of an unknown payload on the body carrying the tool frame,
    in that body's joint frame (``[m, m c, I about the joint origin]``), added to the nominal
    parameters, which are known: ``π = π_nominal + S θ``."""


@dataclass(frozen=True)
class ParameterMap:
    """The adapted parameters ``θ`` (p,) as an affine map of the inertial parameters:
    ``π = offset + basis θ``.

    Attributes:
        offset: Known part of ``π`` (10 n,) [kg, kg·m, kg·m²].
        basis: Matrix (10 n, p) that spreads ``θ`` over ``π``.
    """

    offset: FloatArray
    basis: FloatArray

    def __post_init__(self) -> None:
        offset = np.asarray(self.offset, dtype=float)
        basis = np.asarray(self.basis, dtype=float)
        if offset.ndim != 1 or offset.size % PARAMETERS_PER_BODY:
            raise ValueError(
                f"ParameterMap offset must have 10 entries per body, got shape {offset.shape}"
            )
        if basis.ndim != 2 or basis.shape[0] != offset.size or basis.shape[1] == 0:
            raise ValueError(
                f"ParameterMap basis must have shape ({offset.size}, p) with p ≥ 1 to match "
                f"the offset, got {basis.shape}"
            )
        if not (np.isfinite(offset).all() and np.isfinite(basis).all()):
            raise ValueError("ParameterMap offset and basis must be finite")
        object.__setattr__(self, "offset", offset)
        object.__setattr__(self, "basis", basis)

    @property
    def size(self) -> int:
        """Number ``p`` of adapted parameters."""
        return int(self.basis.shape[1])

    @classmethod
    def of(cls, model: RobotModel, adapted: AdaptedParameters) -> ParameterMap:
        """The map for one of the standard choices of :class:`AdaptedParameters`."""
        count = PARAMETERS_PER_BODY * model.dof
        if adapted is AdaptedParameters.ALL:
            return cls(offset=np.zeros(count), basis=np.eye(count))
        columns = _payload_columns(model)
        basis = np.zeros((count, PARAMETERS_PER_BODY))
        basis[columns, :] = np.eye(PARAMETERS_PER_BODY)
        return cls(offset=model.dynamic_parameters(), basis=basis)


def _payload_joint(model: RobotModel) -> int:
    """Pinocchio index of the joint whose body carries the tool frame."""
    joint: int = model.pinocchio_model.frames[model.frame_id(model.tool_frame)].parentJoint
    return joint


def _payload_columns(model: RobotModel) -> slice:
    """Columns of ``π`` of the body that carries the tool frame."""
    start = PARAMETERS_PER_BODY * (_payload_joint(model) - 1)
    return slice(start, start + PARAMETERS_PER_BODY)


@dataclass(frozen=True, kw_only=True)
class AdaptiveGains:
    """Gains of the Slotine–Li adaptive law.

    Attributes:
        bandwidth: ``Λ`` per joint [1/s], positive: the sliding variable ``s = ė + Λ e``
            makes ``e`` a first-order filter of ``s`` with this bandwidth.
        damping: ``K_D`` per joint [N·m·s/rad], positive: the feedback on ``s``.
        adaptation_gain: ``Γ``, non-negative: a scalar, one entry per adapted parameter, or a
            symmetric positive semi-definite (p, p) matrix; units [parameter unit² / J], so
            that ``½ π̃ᵀ Γ⁻¹ π̃`` is an energy. Zero turns adaptation off.
    """

    bandwidth: FloatArray
    damping: FloatArray
    adaptation_gain: FloatArray

    def __post_init__(self) -> None:
        bandwidth = _gain_vector("bandwidth", self.bandwidth, allow_zero=False)
        damping = _gain_vector("damping", self.damping, allow_zero=False)
        gamma = np.asarray(self.adaptation_gain, dtype=float)
        if gamma.ndim > 2 or (gamma.ndim == 2 and gamma.shape[0] != gamma.shape[1]):
            raise InvalidGains(
                "adaptation_gain",
                f"must be a scalar, a vector or a square matrix, got shape {gamma.shape}",
            )
        if not np.isfinite(gamma).all():
            raise InvalidGains("adaptation_gain", "must be finite")
        if gamma.ndim < 2 and (gamma < 0).any():
            raise InvalidGains("adaptation_gain", f"must be non-negative, got {gamma.tolist()}")
        if gamma.ndim == 2:
            if not np.allclose(gamma, gamma.T, rtol=1e-12, atol=0.0):
                raise InvalidGains("adaptation_gain", "matrix must be symmetric")
            smallest = float(np.linalg.eigvalsh(gamma)[0])
            if smallest < -1e-12 * max(float(np.abs(gamma).max()), 1e-300):
                raise InvalidGains(
                    "adaptation_gain",
                    f"matrix must be positive semi-definite, smallest eigenvalue {smallest:.3g}",
                )
        object.__setattr__(self, "bandwidth", bandwidth)
        object.__setattr__(self, "damping", damping)
        object.__setattr__(self, "adaptation_gain", np.atleast_1d(gamma))

    def for_robot(self, dof: int, parameters: int) -> AdaptiveGains:
        """The gains broadcast to ``dof`` joints and ``parameters`` adapted parameters;
        InvalidGains naming the field that does not fit."""
        joint_fields = _broadcast_fields(self, ("bandwidth", "damping"), dof)
        gamma = self.adaptation_gain
        if gamma.ndim == 1 and gamma.size not in (1, parameters):
            raise InvalidGains(
                "adaptation_gain", f"has {gamma.size} entries for {parameters} adapted parameters"
            )
        if gamma.ndim == 2 and gamma.shape[0] != parameters:
            raise InvalidGains(
                "adaptation_gain",
                f"is {gamma.shape[0]}×{gamma.shape[0]} for {parameters} adapted parameters",
            )
        return AdaptiveGains(
            **joint_fields,
            adaptation_gain=gamma if gamma.ndim == 2 else np.broadcast_to(gamma, parameters),
        )

    @classmethod
    def defaults(
        cls,
        model: RobotModel,
        *,
        bandwidth: float = 10.0,
        adaptation_gain: float | None = None,
        q: ArrayLike | None = None,
    ) -> AdaptiveGains:
        """``Λ = bandwidth``, ``K_D = 2 Λ Mᵢᵢ`` and a scalar ``Γ``.

        With exact parameters, each joint taken alone obeys ``Mᵢᵢ ṡ = −K_D s``: ``s`` decays
        at twice the bandwidth at which ``e`` follows ``s``, so the error response is
        well damped. ``Mᵢᵢ`` is the mass-matrix diagonal at ``q`` (default: home), lowered
        where a light coupled mode would move far faster
        (:func:`~roboctl.controllers.gains.gain_inertia`).

        The default ``Γ = γ I`` is scaled to the arm: ``γ = 2000 / λ_max(Σ_k Y_kᵀ K_D⁻¹ Y_k)``
        over a reference excitation (gravity at ``q``, and a 1 rad/s² acceleration of each
        joint), so the quasi-static parameter-error dynamics ``θ̃̇ = −Γ Yᵀ K_D⁻¹ Y θ̃`` have
        the same fastest rate on every robot (it gives panda ``γ ≈ 2``).

        Args:
            model: The robot model.
            bandwidth: ``Λ`` [1/s] for every joint.
            adaptation_gain: ``Γ`` for every adapted parameter; default: scaled as above.
            q: Configuration [rad] whose inertia and gravity set the scales.
        """
        bandwidth = _positive_number("bandwidth", bandwidth)
        q = model.home if q is None else model.check_q(q)
        damping = 2.0 * bandwidth * gain_inertia(model, q)
        if adaptation_gain is None:
            n = model.dof
            zeros = np.zeros(n)
            excitation = [slotine_li_regressor(model, q, zeros, zeros, zeros)]
            excitation += [slotine_li_regressor(model, q, zeros, zeros, a) for a in np.eye(n)]
            normal = sum(Y.T @ (Y / damping[:, None]) for Y in excitation)
            adaptation_gain = _DEFAULT_ADAPTATION_RATE / float(np.linalg.eigvalsh(normal)[-1])
        return cls(
            bandwidth=np.full(model.dof, float(bandwidth)),
            damping=damping,
            adaptation_gain=np.asarray(adaptation_gain, dtype=float),
        )


class AdaptiveController:
    """Slotine–Li adaptive computed torque (see the module docstring for the law).

    The estimate ``θ̂`` is integrated by explicit Euler at ``control_period``: each
    :meth:`compute` returns the torque for the current ``θ̂`` and then advances it.

    The Lyapunov argument is for continuous time. Sampled at period ``h``, the term
    ``M̂ Λ ė`` inside ``Y θ̂`` acts as velocity feedback, so each joint needs
    ``h (K_Dᵢᵢ + Λᵢ M̂ᵢᵢ) / Mᵢᵢ`` well below 2: an estimate that inflates the inertia of a
    light joint (a wrist with no armature) destabilises the loop long before the theory
    says so. Bound the inertia parameters (``lower_bound``/``upper_bound``) on such arms.

    Args:
        model: The model; its nominal parameters seed ``θ̂(0)`` and the known part of ``π``.
        gains: ``Λ``, ``K_D`` and ``Γ``.
        control_period: Time between :meth:`compute` calls [s].
        adapted: Which parameters adapt: an :class:`AdaptedParameters` choice or any
            :class:`ParameterMap`.
        initial_estimate: ``θ̂(0)`` (p,); default: the least-squares fit of the model's
            nominal ``π`` (``π`` itself for ALL, zero payload for PAYLOAD).
        lower_bound: Box projection ``θ̂ ≥ lower_bound`` (scalar or (p,), ``-inf`` for
            none). Clipping each entry is the ``Γ⁻¹``-metric projection (which keeps ``V̇ ≤
            −sᵀ K_D s``) only for a diagonal ``Γ``, so bounds with a full ``Γ`` are refused.
        upper_bound: Box projection ``θ̂ ≤ upper_bound`` (``inf`` for none).
        leakage: ``σ ≥ 0`` of the σ-modification ``−Γ σ (θ̂ − θ̂(0))``, which pulls the
            estimate back towards its prior and keeps it bounded under noise or unmodelled
            dynamics, at the price of a small bias; units [W / parameter unit²].
        keep_history: Record ``θ̂`` at every tick in :attr:`estimate_history` (``8 p`` bytes
            per tick: turn off for long runs).
    """

    requires: Capability = Capability.MODEL | Capability.JOINT_REFERENCE

    def __init__(
        self,
        model: RobotModel,
        gains: AdaptiveGains,
        *,
        control_period: float,
        adapted: AdaptedParameters | ParameterMap = AdaptedParameters.ALL,
        initial_estimate: ArrayLike | None = None,
        lower_bound: ArrayLike | None = None,
        upper_bound: ArrayLike | None = None,
        leakage: float = 0.0,
        keep_history: bool = True,
    ) -> None:
        period = positive_period(control_period)
        if not (math.isfinite(leakage) and leakage >= 0):
            raise ValueError(f"leakage σ must be finite and non-negative, got {leakage}")
        n = model.dof
        self.model = model
        self.adapted = adapted
        self.parameter_map = (
            adapted if isinstance(adapted, ParameterMap) else ParameterMap.of(model, adapted)
        )
        if self.parameter_map.offset.size != PARAMETERS_PER_BODY * n:
            raise ValueError(
                f"the ParameterMap is for {self.parameter_map.offset.size // PARAMETERS_PER_BODY} "
                f"bodies but {model.name!r} has {n}; build the map for this robot"
            )
        p = self.parameter_map.size
        self.gains = gains.for_robot(n, p)
        self.control_period = period
        self.leakage = float(leakage)
        self.keep_history = keep_history

        if initial_estimate is None:
            nominal = model.dynamic_parameters() - self.parameter_map.offset
            initial = np.linalg.lstsq(self.parameter_map.basis, nominal, rcond=None)[0]
        else:
            initial = as_vector("initial_estimate", initial_estimate, p).copy()
        self._initial: FloatArray = np.asarray(initial, dtype=float)
        self._lower, self._upper = _bounds(lower_bound, upper_bound, p)
        self._bounded = bool(np.isfinite(self._lower).any() or np.isfinite(self._upper).any())
        if self._bounded and self.gains.adaptation_gain.ndim == 2:
            raise ValueError(
                "box bounds need a diagonal adaptation_gain (clipping is the Γ⁻¹-metric "
                "projection only then); pass Γ as a vector or drop the bounds"
            )
        if self._bounded and not ((self._lower <= initial) & (initial <= self._upper)).all():
            raise ValueError(
                "initial_estimate lies outside [lower_bound, upper_bound]; start inside the set"
            )

        # Hot-path constants.
        self._dynamics = PolarisedDynamics(model)
        self._lambda = self.gains.bandwidth
        gamma = self.gains.adaptation_gain
        step_gain = self.control_period * gamma  # h Γ, vector or matrix
        self._gamma_is_matrix = gamma.ndim == 2
        # Rows [Λ, K_D, armature] for the sliding-variable kernel, and its outputs
        # [s, q̈_r, ½ (q̇ + q̇_r), −½ (q̇ − q̇_r)] as views made once.
        self._joint_constants = np.array([self._lambda, self.gains.damping, model.armature])
        self._work = np.zeros((4, n))
        _, self._a_r, self._half_sum, self._half_difference = self._work
        # Rows [θ̂(0), lower bound, upper bound, diagonal of h Γ, the kernel's scratch for the
        # gradient] (a matrix Γ in its own array), so that the update kernel passes few arrays
        # (each costs ≈ 0.1 µs) and allocates none.
        diagonal = np.zeros(p) if self._gamma_is_matrix else step_gain
        self._parameter_rows = np.array(
            [self._initial, self._lower, self._upper, diagonal, np.zeros(p)]
        )
        self._step_matrix = step_gain if self._gamma_is_matrix else np.zeros((1, 1))
        # PAYLOAD adapts the tool body's 10 parameters only: its block of Y is Jᵀ (B₊ − B₋)
        # with B± that body's regressor after each of the two RNEA passes (whose difference is
        # the nominal part Y π_nominal + armature ⊙ q̈_r of the torque) and J its joint's
        # Jacobian: two RNEA passes, two 6×10 body regressors and one Jacobian cost less than
        # the two full regressor passes that any other map needs.
        self._payload_joint = 0
        self._Y_adapted = np.zeros((n, p))
        if adapted is AdaptedParameters.PAYLOAD:
            self._payload_joint = _payload_joint(model)
        self._identity = adapted is AdaptedParameters.ALL
        self._basis = self.parameter_map.basis if not self._identity else np.zeros((1, 1))
        self._offset = self.parameter_map.offset

        self._estimate: FloatArray = self._initial.copy()
        self._history = np.empty((_INITIAL_HISTORY_ROWS if keep_history else 0, p))
        self._history_rows = 0

    # ---------------------------------------------------------------------- introspection

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.model.dof

    @property
    def parameter_count(self) -> int:
        """Number ``p`` of adapted parameters."""
        return self.parameter_map.size

    @property
    def initial_estimate(self) -> FloatArray:
        """``θ̂(0)`` (p,), the value :meth:`reset` restores and σ-modification pulls towards."""
        return self._initial.copy()

    @property
    def parameter_estimate(self) -> FloatArray:
        """Current estimate ``θ̂`` (p,) of the adapted parameters (for PAYLOAD: the payload's
        ``[m, m c, I]`` in the tool body's joint frame, so ``[0]`` is its mass [kg])."""
        return self._estimate.copy()

    @property
    def dynamic_parameter_estimate(self) -> FloatArray:
        """Current estimate of all inertial parameters ``π̂ = offset + basis θ̂`` (10 n,)."""
        result: FloatArray = self._offset + self.parameter_map.basis @ self._estimate
        return result

    def diagnostics(self) -> dict[str, FloatArray]:
        """Series for the run log (:class:`~roboctl.controllers.controller.ReportsDiagnostics`):
        ``parameter_estimate``, one row of θ̂ per :meth:`compute` since the last reset (empty
        unless ``keep_history``), in the parameters' own units ([kg], [kg·m], [kg·m²] for
        inertial parameters)."""
        return {"parameter_estimate": self.estimate_history}

    @property
    def estimate_history(self) -> FloatArray:
        """``θ̂`` used by each :meth:`compute` call since the last reset, (ticks, p); row
        ``k`` matches row ``k`` of the RunLog of a run. Empty unless ``keep_history``."""
        return self._history[: self._history_rows].copy()

    def sliding_variable(self, state: RobotState, ref: Reference) -> FloatArray:
        """``s = ė + Λ e`` [rad/s], the quantity the law drives to zero."""
        ref = joint_reference(ref, "AdaptiveController")
        result: FloatArray = (ref.v - state.v) + self._lambda * (ref.q - state.q)
        return result

    # --------------------------------------------------------------------------- control

    def reset(self, state: RobotState) -> None:
        """Check the state fits the model, restore ``θ̂(0)`` and clear the history."""
        check_state("AdaptiveController", state, self.model.dof)
        self._estimate = self._initial.copy()
        self._history_rows = 0

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m] for this tick; then ``θ̂`` advances by one control period.
        MissingJointReference for anything but a JointReference."""
        ref = joint_reference(ref, "AdaptiveController")
        q = state.q
        if _sliding_terms(self._joint_constants, q, state.v, ref.q, ref.v, ref.a, self._work):
            raise _size_error("AdaptiveController", self.model.dof, q, state.v, *ref[1:])
        row = -1
        if self.keep_history:
            row = self._history_rows
            if row == self._history.shape[0]:
                self._grow_history()
            self._history_rows = row + 1
        dynamics, joint = self._dynamics, self._payload_joint
        if joint:
            tau, free, B, B_free, J = dynamics.body_terms(
                q, self._half_sum, self._half_difference, self._a_r, joint
            )
            _adapt_payload(
                tau, free, B, B_free, J, self._work, self._joint_constants,
                self._parameter_rows, self._step_matrix, self._gamma_is_matrix,
                self.leakage, self._bounded, self._estimate, self._history, row,
                self._Y_adapted,
            )  # fmt: skip
        else:
            # Y(q, q̇, q̇_r, q̈_r) in two regressor passes (see PolarisedDynamics).
            Y = dynamics.regressor(q, self._half_sum, self._half_difference, self._a_r)
            tau = np.empty(self.model.dof)
            _adapt_general(
                Y, self._identity, self._basis, self._offset, self._work,
                self._joint_constants, self._parameter_rows, self._step_matrix,
                self._gamma_is_matrix, self.leakage, self._bounded, self._estimate,
                self._history, row, self._Y_adapted, tau,
            )  # fmt: skip
        return TorqueCommand(tau)

    def _grow_history(self) -> None:
        """Double the estimate history's buffer (rows already recorded are kept)."""
        rows = self._history.shape[0]
        grown = np.empty((max(2 * rows, _INITIAL_HISTORY_ROWS), self._history.shape[1]))
        grown[:rows] = self._history
        self._history = grown


@kernel
def _sliding_terms(
    constants: FloatArray,
    q: FloatArray,
    v: FloatArray,
    q_ref: FloatArray,
    v_ref: FloatArray,
    a_ref: FloatArray,
    work: FloatArray,
) -> int:
    """``work`` rows ``[s, q̈_r, ½ (q̇ + q̇_r), −½ (q̇ − q̇_r)]``: ``s = Λ e + ė``,
    ``q̈_r = Λ ė + q̈_d``, and the half sums ``q̇ + ½ s`` and ``½ s`` (constants rows
    ``[Λ, …]``). Returns 0, or as :func:`~roboctl.controllers.joint.pd_gravity._check_sizes`."""
    status = _check_sizes(q, v, q_ref, v_ref, a_ref, work.shape[1])
    if status:
        return status
    for i in range(q.size):
        de = v_ref[i] - v[i]
        s = constants[0, i] * (q_ref[i] - q[i]) + de
        half_s = s * 0.5
        work[0, i] = s
        work[1, i] = constants[0, i] * de + a_ref[i]
        work[2, i] = v[i] + half_s
        work[3, i] = half_s
    return 0


@kernel
def _adapt(
    Y_adapted: FloatArray,
    work: FloatArray,
    joint_constants: FloatArray,
    parameter_rows: FloatArray,
    step_matrix: FloatArray,
    gamma_is_matrix: bool,
    leakage: float,
    bounded: bool,
    estimate: FloatArray,
    history: FloatArray,
    row: int,
    tau: FloatArray,
) -> None:
    """What every parameter map shares: ``tau += Y_a θ̂ + K_D s``, ``θ̂`` into ``history[row]``
    (``row ≥ 0``), then ``θ̂ ← clip(θ̂ + h Γ (Y_aᵀ s − σ (θ̂ − θ̂(0))))`` in place."""
    n, p = Y_adapted.shape
    for i in range(n):
        t = 0.0
        for k in range(p):
            t += Y_adapted[i, k] * estimate[k]
        tau[i] += t
        tau[i] += joint_constants[1, i] * work[0, i]
    if row >= 0:
        for k in range(p):  # a loop: the slice assignment takes Numba seconds to compile
            history[row, k] = estimate[k]
    gradient = parameter_rows[4]
    for k in range(p):
        g = 0.0
        for i in range(n):
            g += work[0, i] * Y_adapted[i, k]
        if leakage != 0.0:
            g -= leakage * (estimate[k] - parameter_rows[0, k])
        gradient[k] = g
    for k in range(p):
        if gamma_is_matrix:
            step = 0.0
            for m in range(p):
                step += step_matrix[k, m] * gradient[m]
        else:
            step = parameter_rows[3, k] * gradient[k]
        value = estimate[k] + step
        if bounded:
            value = np.minimum(np.maximum(value, parameter_rows[1, k]), parameter_rows[2, k])
        estimate[k] = value


@kernel
def _adapt_payload(
    tau: FloatArray,
    tau_free: FloatArray,
    B: FloatArray,
    B_free: FloatArray,
    J: FloatArray,
    work: FloatArray,
    joint_constants: FloatArray,
    parameter_rows: FloatArray,
    step_matrix: FloatArray,
    gamma_is_matrix: bool,
    leakage: float,
    bounded: bool,
    estimate: FloatArray,
    history: FloatArray,
    row: int,
    Y_adapted: FloatArray,
) -> None:
    """PAYLOAD's tick after its Pinocchio calls: ``tau ← tau − tau_free`` (the nominal
    ``Y π₀ + armature ⊙ q̈_r``), ``Y_a = Jᵀ (B − B_free)``, then :func:`_adapt`."""
    n = tau.size
    for i in range(n):
        tau[i] -= tau_free[i]
        for k in range(Y_adapted.shape[1]):
            y = 0.0
            for r in range(6):
                y += J[r, i] * (B[r, k] - B_free[r, k])
            Y_adapted[i, k] = y
    _adapt(Y_adapted, work, joint_constants, parameter_rows, step_matrix,
           gamma_is_matrix, leakage, bounded, estimate, history, row, tau)  # fmt: skip


@kernel
def _adapt_general(
    Y: FloatArray,
    identity: bool,
    basis: FloatArray,
    offset: FloatArray,
    work: FloatArray,
    joint_constants: FloatArray,
    parameter_rows: FloatArray,
    step_matrix: FloatArray,
    gamma_is_matrix: bool,
    leakage: float,
    bounded: bool,
    estimate: FloatArray,
    history: FloatArray,
    row: int,
    Y_adapted: FloatArray,
    tau: FloatArray,
) -> None:
    """Any other map's tick after its regressor ``Y``: ``tau = Y π₀ + armature ⊙ q̈_r``,
    ``Y_a = Y`` (ALL) or ``Y S``, then :func:`_adapt`."""
    n, columns = Y.shape
    for i in range(n):
        t = 0.0
        for c in range(columns):
            t += Y[i, c] * offset[c]
        tau[i] = t + joint_constants[2, i] * work[1, i]
    if identity:
        _adapt(Y, work, joint_constants, parameter_rows, step_matrix, gamma_is_matrix,
               leakage, bounded, estimate, history, row, tau)  # fmt: skip
        return
    p = basis.shape[1]
    for i in range(n):
        for k in range(p):
            y = 0.0
            for c in range(columns):
                y += Y[i, c] * basis[c, k]
            Y_adapted[i, k] = y
    _adapt(Y_adapted, work, joint_constants, parameter_rows, step_matrix,
           gamma_is_matrix, leakage, bounded, estimate, history, row, tau)  # fmt: skip


def _bounds(
    lower: ArrayLike | None, upper: ArrayLike | None, p: int
) -> tuple[FloatArray, FloatArray]:
    """Box bounds as two (p,) vectors; infinities allowed, NaN and crossed bounds refused."""
    result = []
    for name, value, default in (("lower_bound", lower, -np.inf), ("upper_bound", upper, np.inf)):
        array = np.full(p, default) if value is None else np.asarray(value, dtype=float)
        if array.ndim == 0:
            array = np.full(p, float(array))
        if array.shape != (p,):
            raise DimensionMismatch(name, (p,), array.shape)
        if np.isnan(array).any():
            raise ValueError(f"{name} has NaN entries; use ±inf for an unbounded parameter")
        result.append(array)
    if (result[0] > result[1]).any():
        raise ValueError("lower_bound exceeds upper_bound somewhere; swap or widen them")
    return result[0], result[1]
