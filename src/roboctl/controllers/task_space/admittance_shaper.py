"""AdmittanceShaper: the compliant tool reference ``x_c`` driven by the measured wrench."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

import numpy as np
import pinocchio as pin
import scipy.linalg

from roboctl.controllers.gains import _positive_number
from roboctl.controllers.task_space._kernels import admittance_motion, admittance_step
from roboctl.controllers.task_space.target_impedance import TargetImpedance, _validate_target
from roboctl.controllers.task_space.task_axes import TaskAxes, check_task_axes, task_block
from roboctl.models.robot_model import RobotModel
from roboctl.types import CartesianReference, FloatArray, TaskReference

#: A tool reference the shaper rewrites: it returns the same kind, with the compliant motion.
ToolReference = TypeVar("ToolReference", CartesianReference, TaskReference)


@dataclass(frozen=True, kw_only=True)
class AdmittanceGains:
    """The admittance ``M_d ë + D_d ė + K_d e = F_ext`` of the compliant reference.

    Attributes:
        inertia: ``M_d`` (6, 6) [kg, kg·m²], positive definite (scalar: all six axes, (6,):
            the diagonal).
        damping: ``D_d`` (6, 6) [N·s/m, N·m·s/rad], positive definite.
        stiffness: ``K_d`` (6, 6) [N/m, N·m/rad], positive semi-definite; zero on an axis
            makes it a pure damper (the tool stays where it was pushed).
    """

    inertia: FloatArray
    damping: FloatArray
    stiffness: FloatArray

    def __post_init__(self) -> None:
        _validate_target(self)

    @classmethod
    def from_target(cls, target: TargetImpedance) -> AdmittanceGains:
        """The admittance with ``target``'s inertia, damping and stiffness."""
        return cls(inertia=target.inertia, damping=target.damping, stiffness=target.stiffness)

    @classmethod
    def defaults(cls, model: RobotModel) -> AdmittanceGains:
        """5 kg and 0.1 kg·m², ``ω = 10`` rad/s, critically damped (500 N/m, 10 N·m/rad):
        slow next to a stiff inner loop (which must track ``x_c`` an order of magnitude
        faster). The model is not needed: an admittance is independent of the arm."""
        return cls.from_target(TargetImpedance.critically_damped())


