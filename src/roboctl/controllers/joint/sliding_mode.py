"""Sliding-mode control on the surface ``s = ė + λ e``, with an optional boundary layer."""

from __future__ import annotations

import enum
import logging
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from roboctl._numba import kernel
from roboctl._validation import ArrayLike, check_state
from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import (
    _bounded_number,
    _broadcast,
    _broadcast_fields,
    _gain_vector,
    _matching_sizes,
    _positive_number,
)
from roboctl.controllers.joint.model_error_bound import model_error_bound
from roboctl.controllers.joint.pd_gravity import _check_sizes, _size_error
from roboctl.controllers.references import joint_reference
from roboctl.errors import InvalidGains
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand

logger = logging.getLogger(__name__)

_FIELDS = ("bandwidth", "switching_gain", "boundary_layer")

#: Defaults: bandwidth [rad/s] of the surface dynamics inside the boundary layer, as a
#: multiple of the surface's own bandwidth λ.
_LAYER_TO_SURFACE_BANDWIDTH = 5.0
#: Defaults: the reference envelope is this fraction of the robot's velocity and acceleration
#: limits, each capped first at the caps below [rad/s, rad/s²]: the envelope of the
#: registry's default joint references (its Fourier excitation is drawn within exactly this
#: envelope; its ±0.25 rad quintics stay far inside).
_ENVELOPE_FRACTION = 0.5
_SPEED_CAP = 2.0
_ACCELERATION_CAP = 4.0
#: Defaults: the fixed-point iteration for K stops at this relative change...
_CONVERGED = 1e-9
#: ... or gives up after this many rounds (the built-in arms need 10–40).
_MAX_ROUNDS = 500


class SwitchingFunction(enum.Enum):
    """The discontinuous (or smoothed) part of the sliding-mode law, ``K · switch(s)``."""

    SIGN = "sign"
    """``sign(s)``: ideal sliding, and chattering at the control rate."""
    SATURATION = "saturation"
    """``sat(s / φ)``: linear inside the boundary layer ``|s| ≤ φ``, so no chattering; the
    surface is then held to ``|s| ≤ φ`` rather than ``s = 0`` (Slotine & Li, 1991, §7.3)."""


