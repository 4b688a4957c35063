"""Singularity avoidance: gradient ascent of the tool's manipulability in the null space."""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from roboctl.controllers.gains import _positive_number
from roboctl.models.robot_model import DynamicsTerms, RobotModel
from roboctl.types import FloatArray, RobotState, TaskReference

_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")


class SingularityAvoidance:
    """``τ₀ = k ∇w(q) − d q̇`` with Yoshikawa's manipulability ``w = √det(J Jᵀ)`` of the
    world-aligned 6-D tool Jacobian (``√det(Jᵀ J)`` for arms with fewer than 6 joints: in
    both cases the product of ``J``'s singular values).

    The gradient is analytic and costs O(n) cross products, from ``J`` alone. For revolute
    joints (axis ``z_k``, column ``J_k = [L_k; z_k]`` at the tool point), turning joint ``k``
    rotates every column distal to it and moves the tool point, so
    ``∂J_i/∂q_k = [z_k × L_i; z_k × z_i]`` for ``k ≤ i`` and ``[z_i × L_k; 0]`` for ``k > i``;
    with ``∂w/∂q_k = w tr(∂J/∂q_k J⁺)`` this collapses to
    ``∂w/∂q_k = z_k · Σ_{i ≥ k} (L_i × P_i + z_i × Q_i) + L_k · Σ_{i < k} (P_i × z_i)``
    where ``[P_i; Q_i]`` is row ``i`` of ``w J⁺``. ``w J⁺ = Σ_j (∏_{l≠j} σ_l) v_j u_jᵀ`` is
    formed from the singular values without dividing by the smallest, so the gradient stays
    finite (and exact) at a singularity, where it matters.

    Args:
        model: The robot model; every joint must be revolute.
        gain: ``k`` [N·m per unit of ``w``], positive.
        damping: ``d`` [N·m·s/rad] on every joint, non-negative.
        frame: Frame whose Jacobian defines ``w`` (default: the tool).
    """

    def __init__(
        self,
        model: RobotModel,
        *,
        gain: float = 50.0,
        damping: float = 2.0,
        frame: str | None = None,
    ) -> None:
        kinds = [joint.shortname() for joint in model.pinocchio_model.joints[1:]]
        others = sorted({kind for kind in kinds if kind not in _REVOLUTE})
        if others:
            raise ValueError(
                f"SingularityAvoidance needs revolute joints only, {model.name!r} has "
                f"{', '.join(others)}; use a posture task on this robot instead"
            )
        self.gain = _positive_number("gain", gain)
        self.damping = _positive_number("damping", damping, allow_zero=True)
        self.frame = model.tool_frame if frame is None else frame
        model.frame_id(self.frame)  # UnknownName now, not on the first tick
        self._dof = model.dof

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self._dof

    def manipulability(self, J: FloatArray) -> float:
        """``w = √det(J Jᵀ)`` [-] (the product of ``J``'s singular values)."""
        return float(np.prod(np.linalg.svd(J, compute_uv=False)))

    def gradient(self, J: FloatArray) -> FloatArray:
        """``∂w/∂q`` (n,) [1/rad] at the configuration whose tool Jacobian is ``J`` (6, n)."""
        U, sigma, Vt, _ = lapack.dgesvd(J, full_matrices=0)  # thin SVD, no NumPy wrapper
        # ∏_{l≠j} σ_l for each j from prefix and suffix products: no division (σ_min may be 0).
        before = np.cumprod(np.concatenate(([1.0], sigma[:-1])))
        after = np.cumprod(np.concatenate(([1.0], sigma[:0:-1])))[::-1]
        scaled_pinv_T = (U * (before * after)) @ Vt  # (w J⁺)ᵀ, (6, n)
        L, z = J[:3], J[3:]
        P, Q = scaled_pinv_T[:3], scaled_pinv_T[3:]
        proximal = _cross(L, P) + _cross(z, Q)  # summed over i ≥ k
        distal = _cross(P, z)  # summed over i < k
        from_k_on = np.cumsum(proximal[:, ::-1], axis=1)[:, ::-1]
        before_k = np.cumsum(distal, axis=1) - distal
        gradient: FloatArray = (z * from_k_on).sum(axis=0) + (L * before_k).sum(axis=0)
        return gradient

    def torque(self, terms: DynamicsTerms, state: RobotState, ref: TaskReference) -> FloatArray:
        """``k ∇w − d q̇`` [N·m]."""
        tau = self.gain * self.gradient(terms.frame_jacobian_world(self.frame))
        tau -= self.damping * state.v
        return tau


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Column-wise ``a × b`` of two (3, n) arrays (several times faster than ``np.cross``)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )
