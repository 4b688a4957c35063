"""Operational-space control (Khatib): decoupled tool dynamics plus null-space tasks."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import _gain_vector, _matching_sizes, _positive_number
from roboctl.controllers.references import task_reference
from roboctl.controllers.task_space._kernels import operational_space_torque, workspace
from roboctl.controllers.task_space.null_space.null_space_task import NullSpaceTask
from roboctl.controllers.task_space.null_space.posture import PostureTask
from roboctl.controllers.task_space.task_axes import TaskAxes, check_task_axes
from roboctl.controllers.task_space.task_frame import TaskFrame
from roboctl.errors import DimensionMismatch, InvalidGains
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand

_LAW = "OperationalSpaceController"
_FIELDS = ("kp_position", "kd_position", "kp_orientation", "kd_orientation")


@dataclass(frozen=True, kw_only=True)
class OperationalSpaceGains:
    """Outer-loop gains of the tool task, in acceleration units (the law multiplies them by
    the task-space inertia ``Λ``, so they need no inertia scaling). World axes; a scalar is
    used for all three axes.

    Attributes:
        kp_position: ``Kp`` on x, y, z [1/s²], positive, shape (3,).
        kd_position: ``Kd`` on x, y, z [1/s], non-negative, shape (3,).
        kp_orientation: ``Kp`` about x, y, z [1/s²], positive, shape (3,).
        kd_orientation: ``Kd`` about x, y, z [1/s], non-negative, shape (3,).
    """

    kp_position: FloatArray
    kd_position: FloatArray
    kp_orientation: FloatArray
    kd_orientation: FloatArray

    def __post_init__(self) -> None:
        vectors = {
            name: _gain_vector(name, getattr(self, name), allow_zero=name.startswith("kd"))
            for name in _FIELDS
        }
        _matching_sizes(vectors)
        for name, vector in vectors.items():
            if vector.size not in (1, 3):
                raise InvalidGains(name, f"needs 1 or 3 entries (x, y, z), got {vector.size}")
            object.__setattr__(self, name, np.broadcast_to(vector, 3).copy())

    @property
    def kp(self) -> FloatArray:
        """``Kp`` (6,) [1/s², linear axes first]."""
        return np.concatenate([self.kp_position, self.kp_orientation])

    @property
    def kd(self) -> FloatArray:
        """``Kd`` (6,) [1/s, linear axes first]."""
        return np.concatenate([self.kd_position, self.kd_orientation])

    @classmethod
    def from_natural_frequency(
        cls,
        position_frequency: float,
        orientation_frequency: float | None = None,
        damping_ratio: float = 1.0,
    ) -> OperationalSpaceGains:
        """``Kp = ω²`` [1/s²], ``Kd = 2ζω`` [1/s]: on an exact model each translational axis
        obeys ``ë + 2ζω ė + ω² e = 0``, and so does the angle of a rotation error about a
        fixed axis.

        Args:
            position_frequency: ``ω`` [rad/s] of the translational axes, positive.
            orientation_frequency: ``ω`` [rad/s] of the rotational axes (default: the same).
            damping_ratio: ``ζ``, non-negative (1 is critical damping).
        """
        omega_p = _positive_number("position_frequency", position_frequency)
        omega_r = (
            omega_p
            if orientation_frequency is None
            else _positive_number("orientation_frequency", orientation_frequency)
        )
        zeta = _positive_number("damping_ratio", damping_ratio, allow_zero=True)
        return cls(
            kp_position=np.array([omega_p**2]),
            kd_position=np.array([2.0 * zeta * omega_p]),
            kp_orientation=np.array([omega_r**2]),
            kd_orientation=np.array([2.0 * zeta * omega_r]),
        )

    @classmethod
    def defaults(cls, model: RobotModel) -> OperationalSpaceGains:
        """Critically damped ``ω = 20`` rad/s on every task axis (``ω dt = 0.02`` at 1 kHz,
        as computed torque's defaults). The law multiplies by ``Λ``, so no scaling by
        ``model`` is needed; it is taken for the uniform ``defaults(model)`` interface."""
        return cls.from_natural_frequency(20.0)


class OperationalSpaceController:
    """Khatib's operational-space law on the tool pose, with null-space tasks.

    ``F = Λ [ẍ_d + Kd (ẋ_d − ẋ) + Kp e] + μ + p`` and ``τ = Jᵀ F + N (h + τ₀)``, where
    ``Λ, μ, p, J, J̄`` are the tool's operational-space terms (world-aligned, linear first;
    see :meth:`~roboctl.models.robot_model.DynamicsTerms.operational_space`),
    ``N = I − Jᵀ J̄ᵀ`` the dynamically consistent null-space projector, ``h = C q̇ + g`` and
    ``τ₀`` the sum of the null-space tasks' torques. Compensating ``N h`` too (the part of
    gravity and Coriolis torques the task force does not see) makes the self-motion obey
    ``M q̈ = N τ₀`` in the null space, driven by the tasks alone. The torque is evaluated as
    the equivalent ``τ = h + τ₀ + Jᵀ Λ (ẍ* − J̇ q̇ − J M⁻¹ τ₀)``, which needs neither ``μ``,
    ``p`` nor ``N`` formed (``Jᵀ μ + Jᵀ p + N h = h − Jᵀ Λ J̇ q̇``).

    Pose error, world axes at the tool origin: ``e = [p_d − p; log₃(R_d Rᵀ)]`` and velocity
    error ``ė = [v_d − v; ω_d − ω]`` with ``[v; ω] = J q̇``. On an exact model the tool's
    acceleration is ``ẍ* = ẍ_d + Kd ė + Kp e`` whatever the null-space tasks do, so each
    translational axis obeys ``ë + Kd ė + Kp e = 0``. For the rotation, with ``R = exp(θ k)ᵀ
    R_d`` about a fixed world axis ``k`` and ``R_d`` at rest, ``log₃(R_d Rᵀ) = θ k`` and
    ``ω = −θ̇ k``, so ``θ̈ + Kd θ̇ + Kp θ = 0`` (for isotropic gains or ``k`` a world axis);
    in general the orientation loop is the PD on SO(3) with ``ė`` approximating the
    derivative of ``log₃``.

    ``x_d, ẋ_d, ẍ_d`` are the :class:`~roboctl.types.TaskReference`'s ``pose``, ``twist`` and
    ``acceleration``; the null-space tasks read the rest of it (the posture task its
    ``posture``).

    Task axes: with ``axes=TaskAxes.POSITION`` every task quantity above is its linear block
    (``J`` the first three rows of the Jacobian, ``e = p_d − p``, ``Kp``, ``Kd`` the position
    gains), ``Λ = (J M⁻¹ Jᵀ)⁻¹`` is 3×3 and ``N`` projects onto the null space of the
    position task: each axis of the position error still obeys ``ë + Kd ė + Kp e = 0`` on an
    exact model, the orientation is free (no torque comes from an orientation error) and
    moves with the self-motion, which the null-space tasks shape. An arm with fewer than six
    joints needs this: its 6-D ``J M⁻¹ Jᵀ`` is singular everywhere.

    Near a singularity ``Λ = (J M⁻¹ Jᵀ)⁻¹`` is damped as in ``operational_space()``
    (Chiaverini's variable damping, :func:`~roboctl.models.robot_model.damped_inverse`, on the
    smallest eigenvalue ``σ`` of ``Λ⁻¹``), so the torque stays bounded; the
    task then loses exactness along the singular direction only. The ``Λ`` solve uses a
    Cholesky factor away from singularities (one eigendecomposition only near them), which
    keeps the tick cheap: one ``computeAllTerms``
    (:class:`~roboctl.controllers.task_space.task_frame.TaskFrame`), then one compiled kernel
    for the rest (``M``'s and ``Λ⁻¹``'s Cholesky factors, the torque). A leading
    :class:`PostureTask` is evaluated inside the kernel; other tasks' torques are summed in
    Python and passed in.

    Args:
        model: The model whose dynamics are used (on the law's own Pinocchio workspace).
        gains: Task-space outer-loop gains [1/s², 1/s].
        null_space_tasks: Secondary tasks whose torques are summed into ``τ₀``; ``None``
            (default) is one :class:`PostureTask` with its default gains, which a redundant
            arm needs to keep its self-motion damped; ``()`` for none.
        frame: Task frame (default: the model's tool frame).
        singular_threshold: Eigenvalue of ``Λ⁻¹`` [1/kg] below which ``Λ`` is damped.
        max_damping: Damping ``λ²`` [1/kg²] at an exact singularity.
        axes: The task coordinates: the full pose (default) or the position only.
    """

    requires: Capability = Capability.MODEL | Capability.TASK_REFERENCE

    def __init__(
        self,
        model: RobotModel,
        gains: OperationalSpaceGains,
        *,
        null_space_tasks: Sequence[NullSpaceTask] | None = None,
        frame: str | None = None,
        singular_threshold: float = 1e-2,
        max_damping: float = 1e-2,
        axes: TaskAxes = TaskAxes.FULL,
    ) -> None:
        if not isinstance(gains, OperationalSpaceGains):
            raise TypeError(
                f"gains must be OperationalSpaceGains, got {type(gains).__name__}; "
                "use OperationalSpaceGains.defaults(model)"
            )
        self.model = model
        self.gains = gains
        self.frame = model.tool_frame if frame is None else frame
        model.frame_id(self.frame)  # UnknownName now, not on the first tick
        tasks = (PostureTask(model),) if null_space_tasks is None else tuple(null_space_tasks)
        for task in tasks:
            if not isinstance(task, NullSpaceTask):
                raise TypeError(
                    f"null-space task {task!r} has no torque(terms, state, ref) method and "
                    "dof property; see roboctl.controllers.task_space.null_space"
                )
            if task.dof != model.dof:
                raise DimensionMismatch("null-space task", (model.dof,), (task.dof,))
        self.null_space_tasks: tuple[NullSpaceTask, ...] = tasks
        self.singular_threshold = _positive_number("singular_threshold", singular_threshold)
        self.max_damping = _positive_number("max_damping", max_damping)
        self.axes = check_task_axes(axes)
        rows = axes.rows
        self._orientation = axes.has_orientation
        self._kp = gains.kp[rows].copy()
        self._kd = gains.kd[rows].copy()
        self._frame = TaskFrame(
            model,
            self.axes,
            frame=self.frame,
            singular_threshold=self.singular_threshold,
            max_damping=self.max_damping,
        )
        # A leading PostureTask is folded into the kernel (its gains); the other tasks' torques
        # are summed here and handed over.
        posture = tasks[0] if tasks and type(tasks[0]) is PostureTask else None
        self._posture_kp = posture.gains.kp if posture is not None else np.zeros(model.dof)
        self._posture_kd = posture.gains.kd if posture is not None else np.zeros(model.dof)
        self._extra_tasks = tasks[1:] if posture is not None else tasks
        self._no_torque = np.zeros(model.dof)
        self._has_tasks = bool(tasks)
        self._work = workspace(model.dof)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.model.dof

    def reset(self, state: RobotState) -> None:
        """Check the state fits the model; the law and its tasks have no memory to clear."""
        self.model.check_q(state.q)
        self.model.check_v(state.v)

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m] for the tool reference ``ref`` (a TaskReference);
        MissingTaskReference for any other reference."""
        task = task_reference(ref, _LAW)
        q, v = state.q, state.v
        frame = self._frame
        H, J_world, M, h = frame.dynamics_terms(q, v)  # one computeAllTerms
        tau0_extra = self._no_torque
        extra = self._extra_tasks
        if extra:
            # The tasks get the model's terms at this state, computed only if one reads them.
            terms = self.model.deferred_at(q, v)
            tau0_extra = extra[0].torque(terms, state, task)
            for other in extra[1:]:
                tau0_extra += other.torque(terms, state, task)
        tau = np.empty(self.model.dof)
        operational_space_torque(
            tau, h, J_world, frame.support, frame.count, H, task.pose.homogeneous, task.twist,
            task.acceleration, frame.bias(), self._kp, self._kd, self._orientation,
            self._has_tasks, M, tau0_extra, task.posture, q, v,
            self._posture_kp, self._posture_kd, self.singular_threshold, self.max_damping,
            self._work,
        )  # fmt: skip
        return TorqueCommand(tau)