@dataclass(frozen=True, kw_only=True)
class SlidingModeGains:
    """Sliding-mode gains, per joint (a scalar is used for every joint).

    Attributes:
        bandwidth: ``λ`` [1/s] of the surface ``s = ė + λ e``, positive: on the surface the
            error decays as ``exp(−λ t)``.
        switching_gain: ``K`` [N·m], positive; must exceed the model error the law faces.
        boundary_layer: ``φ`` [rad/s], positive: the half-width of the boundary layer used by
            :attr:`SwitchingFunction.SATURATION`; inside it, ``|e| ≤ φ / λ`` after transients.
    """

    bandwidth: FloatArray
    switching_gain: FloatArray
    boundary_layer: FloatArray

    def __post_init__(self) -> None:
        vectors = {
            name: _gain_vector(name, getattr(self, name), allow_zero=False) for name in _FIELDS
        }
        _matching_sizes(vectors)
        for name, vector in vectors.items():
            object.__setattr__(self, name, vector)

    def for_dof(self, dof: int) -> SlidingModeGains:
        """The gains broadcast to ``dof`` joints; InvalidGains if they do not fit."""
        return SlidingModeGains(**_broadcast_fields(self, _FIELDS, dof))

    @classmethod
    def defaults(
        cls,
        model: RobotModel,
        *,
        mass_uncertainty: float = 0.2,
        reference_speed: ArrayLike | None = None,
        reference_acceleration: ArrayLike | None = None,
        unmodelled_torque: ArrayLike = 0.0,
        bandwidth: float = 20.0,
        margin: float = 0.1,
    ) -> SlidingModeGains:
        """Gains whose switching term covers a declared model error, so that the law's claim
        ``|e_i| ≤ φ_i / λ_i`` (after reaching) holds for every robot within it.

        The model error covered: every link's mass and rotational inertia (about its centre
        of mass) within ``±mass_uncertainty`` of the model's, along any reference with
        ``|q̇_ref,i| ≤ reference_speed_i`` and ``|q̈_ref,i| ≤ reference_acceleration_i``.

        What is bounded, and how: ``K_i = (1 + margin) · F_i`` with ``F_i`` a bound on
        ``|Δ_i|``, ``Δ = (M − M̂) q̈_r + (C − Ĉ) q̇ + (g − ĝ)`` the error the surface
        dynamics ``M ṡ = Δ − K switch(s)`` see, plus ``unmodelled_torque_i``. The bound
        (:func:`~roboctl.controllers.joint.model_error_bound.model_error_bound`) uses the
        full inertia matrix: row-wise absolute sums of every link's share of ``M``, ``C``
        and ``g``, maximised over configurations sampled within the position limits. ``Δ``
        is taken at the law's own ``q̈_r = q̈_ref + λ ė`` and the actual ``q̇ = q̇_ref − ė``,
        not at the reference: after reaching, ``|s| ≤ φ`` and ``|e| ≤ φ/λ``, so
        ``|ė| = |s − λ e| ≤ 2φ``, and ``F`` covers ``|q̇_i| ≤ reference_speed_i + 2φ_i``
        and ``|q̈_r,i| ≤ reference_acceleration_i + 2λφ_i``. Since ``φ`` grows with ``K``
        (below), ``K`` is the least fixed point of that map, found by iterating from the
        reference envelope alone (the iterates increase monotonically). The argument is
        self-consistent: if every ``|s_i| ≤ φ_i``, then every ``|Δ_i| < K_i``, which keeps
        ``|s_i| ≤ φ_i |Δ_i| / K_i < φ_i``.

        ``λ = bandwidth`` on every joint, and ``φ_i = K_i / (5λ Mii)`` [rad/s] with ``Mii``
        the mass-matrix diagonal at home, so that inside the layer the law is a PD on ``s``
        of ``K/φ = 5λ Mii = 100 Mii`` at the default λ (``(K/φ) dt / Mii = 0.1`` at 1 kHz:
        far from the sampling limit).

        The default envelope is the registry's default joint references': half the robot's
        velocity and acceleration limits, capped first at 2 rad/s and 4 rad/s² (so at most
        1 rad/s and 2 rad/s²). On the Panda that gives ``K`` ≈ 9–20 N·m on joints 1–4 and
        0.1–1.3 N·m on the wrist, well within its torque limits (87 and 12 N·m), and
        ``φ/λ`` ≤ 0.012 rad. Over its full velocity and acceleration limits the sound ``K``
        is about 4–6× larger (85 N·m on joint 1, at its 87 N·m limit) and the tracking bound
        as much wider: pass a wider envelope only for motions that need it. At the default
        envelope a finite ``K`` exists on the Panda up to ``mass_uncertainty`` ≈ 0.28 (on
        the UR5 and iiwa up to ≈ 0.43). A warning is logged when ``K`` exceeds a torque
        limit (the claim cannot hold once torques saturate).

        Args:
            model: The nominal model the law uses.
            mass_uncertainty: ``δ`` in (0, 1): the relative bound on every link's mass and
                rotational inertia that the switching term must cover.
            reference_speed: Bound on ``|q̇_ref|`` [rad/s], scalar or per joint; default as
                above.
            reference_acceleration: Bound on ``|q̈_ref|`` [rad/s²], scalar or per joint;
                default as above.
            unmodelled_torque: Bound [N·m] on any other torque the model misses (joint
                friction, a cable), scalar or per joint, non-negative; added to ``F``.
            bandwidth: ``λ`` [1/s] of the surface, positive.
            margin: ``η / F`` > 0: how far ``K`` exceeds the bound (it also covers the
                configurations between the samples).

        Raises:
            InvalidGains: For an argument out of range, or when no finite ``K`` covers the
                error its own boundary layer lets in (lower the uncertainty or the envelope).
        """
        delta = _bounded_number("mass_uncertainty", mass_uncertainty, above=0.0, below=1.0)
        lam = _positive_number("bandwidth", bandwidth)
        gain_over_bound = 1.0 + _positive_number("margin", margin)
        limits, dof = model.limits, model.dof
        speed = _envelope("reference_speed", reference_speed, limits.velocity_max, _SPEED_CAP, dof)
        acceleration = _envelope(
            "reference_acceleration",
            reference_acceleration,
            limits.acceleration_max,
            _ACCELERATION_CAP,
            dof,
        )
        disturbance = _broadcast(
            "unmodelled_torque",
            _gain_vector("unmodelled_torque", unmodelled_torque, allow_zero=True),
            dof,
        )
        # The layer's width is set on the plain diagonal (the claim |e| ≤ φ/λ is per joint);
        # gain_inertia's lowered scale would widen it faster than K grows on a light mode.
        inertia = np.diag(model.mass_matrix(model.home)).copy()
        layer_per_gain = 1.0 / (_LAYER_TO_SURFACE_BANDWIDTH * lam * inertia)  # φ / K
        switching_gain, converged = np.zeros(dof), False
        for _ in range(_MAX_ROUNDS):
            layer = switching_gain * layer_per_gain
            bound = model_error_bound(
                model,
                mass_uncertainty=delta,
                speed=speed + 2.0 * layer,
                acceleration=acceleration + 2.0 * lam * layer,
            )
            previous, switching_gain = switching_gain, gain_over_bound * (bound + disturbance)
            converged = bool((switching_gain - previous <= _CONVERGED * switching_gain).all())
            if converged or not np.isfinite(switching_gain).all():
                break
        if not (converged and np.isfinite(switching_gain).all()):
            raise InvalidGains(
                "mass_uncertainty",
                f"no finite switching gain covers {delta:g} over this reference envelope: "
                "the boundary layer widens with K and lets in more error than K covers; "
                "lower mass_uncertainty, reference_speed or reference_acceleration",
            )
        over = switching_gain > limits.torque_max
        if over.any():
            logger.warning(
                "sliding-mode switching gain %s N·m exceeds the torque limits %s N·m on joints "
                "%s: the claim |e| ≤ φ/λ cannot hold there once torques saturate",
                np.round(switching_gain, 3).tolist(), limits.torque_max.tolist(),
                np.flatnonzero(over).tolist(),
            )  # fmt: skip
        return cls(
            bandwidth=np.full(dof, lam),
            switching_gain=switching_gain,
            boundary_layer=switching_gain * layer_per_gain,
        )


