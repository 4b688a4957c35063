"""De Luca's generalised-momentum observer of external joint torques and tool wrench."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv

from roboctl._validation import ArrayLike, broadcast_vector, positive_period
from roboctl.models.friction import JointFriction
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, RobotState


class MomentumObserver:
    """Residual ``r`` of the generalised momentum ``p = M(q) q̇`` (De Luca & Mattone, 2003).

    ``r(t) = K_O [p(t) − p(0) − ∫ (τ + Cᵀ(q, q̇) q̇ − g(q) + r) dt]`` obeys ``ṙ = K_O (τ_ext − r)``:
    a first-order filter of the external joint torque with time constant ``1/K_O`` that needs
    no joint acceleration. Integrated at the control period with the left-rectangle rule.

    The tool wrench follows from ``τ_ext = Jᵀ F`` by damped least squares,
    ``F = (J Jᵀ + λ² I)⁻¹ J τ_ext``, with ``J`` the world-aligned tool Jacobian: F is the
    wrench the environment applies to the robot at the tool origin [N, N·m], world axes,
    linear part first.

    Args:
        model: The robot model (its M, C, g are what the observer trusts).
        gain: Observer gain ``K_O`` [1/s], scalar or one per joint.
        control_period: Time between updates [s].
        friction: Joint friction the observer knows; ``None`` counts friction as external.
        wrench_damping: ``λ²`` of the wrench least squares [m²]; keeps F bounded near
            singularities.
    """

    def __init__(
        self,
        model: RobotModel,
        gain: ArrayLike,
        control_period: float,
        *,
        friction: JointFriction | None = None,
        wrench_damping: float = 1e-6,
    ) -> None:
        self.gain = broadcast_vector("gain", gain, model.dof)
        if (self.gain <= 0).any():
            raise ValueError(f"observer gain must be positive [1/s], got {self.gain.tolist()}")
        control_period = positive_period(control_period)
        if (self.gain * control_period >= 1).any():
            raise ValueError(
                f"observer gain × control period must stay below 1 for a stable discrete "
                f"observer, got {(self.gain * control_period).max():.3g}; lower the gain"
            )
        self.model = model
        self.control_period = float(control_period)
        self.friction = friction
        self.wrench_damping = float(wrench_damping)
        self._pin_model = model.pinocchio_model
        self._data = self._pin_model.createData()
        self._tool = model.frame_id(model.tool_frame)
        self._p0 = np.zeros(model.dof)
        self._integral = np.zeros(model.dof)
        self._residual = np.zeros(model.dof)
        self._beta = np.zeros(model.dof)
        self._q = model.home.copy()

    @property
    def external_torque(self) -> FloatArray:
        """Current estimate of the external joint torques [N·m]."""
        return self._residual

    def reset(self, state: RobotState) -> None:
        """Start from ``state`` with zero residual (no contact assumed at start)."""
        self._p0 = self._momentum_and_beta(state)
        self._integral = np.zeros(self.model.dof)
        self._residual = np.zeros(self.model.dof)

    def update(self, state: RobotState, tau_applied: FloatArray) -> FloatArray:
        """Fold in ``tau_applied`` [N·m], held since the last update, and the new ``state``;
        return the external-torque estimate [N·m]."""
        tau = tau_applied
        if self.friction is not None:
            tau = tau - self.friction.torque(state.v)
        # β and r from the previous sample: the left-rectangle rule over the last period.
        self._integral += self.control_period * (tau + self._beta + self._residual)
        p = self._momentum_and_beta(state)
        self._residual = self.gain * (p - self._p0 - self._integral)
        return self._residual

    def wrench(self) -> FloatArray:
        """External wrench at the tool [N, N·m], world-aligned, linear first (see class)."""
        J = pin.computeFrameJacobian(
            self._pin_model, self._data, self._q, self._tool, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        JJt = J @ J.T
        JJt[np.diag_indices(6)] += self.wrench_damping
        # LAPACK's Cholesky solve directly (JJᵀ + λ²I is positive definite): a fifth of the
        # cost of np.linalg.solve's wrapper on a 6×6 system.
        _, result, info = dposv(JJt, J @ self._residual)
        if info != 0:
            result = np.linalg.solve(JJt, J @ self._residual)
        return np.asarray(result, dtype=float)

    def _momentum_and_beta(self, state: RobotState) -> FloatArray:
        """``p = M q̇`` and, stored for the next step, ``β = Cᵀ q̇ − g`` at ``state``."""
        model, data, q, v = self._pin_model, self._data, state.q, state.v
        self._q = q
        g = np.array(pin.computeGeneralizedGravity(model, data, q))
        # M q̇ = RNEA(q, 0, q̇) − g: O(n), no mass matrix formed.
        p: FloatArray = pin.rnea(model, data, q, np.zeros_like(v), v) - g
        C = pin.computeCoriolisMatrix(model, data, q, v)
        self._beta = C.T @ v - g
        return p
