"""Hybrid force/position control (Raibert & Craig, 1981) with a guarded approach."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import _positive_number, gain_inertia
from roboctl.controllers.references import task_reference
from roboctl.controllers.sampling import joint_caps, task_caps
from roboctl.controllers.task_space._kernels import (
    HYBRID_GAINS,
    HYBRID_INTEGRAL,
    HYBRID_SEEDED,
    hybrid_torque,
    workspace,
)
from roboctl.controllers.task_space.missing_contact_target import MissingContactTarget
from roboctl.controllers.task_space.task_axes import TaskAxes, check_task_axes
from roboctl.controllers.task_space.task_frame import TaskFrame
from roboctl.errors import InvalidGains, NonFiniteValue, RoboctlError
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand

_LAW = "HybridForcePositionController"
#: λ² [m²] of the posture projection's ``(J Jᵀ + λ² I)⁻¹``: keeps it bounded at singularities.
_REGULARISER = 1e-4


@dataclass(frozen=True, kw_only=True)
class HybridGains:
    """Gains of :class:`HybridForcePositionController`.

    Attributes:
        translational_stiffness: ``Kp`` in the position-controlled directions [N/m].
        translational_damping: ``Kd`` in the position-controlled directions [N·s/m].
        rotational_stiffness: Orientation stiffness [N·m/rad].
        rotational_damping: Orientation damping [N·m·s/rad].
        force_damping: Active damping ``D_f`` along the force direction [N·s/m]; it also sets
            the approach speed, ``(approach_force + f_d) / D_f``.
        force_proportional: Proportional gain of the force loop [-] (N of command per N of
            force error).
        force_integral: Integral gain of the force loop [1/s].
        approach_force: How far [N] the force loop's output may exceed the target force:
            ``f_a + f_d`` is the anti-windup bound, and what drives the tool toward the
            surface in free space.
        force_filter_time: Time constant of the first-order low-pass on the measured contact
            force [s]; it spreads the force step of contact loss over a few ticks and cuts
            sensor noise.
        null_space_stiffness: Posture stiffness in the arm's null space [N·m/rad].
        null_space_damping: Posture damping in the null space [N·m·s/rad].
    """

    translational_stiffness: float = 4000.0
    translational_damping: float = 120.0
    rotational_stiffness: float = 150.0
    rotational_damping: float = 10.0
    force_damping: float = 1500.0
    force_proportional: float = 0.3
    force_integral: float = 20.0
    approach_force: float = 2.0
    force_filter_time: float = 5e-3
    null_space_stiffness: float = 10.0
    null_space_damping: float = 2.0

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise InvalidGains(name, f"must be a number, got {value!r}") from None
            if not (math.isfinite(number) and number >= 0):
                raise InvalidGains(name, f"must be a finite non-negative number, got {value}")
            object.__setattr__(self, name, number)
        for name in ("force_damping", "approach_force", "translational_stiffness"):
            if getattr(self, name) == 0:
                raise InvalidGains(name, "must be positive")

    @classmethod
    def defaults(
        cls,
        model: RobotModel,
        *,
        control_period: float = 1e-3,
        axes: TaskAxes = TaskAxes.FULL,
    ) -> HybridGains:
        """The gains above, tuned on the Panda at 1 kHz (tool mass ≈ 2–3 kg), each capped at
        what a loop sampled at ``control_period`` [s] can hold on ``model`` at home
        (:mod:`roboctl.controllers.sampling`): the tool's stiffnesses and dampings, the force
        direction's included, by ``task_caps``, the posture's by the lightest joint's
        ``joint_caps``. On the Panda nothing binds; on an arm whose tool turns about a light
        wrist axis (the UR5's file: 0.13 g·m²) the rotational gains drop a hundredfold, and on
        a light arm the force damping too, which makes the free-space approach faster."""
        check_task_axes(axes)
        task = task_caps(model, control_period)
        posture = joint_caps(gain_inertia(model), control_period)
        tuned = cls()
        return dataclasses.replace(
            tuned,
            translational_stiffness=min(tuned.translational_stiffness, task.stiffness_linear),
            translational_damping=min(tuned.translational_damping, task.damping_linear),
            force_damping=min(tuned.force_damping, task.damping_linear),
            rotational_stiffness=min(tuned.rotational_stiffness, task.stiffness_angular)
            if axes.has_orientation
            else tuned.rotational_stiffness,
            rotational_damping=min(tuned.rotational_damping, task.damping_angular)
            if axes.has_orientation
            else tuned.rotational_damping,
            null_space_stiffness=min(tuned.null_space_stiffness, float(posture.stiffness.min())),
            null_space_damping=min(tuned.null_space_damping, float(posture.damping.min())),
        )


class HybridForcePositionController:
    """Raibert–Craig hybrid control: force along a surface normal, position across it.

    The target comes from the :class:`~roboctl.types.TaskReference` each tick: its ``normal``
    ``n`` (world frame, pointing out of the surface), its desired ``wrench`` (what the surface
    should exert on the tool), whose normal component ``f_d = wrench · n`` (``ref.target_force``,
    positive = pressing) is the force target, and its pose, twist and posture. The selection
    ``S = n nᵀ`` picks the force-controlled direction; ``I − S`` and the orientation are
    position-controlled (so the wrench's tangential force and its torque are not regulated,
    and the pose reference's component along ``n`` is ignored). With ``f`` the normal contact
    force measured by the F/T sensor (the environment pushing the robot along ``n``) and
    ``e_f = f_d − f``::

        u   = sat(k_p e_f + z, ±(f_a + f_d)),   ż = k_i e_f  unless u is saturated (anti-windup)
        F   = (I − S)[Kp (x_d − x) + Kd (ẋ_d − ẋ) − f_t]  −  n (u + D_f ẋ·n)
        M   = Kr log(R_d Rᵀ) − Dr ω
        τ   = Jᵀ [F; M] + g(q) + N τ_posture

    The measured force is low-passed (time constant ``force_filter_time``) before use.
    ``f_t`` is the measured tangential contact force (friction), fed forward so that sliding
    does not drag the tool off its line. In free space ``e_f = f_d``: the force loop saturates
    at ``f_a + f_d`` and the tool approaches at ``(f_a + f_d) / D_f`` — a guarded move, with no
    mode switch, so making and losing contact never makes the torque jump. The integral
    removes the steady-state force error that the proportional term alone leaves. ``N``
    projects the posture torque into the null space of ``Jᵀ``
    (``N = I − Jᵀ (J Jᵀ + λ²I)⁻¹ J``).

    ``S`` is rebuilt only when the normal changes (a different array with different values;
    references are values, so an array is never modified in place once handed over).

    Task axes: the force direction and the position selection live in the linear block, so
    with ``axes=TaskAxes.POSITION`` the law is the same on the tool point, without the
    orientation loop ``M``: ``τ = J_pᵀ F + g(q) + N τ_posture`` with ``J_p`` the first three
    rows of the Jacobian and ``N`` built from ``J_p``. The orientation is then free (it moves
    with the self-motion, which the posture term shapes): what an arm with fewer than six
    joints needs, and enough wherever the tool's orientation does not matter to the contact.

    Args:
        model: The controller's model (gravity and kinematics).
        gains: See :class:`HybridGains`; the rotational gains are not used by a position-only
            task.
        control_period: Controller period [s] (integrates the force error).
        axes: The task coordinates: the full pose (default) or the position only.
    """

    requires: Capability = (
        Capability.MODEL
        | Capability.FT_SENSOR
        | Capability.TASK_REFERENCE
        | Capability.CONTACT_TARGET
    )

    def __init__(
        self,
        model: RobotModel,
        gains: HybridGains,
        *,
        control_period: float,
        axes: TaskAxes = TaskAxes.FULL,
    ) -> None:
        self.model = model
        self.gains = gains
        self.control_period = _positive_number("control_period", control_period)
        self.axes = check_task_axes(axes)
        self._orientation = axes.has_orientation
        self._frame = TaskFrame(model, self.axes)
        filter_gain = self.control_period / (self.control_period + gains.force_filter_time)
        # The kernel's gains, in HYBRID_GAINS order, then the period, the filter's gain and
        # the posture projection's λ² [m²].
        self._gains = np.array(
            [getattr(gains, name) for name in HYBRID_GAINS]
            + [self.control_period, filter_gain, _REGULARISER]
        )
        # The force loop's memory: filtered force (3,) [N], integral z [N], seeded flag.
        self._memory = np.zeros(5)
        self._posture = gains.null_space_stiffness > 0 or gains.null_space_damping > 0
        self._work = workspace(model.dof)
        # The contact normal last seen (the reference's array, for the identity check), its
        # values, the unit normal and the position selection I − n nᵀ built from it.
        self._normal_seen: FloatArray | None = None
        self._normal_values = np.full(3, np.nan)
        self._normal = np.zeros(3)
        self._position_selection = np.eye(3)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.model.dof

    @property
    def force_integral(self) -> float:
        """Current integral state ``z`` of the force loop [N]."""
        return float(self._memory[HYBRID_INTEGRAL])

    def reset(self, state: RobotState) -> None:
        """Clear the force integral; check the state fits the model."""
        self.model.check_q(state.q)
        self.model.check_v(state.v)
        self._memory[HYBRID_INTEGRAL] = 0.0
        self._memory[HYBRID_SEEDED] = 0.0  # the filter starts from the next measurement

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m] from the task reference ``ref`` (pose, posture and contact
        target: ``normal``, ``wrench``) and the measured wrench.

        Raises:
            MissingTaskReference: ``ref`` is not a TaskReference.
            MissingContactTarget: It has no ``normal`` or no ``wrench`` (or a zero normal).
        """
        task = task_reference(ref, _LAW)
        normal, desired, wrench = task.normal, task.wrench, state.wrench
        if normal is None or desired is None:
            missing = ("normal",) * (normal is None) + ("wrench",) * (desired is None)
            raise MissingContactTarget(_LAW, missing)
        if wrench is None:
            raise RoboctlError(
                f"{_LAW} needs the tool wrench in RobotState.wrench, got None; fit the plant "
                "with a ForceTorqueSensor or run a MomentumObserver in an EstimatorPipeline"
            )
        if normal is not self._normal_seen:
            self._set_normal(normal)
        frame, q, v = self._frame, state.q, state.v
        tau = pin.computeGeneralizedGravity(frame.pinocchio_model, frame.data, q)  # fresh
        H, J_world = frame.kinematics_terms(q)
        target_force = hybrid_torque(
            tau, J_world, frame.support, frame.count, H, task.pose.homogeneous, task.twist,
            task.posture, q, v, wrench, desired, self._normal, self._position_selection,
            self._gains, self._memory, self._orientation, self._posture, self._work,
        )  # fmt: skip
        if not target_force >= 0.0:
            raise RoboctlError(
                f"{_LAW} presses on a surface: the reference's normal force wrench · normal must "
                f"be ≥ 0 N, got {target_force:.6g} N; the wrench is what the surface exerts on "
                "the tool, so pressing on a +z table is a positive wrench[2]"
            )
        return TorqueCommand(tau)

    def _set_normal(self, normal: FloatArray) -> None:
        """Take ``normal`` as the contact normal; rebuild ``I − n nᵀ`` if its values changed."""
        self._normal_seen = normal
        if np.array_equal(normal, self._normal_values):
            return
        values = np.array(normal, dtype=float)
        if values.shape != (3,):
            raise MissingContactTarget(_LAW, ("normal",), got=f"a shape-{values.shape}")
        if not np.isfinite(values).all():
            raise NonFiniteValue("TaskReference.normal", values)
        length = float(np.linalg.norm(values))
        if length == 0.0:
            raise MissingContactTarget(_LAW, ("normal",), got="a zero")
        self._normal_values = values
        self._normal = values / length
        self._position_selection = np.eye(3) - np.outer(self._normal, self._normal)
