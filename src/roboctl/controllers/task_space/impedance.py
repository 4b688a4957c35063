"""Impedance control with the full model and a measured (or observed) tool wrench."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import (
    _broadcast_fields,
    _gain_vector,
    _matching_sizes,
    _positive_number,
)
from roboctl.controllers.references import task_reference
from roboctl.controllers.task_space._kernels import impedance_torque, workspace
from roboctl.controllers.task_space.target_impedance import TargetImpedance, _validate_target
from roboctl.controllers.task_space.task_axes import TaskAxes, check_task_axes, task_block
from roboctl.controllers.task_space.task_frame import TaskFrame
from roboctl.errors import RoboctlError
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand

_LAW = "ImpedanceController"


@dataclass(frozen=True, kw_only=True)
class ImpedanceGains:
    """The target impedance of the tool and the posture gains of the null space.

    Attributes:
        inertia: Target inertia ``M_d`` (6, 6) [kg, kg·m²], positive definite (scalar: all
            six axes, (6,): the diagonal).
        damping: Target damping ``D_d`` (6, 6) [N·s/m, N·m·s/rad], positive definite.
        stiffness: Target stiffness ``K_d`` (6, 6) [N/m, N·m/rad], positive semi-definite.
        posture_stiffness: Null-space posture gain per joint [1/s²], non-negative.
        posture_damping: Null-space velocity gain per joint [1/s], non-negative.
    """

    inertia: FloatArray
    damping: FloatArray
    stiffness: FloatArray
    posture_stiffness: FloatArray
    posture_damping: FloatArray

    def __post_init__(self) -> None:
        _validate_target(self)
        kn = _gain_vector("posture_stiffness", self.posture_stiffness, allow_zero=True)
        dn = _gain_vector("posture_damping", self.posture_damping, allow_zero=True)
        _matching_sizes({"posture_stiffness": kn, "posture_damping": dn})
        object.__setattr__(self, "posture_stiffness", kn)
        object.__setattr__(self, "posture_damping", dn)

    @property
    def target(self) -> TargetImpedance:
        """The tool's target impedance alone."""
        return TargetImpedance(inertia=self.inertia, damping=self.damping, stiffness=self.stiffness)

    def for_dof(self, dof: int) -> ImpedanceGains:
        """The posture gains broadcast to ``dof`` joints; InvalidGains if they do not fit."""
        vectors = _broadcast_fields(self, ("posture_stiffness", "posture_damping"), dof)
        return ImpedanceGains(
            inertia=self.inertia, damping=self.damping, stiffness=self.stiffness, **vectors
        )

    @classmethod
    def from_target(
        cls, target: TargetImpedance, *, posture_frequency: float = 5.0
    ) -> ImpedanceGains:
        """``target`` with a critically damped posture loop at ``posture_frequency`` [rad/s]
        (``Kn = ω²``, ``Dn = 2ω``, acceleration units)."""
        omega = _positive_number("posture_frequency", posture_frequency, allow_zero=True)
        return cls(
            inertia=target.inertia,
            damping=target.damping,
            stiffness=target.stiffness,
            posture_stiffness=np.array([omega**2]),
            posture_damping=np.array([2.0 * omega]),
        )

    @classmethod
    def defaults(cls, model: RobotModel) -> ImpedanceGains:
        """5 kg and 0.1 kg·m² of target inertia (near the Panda's own ``Λ``, so the force
        feedback ``(Λ M_d⁻¹ − I) F`` stays moderate), ``ω = 10`` rad/s, critically damped:
        500 N/m and 10 N·m/rad; posture loop at 5 rad/s."""
        target = TargetImpedance.critically_damped()
        return cls.from_target(target).for_dof(model.dof)