class AdmittanceShaper:
    """Integrates the deviation ``e = x_c − x_d`` of a compliant reference from the desired one:
    ``M_d ë + D_d ė + K_d e = F_ext``, exactly (matrix exponential), and returns ``x_c``.

    The deviation is relative to the (possibly moving) desired reference, so in free space
    ``x_c = x_d`` and the inner loop tracks the desired motion without lag; for a constant
    ``x_d`` it is the textbook ``M_d ẍ_c + D_d ẋ_c + K_d (x_c − x_d) = F_ext``.

    Integration: with ``z = [e; ė]`` the ODE is ``ż = A z + B F`` and, for ``F`` held over one
    control period ``T``, ``z_{k+1} = A_d z_k + B_d F`` with ``[A_d B_d; 0 I] =
    expm([A B; 0 0] T)`` (zero-order hold, exact, precomputed once). The wrench passed to
    :meth:`update` is taken as the one that acted over the period that just ended — what a
    plant's F/T reading reports — so ``x_c(t_k)`` is the exact solution for a piecewise-constant
    force, with no one-tick delay.

    Coordinates: ``e = [p_c − p_d; φ]`` with ``R_c = exp₃(φ) R_d`` (world axes). Then
    ``ω_c = exp₃(φ) ω_d + J_l(φ) φ̇`` exactly (``J_l`` the left Jacobian of SO(3)) and
    ``ω̇_c = exp₃(φ) ω̇_d + J_l(φ) φ̈ + (J_l(φ) φ̇) × exp₃(φ) ω_d``, neglecting ``J̇_l φ̇``, which
    is second order in the deviation (a feedforward term; the inner loop closes on the pose).

    Task axes: with ``axes=TaskAxes.POSITION`` only the tool point is compliant: ``e = p_c −
    p_d`` obeys the linear block of the admittance (``M_d``, ``D_d``, ``K_d`` restricted to the
    linear axes, ``M_d``'s block inverted as a block) under the measured force, and the
    compliant orientation, angular velocity and acceleration are the desired ones (the
    measured moment is not used).

    Args:
        gains: The admittance.
        control_period: Time between updates [s].
        axes: The compliant task coordinates: the full pose (default) or the position only.
    """

    def __init__(
        self, gains: AdmittanceGains, control_period: float, *, axes: TaskAxes = TaskAxes.FULL
    ) -> None:
        self.gains = gains
        self.control_period = _positive_number("control_period", control_period)
        self.axes = check_task_axes(axes)
        self._rows = axes.rows
        self._orientation = axes.has_orientation
        k = self._count = axes.count
        M_inv = np.asarray(np.linalg.inv(task_block(gains.inertia, axes)), float)
        self._M_inv_K = M_inv @ task_block(gains.stiffness, axes)
        self._M_inv_D = M_inv @ task_block(gains.damping, axes)
        self._M_inv = M_inv
        augmented = np.zeros((3 * k, 3 * k))
        augmented[:k, k : 2 * k] = np.eye(k)
        augmented[k : 2 * k, :k] = -self._M_inv_K
        augmented[k : 2 * k, k : 2 * k] = -self._M_inv_D
        augmented[k : 2 * k, 2 * k :] = M_inv
        transition = scipy.linalg.expm(augmented * self.control_period)
        self._A_d = np.ascontiguousarray(transition[: 2 * k, : 2 * k])
        self._B_d = np.ascontiguousarray(transition[: 2 * k, 2 * k :])
        # The state [e; ė] and ë, updated in place by the compiled step.
        self._z = np.zeros(2 * k)
        self._e_ddot = np.zeros(k)
        self._scratch = np.zeros(2 * k)
        self._rotation = np.zeros((3, 3))  # R_c before pin.SE3 copies it
        self._started = False

    def reset(self) -> None:
        """Start again on the desired reference (zero deviation, at rest)."""
        self._z[:] = 0.0
        self._e_ddot[:] = 0.0
        self._started = False

    @property
    def deviation(self) -> FloatArray:
        """``e = x_c − x_d`` (6,) [m, rad] at the last update (rotation as ``φ``; zero on the
        axes that are not compliant)."""
        deviation = np.zeros(6)
        deviation[self._rows] = self._z[: self._count]
        return deviation

    @property
    def deviation_rate(self) -> FloatArray:
        """``ė`` (6,) [m/s, rad/s] at the last update (zero on the axes that are not
        compliant)."""
        rate = np.zeros(6)
        rate[self._rows] = self._z[self._count :]
        return rate

    def update(self, reference: ToolReference, wrench: FloatArray) -> ToolReference:
        """Advance one control period under ``wrench`` [N, N·m] (world axes at the tool, on the
        robot) and return the compliant reference at ``reference.t``: ``reference`` with its
        pose, twist and acceleration replaced (a TaskReference keeps its posture, wrench and
        normal).

        The first call after :meth:`reset` only starts the clock: it returns ``reference``
        itself (no time has passed).
        """
        if not self._started:
            self._started = True
            return reference
        z, e_ddot = self._z, self._e_ddot
        admittance_step(self._A_d, self._B_d, self._M_inv, self._M_inv_K, self._M_inv_D,
                        wrench, z, e_ddot, self._scratch)  # fmt: skip
        desired = reference.pose
        if not self._orientation:  # position only: the desired orientation and angular motion
            e, e_dot = z[:3], z[3:]
            pose = pin.SE3(desired.rotation, desired.translation + e)
            twist = np.array(reference.twist, dtype=float)
            twist[:3] += e_dot
            acceleration = np.array(reference.acceleration, dtype=float)
            acceleration[:3] += e_ddot
            return reference._replace(pose=pose, twist=twist, acceleration=acceleration)
        phi = z[3:6]
        E = pin.exp3(phi)
        J_left = pin.Jexp3(phi).T  # left Jacobian of SO(3): J_l(φ) = J_r(φ)ᵀ
        twist, acceleration = np.empty(6), np.empty(6)  # fresh: references are values
        R = self._rotation
        admittance_motion(E, J_left, desired.rotation, reference.twist, reference.acceleration,
                          z[6:], e_ddot, R, twist, acceleration)  # fmt: skip
        pose = pin.SE3(R, desired.translation + z[:3])
        return reference._replace(pose=pose, twist=twist, acceleration=acceleration)
