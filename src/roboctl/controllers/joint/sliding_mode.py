"""Sliding-mode control on the surface ``s = ė + λ e``, with an optional boundary layer."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import (
    _broadcast_fields,
    _gain_vector,
    _inertia_diagonal,
    _matching_sizes,
)
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand

_FIELDS = ("bandwidth", "switching_gain", "boundary_layer")

#: Defaults: relative model error covered by the switching gain, and the acceleration [rad/s²]
#: whose inertial torque it covers on top of gravity at home.
_UNCERTAINTY = 0.3
_ACCELERATION = 30.0
#: Defaults: bandwidth [rad/s] of the surface dynamics inside the boundary layer, as a
#: multiple of the surface's own bandwidth λ.
_LAYER_TO_SURFACE_BANDWIDTH = 5.0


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
    def defaults(cls, model: RobotModel) -> SlidingModeGains:
        """Gains for a model believed to within 30 %: ``λ = 20`` rad/s;
        ``K = 0.3 (|g(home)| + 30 rad/s² · Mii)`` [N·m], i.e. 30 % of gravity at home plus of
        the inertial torque of a 30 rad/s² motion, ``Mii`` the mass-matrix diagonal at home;
        and ``φ = K / (Mii · 5λ)`` [rad/s], so that inside the layer the law is a PD of
        ``K/φ = 100 Mii`` on ``s`` (``Kd dt / Mii = 0.1`` at 1 kHz: far from the sampling
        limit). Raise ``K`` for larger model errors (a payload, a heavier arm).
        """
        bandwidth = 20.0
        inertia = _inertia_diagonal(model)
        gravity = np.abs(model.gravity(model.home))
        switching_gain = _UNCERTAINTY * (gravity + _ACCELERATION * inertia)
        layer = switching_gain / (inertia * _LAYER_TO_SURFACE_BANDWIDTH * bandwidth)
        return cls(
            bandwidth=np.full(model.dof, bandwidth),
            switching_gain=switching_gain,
            boundary_layer=layer,
        )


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

    requires: ClassVar[Capability] = Capability.MODEL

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
        self._K = self.gains.switching_gain
        self._inverse_layer = 1.0 / self.gains.boundary_layer
        self._saturate = switching is SwitchingFunction.SATURATION

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.model.dof

    def reset(self, state: RobotState) -> None:
        """Check the state fits the model; the law has no memory to clear."""
        self.model.check_q(state.q)
        self.model.check_v(state.v)

    def sliding_variable(self, state: RobotState, ref: Reference) -> FloatArray:
        """``s = ė + λ e`` [rad/s] at this state and reference."""
        result: FloatArray = (ref.v - state.v) + self._lambda * (ref.q - state.q)
        return result

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m]."""
        q, v = state.q, state.v
        de = ref.v - v
        lambda_de = self._lambda * de
        s = self._lambda * (ref.q - q)
        s += de
        lambda_de += ref.a
        tau = self.model.inverse_dynamics(q, v, lambda_de)
        if self._saturate:
            s *= self._inverse_layer
            tau += self._K * np.minimum(np.maximum(s, -1.0), 1.0)
        else:
            tau += self._K * np.sign(s)
        return TorqueCommand(tau)