def _envelope(
    field: str, value: ArrayLike | None, limit: FloatArray, cap: float, dof: int
) -> FloatArray:
    """``value`` per joint, or by default ``_ENVELOPE_FRACTION · min(limit, cap)``."""
    if value is None:
        return _ENVELOPE_FRACTION * np.minimum(limit, cap)
    return _broadcast(field, _gain_vector(field, value, allow_zero=True), dof)


class SlidingModeController:
    """``τ = M̂ (q̈_ref + λ ė) + Ĉ q̇ + ĝ + K switch(s)``, ``s = ė + λ e``, ``e = q_ref − q``.

    The model part is one recursive Newton–Euler pass, ``RNEA(q, q̇, q̈_ref + λ ė)``. With the
    true dynamics ``M q̈ + C q̇ + g = τ``, the surface obeys ``M ṡ = Δ − K switch(s)``, where
    ``Δ = (M − M̂)(q̈_ref + λ ė) + (C − Ĉ) q̇ + (g − ĝ)`` is the model error. With
    ``e = q_ref − q``, ``s > 0`` means the joint lags the reference, so ``+K sign(s)`` pushes
    it forward; ``K > |Δ|`` per joint makes the surface attractive. With the boundary layer,
    ``s`` settles where ``K s / φ = Δ``, i.e. ``|s| ≤ φ |Δ| / K < φ``, and then
    ``|e| ≤ φ / λ``.

    Args:
        model: The nominal model (``M̂, Ĉ, ĝ``).
        gains: Surface bandwidth, switching gain and boundary layer.
        switching: ``sign`` or the boundary-layer saturation (default).
    """

    requires: Capability = Capability.MODEL | Capability.JOINT_REFERENCE

    def __init__(
        self,
        model: RobotModel,
        gains: SlidingModeGains,
        *,
        switching: SwitchingFunction = SwitchingFunction.SATURATION,
    ) -> None:
        if not isinstance(switching, SwitchingFunction):
            raise TypeError(
                f"switching must be a SwitchingFunction member, got {switching!r}; "
                f"choose one of {', '.join(m.name for m in SwitchingFunction)}"
            )
        self.model = model
        self.gains = gains.for_dof(model.dof)
        self.switching = switching
        self._lambda = self.gains.bandwidth
        self._saturate = switching is SwitchingFunction.SATURATION
        # One constants array, rows [λ, K, 1/φ], and one work array, rows [q̈_ref + λ ė,
        # K switch(s)], so that a tick's kernel call passes two arrays for five (each array
        # argument costs ≈ 0.1 µs in Numba's dispatch); the rows are views made once.
        g = self.gains
        self._constants = np.array([g.bandwidth, g.switching_gain, 1.0 / g.boundary_layer])
        self._work = np.zeros((2, model.dof))
        self._acceleration, self._switching_torque = self._work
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
        check_state("SlidingModeController", state, self.model.dof)

    def sliding_variable(self, state: RobotState, ref: Reference) -> FloatArray:
        """``s = ė + λ e`` [rad/s] at this state and reference."""
        ref = joint_reference(ref, "SlidingModeController")
        result: FloatArray = (ref.v - state.v) + self._lambda * (ref.q - state.q)
        return result

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m]; MissingJointReference for anything but a JointReference."""
        ref = joint_reference(ref, "SlidingModeController")
        q, v = state.q, state.v
        if _surface_terms(self._constants, q, v, ref.q, ref.v, ref.a, self._saturate, self._work):
            raise _size_error("SlidingModeController", self.model.dof, q, v, *ref[1:])
        tau = pin.rnea(self._pin_model, self._data, q, v, self._acceleration)  # a fresh array
        tau += self._switching_torque
        return TorqueCommand(tau)


@kernel
def _surface_terms(
    constants: FloatArray,
    q: FloatArray,
    v: FloatArray,
    q_ref: FloatArray,
    v_ref: FloatArray,
    a_ref: FloatArray,
    saturate: bool,
    work: FloatArray,
) -> int:
    """``work[0] = q̈_ref + λ ė`` and ``work[1] = K switch(s)``, ``s = λ e + ė``, constants
    rows ``[λ, K, 1/φ]``: one compiled call for the NumPy code's eight, in its order of
    operations, with NumPy's ``maximum``, ``minimum`` and ``sign`` (NaN in, NaN out). Returns
    0, or as :func:`~roboctl.controllers.joint.pd_gravity._check_sizes`."""
    status = _check_sizes(q, v, q_ref, v_ref, a_ref, work.shape[1])
    if status:
        return status
    for i in range(q.size):
        de = v_ref[i] - v[i]
        work[0, i] = constants[0, i] * de + a_ref[i]
        s = constants[0, i] * (q_ref[i] - q[i]) + de
        # sat(s/φ) or sign(s)
        layer = np.minimum(np.maximum(s * constants[2, i], -1.0), 1.0)
        work[1, i] = constants[1, i] * (layer if saturate else np.sign(s))
    return 0
