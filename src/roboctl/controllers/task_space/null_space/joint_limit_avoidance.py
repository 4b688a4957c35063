"""Joint-limit avoidance: a log-barrier potential active only near the position limits."""

from __future__ import annotations

import numpy as np

from roboctl._validation import ArrayLike, broadcast_vector
from roboctl.controllers.gains import _positive_number, gain_inertia
from roboctl.errors import InvalidGains
from roboctl.models.robot_model import DynamicsTerms, RobotModel
from roboctl.types import FloatArray, RobotState, TaskReference

# Distances to a limit are floored here [rad] so the barrier stays finite past a limit.
_SMALLEST_DISTANCE = 1e-4


class JointLimitAvoidance:
    """Pushes joints out of a band of width ``margin`` next to each position limit.

    With ``ρ`` the distance [rad] to the nearer limit and ``ρ₀ = margin``, the potential
    ``U(ρ) = k (ln(ρ₀/ρ) + ρ/ρ₀ − 1)`` is zero (with zero slope) at the band's inner edge and
    in the middle of the range, and grows without bound at the limit; its torque
    ``τ₀ = k (1/ρ − 1/ρ₀)`` points away from the limit. Inside the band a damping
    ``−d (1 − ρ/ρ₀) q̇`` acts on motion toward the limit only, so the barrier does not bounce
    the joint back. The torque per joint is capped at ``max_torque``. Joints without finite
    limits are left alone.

    Args:
        model: The robot model; its ``limits.position_min/max`` are avoided.
        margin: Band width ``ρ₀`` [rad] (scalar or per joint); at most a quarter of each
            joint's range is used.
        stiffness: ``k`` [N·m·rad] per joint; default ``ω² Mii ρ₀² / 4`` with ``ω = 10`` rad/s
            (the barrier's local stiffness ``k/ρ²`` at mid-band is ``ω² Mii``).
        damping: ``d`` [N·m·s/rad] per joint at the limit; default ``2 ω Mii``.
        max_torque: Cap [N·m] per joint; default the model's torque limits (50 N·m where
            unpublished).
    """

    def __init__(
        self,
        model: RobotModel,
        *,
        margin: ArrayLike = 0.2,
        stiffness: ArrayLike | None = None,
        damping: ArrayLike | None = None,
        max_torque: ArrayLike | None = None,
    ) -> None:
        n = model.dof
        lo, hi = model.limits.position_min, model.limits.position_max
        self._active = np.isfinite(lo) & np.isfinite(hi)
        width = np.where(self._active, hi - lo, 1.0)
        rho0 = _positive_vector("margin", margin, n)
        self.margin = np.minimum(rho0, 0.25 * width)
        inertia = gain_inertia(model)
        omega = 10.0
        self.stiffness = (
            omega**2 * inertia * self.margin**2 / 4.0
            if stiffness is None
            else _positive_vector("stiffness", stiffness, n)
        )
        self.damping = (
            2.0 * omega * inertia
            if damping is None
            else _positive_vector("damping", damping, n, allow_zero=True)
        )
        published = model.limits.torque_max
        self.max_torque = (
            np.where(np.isfinite(published), published, 50.0)
            if max_torque is None
            else _positive_vector("max_torque", max_torque, n)
        )
        self._dof = n
        # Inactive joints get limits so far away that their band is never entered.
        self._lower_edge = np.where(self._active, lo + self.margin, -np.inf)
        self._upper_edge = np.where(self._active, hi - self.margin, np.inf)
        self._lo = np.where(self._active, lo, -np.inf)
        self._hi = np.where(self._active, hi, np.inf)
        self._inverse_margin = 1.0 / self.margin

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self._dof

    def torque(self, terms: DynamicsTerms, state: RobotState, ref: TaskReference) -> FloatArray:
        """Barrier plus one-sided damping torque [N·m]; zero in the middle band."""
        q, v = state.q, state.v
        tau = np.zeros(self._dof)
        near_lower = q < self._lower_edge
        near_upper = q > self._upper_edge
        if not (near_lower.any() or near_upper.any()):
            return tau
        rho_lower = np.maximum(q - self._lo, _SMALLEST_DISTANCE)
        rho_upper = np.maximum(self._hi - q, _SMALLEST_DISTANCE)
        k, d, inv = self.stiffness, self.damping, self._inverse_margin
        push_up = k * (1.0 / rho_lower - inv) - d * (1.0 - rho_lower * inv) * np.minimum(v, 0.0)
        push_down = k * (1.0 / rho_upper - inv) + d * (1.0 - rho_upper * inv) * np.maximum(v, 0.0)
        tau[near_lower] = np.minimum(push_up, self.max_torque)[near_lower]
        tau[near_upper] = -np.minimum(push_down, self.max_torque)[near_upper]
        return tau


def _positive_vector(
    field: str, value: ArrayLike, n: int, *, allow_zero: bool = False
) -> FloatArray:
    """``value`` broadcast to ``n`` entries, each finite and positive (or zero), else
    InvalidGains naming ``field``."""
    try:
        array = broadcast_vector(field, value, n)
    except ValueError as e:
        raise InvalidGains(field, f"needs one finite value or {n}, got {value!r}") from e
    for entry in array:
        _positive_number(field, float(entry), allow_zero=allow_zero)
    return array