class ImpedanceController:
    """Target impedance ``M_d ë + D_d ė + K_d e = F_ext`` of the tool, by inverse dynamics.

    ``e = x − x_d = [p − p_d; log₃(R R_dᵀ)]`` (world axes, tool origin, linear first),
    ``ė = J q̇ − ẋ_d``, with ``x_d, ẋ_d, ẍ_d`` the :class:`~roboctl.types.TaskReference`'s
    ``pose``, ``twist`` and ``acceleration`` and ``q_p`` its ``posture``; ``F_ext`` is
    ``state.wrench``: the wrench the environment exerts on the robot at the tool, from a wrist
    F/T sensor or a momentum observer. The law

    1. commands the task acceleration ``ẍ_cmd = ẍ_d + M_d⁻¹ (F_ext − D_d ė − K_d e)``;
    2. resolves it to joints, ``q̈_r = J̄ (ẍ_cmd − J̇ q̇) + (I − J̄ J) q̈₀`` with ``J̄ = M⁻¹ Jᵀ Λ``
       (dynamically consistent, damped near singularities) and the posture acceleration
       ``q̈₀ = Kn (q_p − q) − Dn q̇`` projected into the null space of ``J``;
    3. applies ``τ = M q̈_r + C q̇ + g − Jᵀ F_ext``.

    With ``M q̈ + C q̇ + g = τ + Jᵀ F_ext`` the last step cancels the external wrench and every
    bias, so ``q̈ = q̈_r`` and ``J q̈ + J̇ q̇ = ẍ_cmd`` (``J J̄ = I`` away from singularities):
    the tool obeys the target exactly — on translation literally; on rotation with ``ė``, ``ë``
    taken as the angular velocity and acceleration errors, which equal the derivatives of the
    ``log₃`` error to first order in the (small) angle.

    Why this form rather than the operational-space one ``τ = Jᵀ (Λ ẍ_cmd + μ + p − F_ext)``:
    both give the same task dynamics, but this one compensates the whole ``C q̇ + g`` (also its
    null-space part, which ``Jᵀ (μ + p)`` drops), so a redundant arm's self-motion does not sag
    under gravity, and the posture loop is an acceleration that shapes the self-motion
    directly. Choosing ``M_d = Λ`` would make force sensing unnecessary; with ``M_d ≠ Λ`` the
    force feedback ``Jᵀ (Λ M_d⁻¹ − I) F_ext`` is what shapes the apparent inertia.

    The law regulates the pose: the *measured* wrench shapes the response, a desired
    ``ref.wrench`` is not used (the contact force is ``K_d`` times how far below a surface the
    pose reference lies).

    Task axes: with ``axes=TaskAxes.POSITION`` the target is the linear block
    ``M_d,p ë + D_d,p ė + K_d,p e = f_ext`` of the tool point (``e = p − p_d``, ``J`` the first
    three rows of the Jacobian, ``J̄`` and the posture projection those of the position task,
    ``M_d,p`` the linear block of ``M_d`` — inverted as a block); the last step still cancels
    the whole measured wrench with the full Jacobian, so an external moment neither moves the
    tool point nor disturbs the self-motion. The orientation is free and moves with the
    self-motion, which the posture loop shapes: what an arm with fewer than six joints needs.

    Args:
        model: The robot model (its tool frame is the task frame).
        gains: Target impedance and posture gains.
        axes: The task coordinates: the full pose (default) or the position only.
    """

    requires: Capability = Capability.MODEL | Capability.FT_SENSOR | Capability.TASK_REFERENCE

    def __init__(
        self, model: RobotModel, gains: ImpedanceGains, *, axes: TaskAxes = TaskAxes.FULL
    ) -> None:
        self.model = model
        self.gains = gains.for_dof(model.dof)
        self.axes = check_task_axes(axes)
        self._M_d_inv = np.asarray(np.linalg.inv(task_block(self.gains.inertia, axes)), float)
        self._D = task_block(self.gains.damping, axes)
        self._K = task_block(self.gains.stiffness, axes)
        self._kn = self.gains.posture_stiffness
        self._dn = self.gains.posture_damping
        self._posture = bool(self._kn.any() or self._dn.any())
        self._frame = TaskFrame(model, self.axes)
        self._work = workspace(model.dof)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.model.dof

    def reset(self, state: RobotState) -> None:
        """Check the state fits the model; the law has no memory to clear."""
        self.model.check_q(state.q)
        self.model.check_v(state.v)

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m] for the tool reference ``ref`` (a TaskReference: pose, twist,
        acceleration and posture); MissingTaskReference for any other reference."""
        task = task_reference(ref, _LAW)
        wrench = state.wrench
        if wrench is None:
            raise RoboctlError(
                f"{_LAW} needs the tool wrench in RobotState.wrench, got None; fit the plant "
                "with a ForceTorqueSensor or run a MomentumObserver in an EstimatorPipeline"
            )
        q, v = state.q, state.v
        frame = self._frame
        H, J_world, M, h = frame.dynamics_terms(q, v)  # one computeAllTerms
        tau = np.empty(self.model.dof)
        # τ = M q̈_r + h − Jᵀ F with q̈_r = J̄ (ẍ_cmd − J̇ q̇ − J q̈₀) + q̈₀ and J̄ = M⁻¹ Jᵀ Λ:
        # M J̄ = Jᵀ Λ, so τ = h + M q̈₀ + Jᵀ Λ (ẍ_cmd − J̇ q̇ − J q̈₀) − Jᵀ F, and neither J̄
        # nor the projector is formed (the kernel's formula).
        impedance_torque(
            tau, h, J_world, frame.support, frame.count, H, task.pose.homogeneous, task.twist,
            task.acceleration, frame.bias(), wrench, self._M_d_inv, self._D, self._K,
            self._posture, M, task.posture, q, v, self._kn, self._dn,
            frame.singular_threshold, frame.max_damping, self._work,
        )  # fmt: skip
        return TorqueCommand(tau)
