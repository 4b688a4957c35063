"""The per-tick task-space terms the laws share: frame kinematics, ``M⁻¹`` and ``Λ`` solves.

A task-space tick on a 7-joint arm is dominated by fixed per-call costs (≈ 0.5 µs per NumPy
call, 1–2 µs per Pinocchio call) rather than by arithmetic, so :class:`TaskFrame` computes what
a law asks for in as few calls as it can, on the law's own Pinocchio workspace:

* one kinematics pass (``computeJointJacobians``) or one dynamics pass (``computeAllTerms``:
  ``M``, ``h``, the Jacobians and the ``q̈ = 0`` accelerations that give ``J̇ q̇``)
  per tick, and no SE3 or Jacobian copies beyond the one Pinocchio returns;
* ``M⁻¹`` by Pinocchio's O(n²) ``computeMinverse``, applied to ``J`` by one BLAS call;
* ``Λ x = (J M⁻¹ Jᵀ)⁻¹ x`` by a Cholesky solve away from singularities and Chiaverini's
  damped inverse (:func:`~roboctl.models.robot_model.damped_inverse`) near them, exactly as
  :meth:`~roboctl.models.robot_model.DynamicsTerms.operational_space` damps ``Λ``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg import blas, lapack

from roboctl.controllers.task_space.task_axes import TaskAxes
from roboctl.models.robot_model import RobotModel, damped_inverse
from roboctl.types import FloatArray

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class TaskFrame:
    """One law's workspace for the task-space terms of one frame.

    Args:
        model: The robot model.
        axes: The task coordinates (the rows of the world-aligned frame Jacobian).
        frame: The task frame (default: the model's tool frame).
        singular_threshold: Eigenvalue of ``Λ⁻¹`` [1/kg] below which ``Λ`` is damped.
        max_damping: Damping ``λ²`` [1/kg²] reached at an exact singularity.
    """

    def __init__(
        self,
        model: RobotModel,
        axes: TaskAxes,
        *,
        frame: str | None = None,
        singular_threshold: float = 1e-2,
        max_damping: float = 1e-2,
    ) -> None:
        self.pinocchio_model = model.pinocchio_model
        self.data = self.pinocchio_model.createData()
        self.frame_id = model.frame_id(model.tool_frame if frame is None else frame)
        self.axes = axes
        self.count = k = axes.count
        self._rows = axes.rows
        self._partial = k < 6
        self.singular_threshold = singular_threshold
        self.max_damping = max_damping
        self._shift = singular_threshold * np.eye(k)
        #: All six rows of the last pass's Jacobian (the task rows are a view of it).
        self.full_jacobian = np.zeros((6, model.dof))

    # ------------------------------------------------------------------------ kinematics

    def kinematics(self, q: FloatArray) -> tuple[pin.SE3, FloatArray]:
        """One kinematics pass at ``q`` [rad]: the frame's world pose [m] and the task rows of
        its world-aligned Jacobian [m/rad, rad/rad] (a fresh array), linear first."""
        model, data = self.pinocchio_model, self.data
        pin.computeJointJacobians(model, data, q)
        return self._frame_terms()

    def dynamics(self, q: FloatArray, v: FloatArray) -> tuple[pin.SE3, FloatArray]:
        """One dynamics pass at ``(q, v)`` [rad, rad/s] (``computeAllTerms``): as
        :meth:`kinematics`, and afterwards :attr:`M_upper` [kg·m²], :attr:`h` [N·m] and
        :meth:`bias` read this pass."""
        pin.computeAllTerms(self.pinocchio_model, self.data, q, v)
        return self._frame_terms()

    def _frame_terms(self) -> tuple[pin.SE3, FloatArray]:
        model, data, frame = self.pinocchio_model, self.data, self.frame_id
        pose = pin.updateFramePlacement(model, data, frame)
        J: FloatArray = pin.getFrameJacobian(model, data, frame, _WORLD_ALIGNED)
        self.full_jacobian = J
        return pose, J[self._rows] if self._partial else J

    @property
    def M_upper(self) -> FloatArray:
        """The dynamics pass's ``M`` [kg·m²] (a view; only its upper triangle is valid: apply
        it with BLAS ``dsymv``)."""
        result: FloatArray = self.data.M
        return result

    @property
    def h(self) -> FloatArray:
        """The dynamics pass's ``C q̇ + g`` [N·m] (a view: copy before modifying)."""
        result: FloatArray = self.data.nle
        return result

    def bias(self) -> FloatArray:
        """``J̇ q̇`` (task rows) [m/s², rad/s²] after :meth:`dynamics`: the frame's classical
        acceleration at ``q̈ = 0``, which ``computeAllTerms`` leaves in its accelerations."""
        acceleration = pin.getFrameClassicalAcceleration(
            self.pinocchio_model, self.data, self.frame_id, _WORLD_ALIGNED
        ).vector
        result: FloatArray = acceleration[self._rows] if self._partial else acceleration
        return result

    # ------------------------------------------------------------------------ mass solves

    def mass_projections(self, q: FloatArray, J: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``Λ⁻¹ = J M⁻¹ Jᵀ`` (k, k) [1/kg, m²/(kg·m²)] and ``J M⁻¹`` (k, n) at ``q`` [rad]
        (``J M⁻¹ τ₀`` is then one product).

        ``M⁻¹`` is Pinocchio's O(n²) ``computeMinverse``, applied to ``Jᵀ`` by BLAS
        ``dsymm``, which reads the triangle Pinocchio fills (no symmetrising copy).
        ``np.dot`` rather than ``@``: on these sizes its dispatch costs a third less."""
        M_inv = pin.computeMinverse(self.pinocchio_model, self.data, q)
        # Transposed views are Fortran-ordered, so f2py passes them without copies: M⁻¹'s
        # upper triangle is the lower one of M_inv.T, and M⁻¹ Jᵀ comes out (n, k).
        M_inv_JT = blas.dsymm(1.0, M_inv.T, J.T, lower=1)
        Lambda_inv: FloatArray = np.dot(J, M_inv_JT)
        J_M_inv: FloatArray = M_inv_JT.T
        return Lambda_inv, J_M_inv

    def lambda_times(self, Lambda_inv: FloatArray, rhs: FloatArray) -> FloatArray:
        """``Λ rhs`` with ``Λ = (Λ⁻¹)⁻¹`` (the task-space inertia [kg, kg·m²]), damped near
        singularities as :func:`~roboctl.models.robot_model.damped_inverse` damps it.

        ``Λ⁻¹ − σ_t I`` has a Cholesky factor exactly when the smallest eigenvalue of
        ``Λ⁻¹`` exceeds the threshold ``σ_t``: then ``Λ`` is undamped and one Cholesky solve
        of ``Λ⁻¹ x = rhs`` gives ``Λ rhs``. Otherwise the eigendecomposition sets the damping
        (an eigendecomposition costs ten Cholesky factors, so only near singularities)."""
        _, shifted_info = lapack.dpotrf(Lambda_inv - self._shift)
        if shifted_info == 0:
            _, solution, info = lapack.dposv(Lambda_inv, rhs)
            if info == 0:
                result: FloatArray = solution
                return result
        inverse, eigenvectors, _ = damped_inverse(
            Lambda_inv, self.singular_threshold, self.max_damping
        )
        result = eigenvectors @ (inverse * (eigenvectors.T @ rhs))
        return result
