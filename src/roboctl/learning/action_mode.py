"""What a policy's action means: a joint torque, or a residual on top of a base controller."""

from __future__ import annotations

import enum


class ActionMode(enum.Enum):
    """How an action ``u ∈ [-1, 1]ⁿ`` becomes joint torques [N·m]."""

    TORQUE = "torque"
    """``τ = u ⊙ τ_scale``: the policy is the whole controller."""
    RESIDUAL_PD_GRAVITY = "residual_pd_gravity"
    """``τ = τ_PD+g(q, q̇, ref) + ρ u ⊙ τ_scale``: a bounded correction on top of PD + gravity
    compensation (critically damped gains on the controller's nominal model)."""
    RESIDUAL_COMPUTED_TORQUE = "residual_computed_torque"
    """``τ = τ_CT(q, q̇, ref) + ρ u ⊙ τ_scale``: a bounded correction on top of computed
    torque on the controller's nominal model."""

    @property
    def is_residual(self) -> bool:
        """Whether a base controller runs under the policy."""
        return self is not ActionMode.TORQUE
