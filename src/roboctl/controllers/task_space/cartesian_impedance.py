"""Cartesian impedance control without force sensing: a spring–damper at the tool."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from roboctl._validation import ArrayLike
from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import (
    _broadcast_fields,
    _gain_vector,
    _matching_sizes,
    _positive_number,
    gain_inertia,
)
from roboctl.controllers.references import task_reference
from roboctl.controllers.sampling import joint_caps, task_caps
from roboctl.controllers.task_space._gains import critical_damping, task_matrix
from roboctl.controllers.task_space._kernels import cartesian_impedance_torque, workspace
from roboctl.controllers.task_space.task_axes import TaskAxes, check_task_axes, task_block
from roboctl.controllers.task_space.task_frame import TaskFrame
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand

_LAW = "CartesianImpedanceController"


class CoriolisCompensation(enum.Enum):
    """Which joint-space bias the Cartesian impedance law cancels besides the spring–damper."""

    GRAVITY = "gravity"
    """``+ g(q)`` only, the default (Ott's and Franka's law): the closed loop is passive and
    ``V = ½ q̇ᵀ M q̇ + ½ eᵀ K e`` never increases at rest targets, with or without Coriolis
    cancellation, so leaving ``C q̇`` in costs nothing at slow speeds."""
    CORIOLIS = "coriolis"
    """``+ C(q, q̇) q̇ + g(q)`` (one RNEA pass): better tracking of fast tool motions, at the
    price of a velocity-squared feedforward that amplifies velocity noise."""


@dataclass(frozen=True, kw_only=True)
class CartesianImpedanceGains:
    """Tool stiffness and damping, and the null-space posture gains of redundant arms.

    Attributes:
        stiffness: ``K`` (6, 6) [N/m on the linear axes, N·m/rad on the rotational ones],
            world axes at the tool origin, linear first; symmetric positive semi-definite. A
            (6,) vector is the diagonal, a scalar the same value on all six axes.
        damping: ``D`` (6, 6) [N·s/m, N·m·s/rad], symmetric positive semi-definite.
        nullspace_stiffness: ``Kn`` per joint [N·m/rad], non-negative (scalar for all).
        nullspace_damping: ``Dn`` per joint [N·m·s/rad], non-negative. With both zero the law
            has no null-space term (what non-redundant arms use).
    """

    stiffness: FloatArray
    damping: FloatArray
    nullspace_stiffness: FloatArray
    nullspace_damping: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "stiffness", task_matrix("stiffness", self.stiffness, positive_definite=False)
        )
        object.__setattr__(
            self, "damping", task_matrix("damping", self.damping, positive_definite=False)
        )
        kn = _gain_vector("nullspace_stiffness", self.nullspace_stiffness, allow_zero=True)
        dn = _gain_vector("nullspace_damping", self.nullspace_damping, allow_zero=True)
        _matching_sizes({"nullspace_stiffness": kn, "nullspace_damping": dn})
        object.__setattr__(self, "nullspace_stiffness", kn)
        object.__setattr__(self, "nullspace_damping", dn)

    @property
    def has_nullspace_term(self) -> bool:
        """Whether the posture term is active (any non-zero null-space gain)."""
        return bool(self.nullspace_stiffness.any() or self.nullspace_damping.any())

    def for_dof(self, dof: int) -> CartesianImpedanceGains:
        """The null-space gains broadcast to ``dof`` joints; InvalidGains if they do not fit."""
        vectors = _broadcast_fields(self, ("nullspace_stiffness", "nullspace_damping"), dof)
        return CartesianImpedanceGains(stiffness=self.stiffness, damping=self.damping, **vectors)

    @classmethod
    def critically_damped(
        cls,
        model: RobotModel,
        *,
        translational_stiffness: float = 1000.0,
        rotational_stiffness: float = 50.0,
        damping_ratio: float = 1.0,
        nullspace_frequency: float = 5.0,
        q: ArrayLike | None = None,
        axes: TaskAxes = TaskAxes.FULL,
        control_period: float | None = None,
    ) -> CartesianImpedanceGains:
        """Diagonal ``K`` and the damping that gives every mode of ``Λ ë + D ė + K e = 0``
        the ratio ``ζ``, with ``Λ`` the tool's operational-space inertia at ``q`` (default:
        the model's home pose). For arms redundant for the task (more joints than task
        coordinates) the posture gains are ``Kn = ω_n² Mii``, ``Dn = 2 ω_n Mii``; zero
        otherwise.

        With a ``control_period``, each stiffness is at most what a loop sampled at that
        period can hold on this arm (:func:`~roboctl.controllers.sampling.task_caps`, and for
        the posture :func:`~roboctl.controllers.sampling.joint_caps`): a tool that turns about
        a light wrist axis gets a softer rotational spring than asked for, and the damping
        follows it.

        For a position-only task (``axes=TaskAxes.POSITION``) the linear block of ``D`` is
        matched to the 3×3 position-task inertia (the one the law then sees) and the
        rotational block, which that law does not use, is the full task's; the cross blocks
        are zero.

        Args:
            model: The robot model.
            translational_stiffness: ``K`` on x, y, z [N/m], positive.
            rotational_stiffness: ``K`` about x, y, z [N·m/rad], positive.
            damping_ratio: ``ζ``, non-negative.
            nullspace_frequency: ``ω_n`` [rad/s] of the posture spring, non-negative.
            q: Configuration [rad] whose inertia sets the damping.
            axes: The task coordinates the gains are for.
            control_period: Period [s] the law runs at; ``None`` caps nothing.
        """
        k_t = _positive_number("translational_stiffness", translational_stiffness)
        k_r = _positive_number("rotational_stiffness", rotational_stiffness)
        zeta = _positive_number("damping_ratio", damping_ratio, allow_zero=True)
        omega_n = _positive_number("nullspace_frequency", nullspace_frequency, allow_zero=True)
        axes = check_task_axes(axes)
        configuration = model.home if q is None else model.check_q(q)
        if control_period is not None:
            caps = task_caps(model, control_period, configuration)
            k_t, k_r = min(k_t, caps.stiffness_linear), min(k_r, caps.stiffness_angular)
        terms = model.at(configuration)
        stiffness = np.diag([k_t] * 3 + [k_r] * 3)
        damping = critical_damping(stiffness, terms.operational_space().Lambda, zeta)
        if not axes.has_orientation:
            rows = axes.rows
            Lambda = terms.operational_space(axes=axes).Lambda
            linear = critical_damping(stiffness[rows, rows], Lambda, zeta)
            damping[rows, :] = 0.0
            damping[:, rows] = 0.0
            damping[rows, rows] = linear
        redundant = model.dof > axes.count
        inertia = gain_inertia(model, configuration)
        posture_stiffness, posture_damping = omega_n**2 * inertia, 2.0 * omega_n * inertia
        if control_period is not None:
            posture = joint_caps(inertia, control_period)
            posture_stiffness = np.minimum(posture_stiffness, posture.stiffness)
            posture_damping = np.minimum(posture_damping, posture.damping)
        return cls(
            stiffness=stiffness,
            damping=damping,
            nullspace_stiffness=posture_stiffness if redundant else np.zeros(1),
            nullspace_damping=posture_damping if redundant else np.zeros(1),
        )

    @classmethod
    def defaults(
        cls,
        model: RobotModel,
        *,
        axes: TaskAxes = TaskAxes.FULL,
        control_period: float | None = None,
    ) -> CartesianImpedanceGains:
        """1000 N/m and 50 N·m/rad, critically damped at the home pose for the task ``axes``;
        posture spring at 5 rad/s for arms redundant for the task. On the Panda the tool then
        rings at ≈ 9–20 rad/s: soft enough to be pushed by hand, stiff enough to hold a tool
        against gravity errors. With a ``control_period`` [s], capped where the arm is too
        light for it (see :meth:`critically_damped`)."""
        gains = cls.critically_damped(model, axes=axes, control_period=control_period)
        return gains.for_dof(model.dof)


class CartesianImpedanceController:
    """``τ = Jᵀ [K (x_d − x) + D (ẋ_d − ẋ)] + g(q) [+ C q̇] + N [Kn (q_p − q) − Dn q̇]``.

    ``x_d − x`` is ``[p_d − p; log₃(R_d Rᵀ)]`` in world axes at the tool origin (``x_d`` and
    ``ẋ_d`` the :class:`~roboctl.types.TaskReference`'s ``pose`` and ``twist``), ``ẋ = J q̇``
    the tool twist (world-aligned Jacobian, linear first), ``q_p`` the posture ``ref.posture``, and
    ``N = I − Jᵀ J̄ᵀ`` with ``J̄ = M⁻¹ Jᵀ Λ`` the dynamically consistent null-space projector
    (Khatib): posture torques produce no tool acceleration. No force sensor is needed.

    At rest under an external wrench ``F`` on the tool, the equilibrium is
    ``Jᵀ (K (x_d − x) + F) + N Kn (q_p − q) = 0``; multiplying by ``J̄ᵀ`` (``J̄ᵀ Jᵀ = I``,
    ``J̄ᵀ N = 0``) gives ``x − x_d = K⁻¹ F`` exactly, rotation included (as ``log₃``): the
    tool shows the commanded stiffness whatever the posture term does. With ``K, D`` positive
    definite the closed loop is passive (Ott, *Cartesian Impedance Control of Redundant and
    Flexible-Joint Robots*, 2008). ``Λ`` is damped near singularities (Chiaverini's variable
    damping, :func:`~roboctl.models.robot_model.damped_inverse`), so ``N`` stays bounded
    there; the spring–damper term needs no inverse at all.

    The law regulates the pose only: a desired ``ref.wrench`` is not used (the contact force
    follows from the stiffness and how far below a surface the pose reference lies).

    Task axes: with ``axes=TaskAxes.POSITION`` the spring–damper acts on the tool point only
    (``J`` the first three rows of the Jacobian, ``x_d − x = p_d − p``, ``K``, ``D`` the
    linear blocks of the gains, which keep their (6, 6) shape), ``Λ`` and ``N`` are those of
    the position task, and the orientation is free: no torque comes from an orientation
    error, the posture term shapes the self-motion (with gains from
    :meth:`CartesianImpedanceGains.critically_damped` for ``axes``, which also match ``D`` to
    the position task's inertia). The equilibrium argument above holds for the position:
    ``p − p_d = K⁻¹ F`` under an external force ``F``. An arm with fewer than six joints needs
    this: its 6-D ``J M⁻¹ Jᵀ`` is singular everywhere.

    Per tick: one kinematics pass, one RNEA (gravity, or ``C q̇ + g``) and, for the posture
    term only, one CRBA (``M``), on the controller's own Pinocchio workspace
    (:class:`TaskFrame`); then one compiled kernel does the rest (pose error, Cholesky
    factors of ``M`` and ``Λ⁻¹``, the torque).

    Args:
        model: The robot model (its tool frame is the task frame).
        gains: Tool stiffness and damping, posture gains.
        coriolis: What bias the law cancels (see :class:`CoriolisCompensation`).
        singular_threshold: Eigenvalue of ``Λ⁻¹`` [1/kg] below which ``Λ`` is damped.
        max_damping: ``λ²`` [1/kg²] of that damping at an exact singularity.
        axes: The task coordinates: the full pose (default) or the position only.
    """

    requires: Capability = Capability.MODEL | Capability.TASK_REFERENCE

    def __init__(
        self,
        model: RobotModel,
        gains: CartesianImpedanceGains,
        *,
        coriolis: CoriolisCompensation = CoriolisCompensation.GRAVITY,
        singular_threshold: float = 1e-2,
        max_damping: float = 1e-2,
        axes: TaskAxes = TaskAxes.FULL,
    ) -> None:
        if not isinstance(coriolis, CoriolisCompensation):
            raise TypeError(
                f"coriolis must be a CoriolisCompensation member, got {coriolis!r}; choose "
                f"one of {', '.join(m.name for m in CoriolisCompensation)}"
            )
        self.model = model
        self.gains = gains.for_dof(model.dof)
        self.coriolis = coriolis
        self.singular_threshold = _positive_number("singular_threshold", singular_threshold)
        self.max_damping = _positive_number("max_damping", max_damping)
        self.axes = check_task_axes(axes)
        self._orientation = axes.has_orientation
        self._K = task_block(self.gains.stiffness, axes)
        self._D = task_block(self.gains.damping, axes)
        self._kn = self.gains.nullspace_stiffness
        self._dn = self.gains.nullspace_damping
        self._nullspace = self.gains.has_nullspace_term
        self._with_coriolis = coriolis is CoriolisCompensation.CORIOLIS
        self._frame = TaskFrame(
            model,
            self.axes,
            singular_threshold=self.singular_threshold,
            max_damping=self.max_damping,
        )
        # [K D] acting on [x_d − x; ẋ_d − ẋ]: the spring–damper wrench in one product.
        self._spring_damper = np.hstack([self._K, self._D])
        self._work = workspace(model.dof)
        self._no_inertia = np.zeros((model.dof, model.dof))  # M when it is not needed

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.model.dof

    def reset(self, state: RobotState) -> None:
        """Check the state fits the model; the law has no memory to clear."""
        self.model.check_q(state.q)
        self.model.check_v(state.v)

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m] for the tool reference ``ref`` (a TaskReference: pose, twist
        and posture); MissingTaskReference for any other reference."""
        task = task_reference(ref, _LAW)
        q, v = state.q, state.v
        frame = self._frame
        model, data = frame.pinocchio_model, frame.data
        # Fresh arrays from Pinocchio: τ starts as the bias the kernel adds to.
        if self._with_coriolis:
            tau = pin.nonLinearEffects(model, data, q, v)
        else:
            tau = pin.computeGeneralizedGravity(model, data, q)
        nullspace = self._nullspace
        # CRBA's M (upper triangle): the kernel factors it, cheaper than computeMinverse.
        M = pin.crba(model, data, q) if nullspace else self._no_inertia
        H, J_world = frame.kinematics_terms(q)  # last: the calls above may reuse data.J
        cartesian_impedance_torque(
            tau, J_world, frame.support, frame.count, H, task.pose.homogeneous, task.twist,
            self._spring_damper, self._orientation, nullspace, M, task.posture, q, v,
            self._kn, self._dn, self.singular_threshold, self.max_damping, self._work,
        )  # fmt: skip
        return TorqueCommand(tau)
