"""How stiff and how damped a loop sampled every ``dt`` may be on a given arm: the caps that
default gains (and the safety layer's wall and hold) take from the arm's inertia.

A torque held over each control period (what the engine does) acts on the arm's modes. A
spring ``K`` on a mode of inertia ``m`` rings at ``ω = √(K/m)``, and a critically damped
mode sampled that way is stable up to ``ω·dt = 1``; a damper ``D`` alone is stable up to
``dt·D/m = 2`` and decays without overshoot below 1. Defaults stay at half of the gentler
bound of each: :data:`FREQUENCY_MAX` and :data:`DAMPING_RATE_MAX`.

The modes that matter are the light ones: joints that turn against each other (joint space,
handled by :func:`~roboctl.controllers.gains.gain_inertia`) and a tool that turns about a
wrist axis carrying little but a flange (task space: an arm file without the motors' rotor
inertia, the UR5's ``1/λ_max(J_r M⁻¹ J_rᵀ) = 0.13`` g·m², against the Panda's 90). Gains
tuned on the Panda, where these caps never bind, would shake such an arm apart at 1 kHz.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from roboctl._validation import ArrayLike, positive_period
from roboctl.controllers.gains import MODE_SPEED_UP_MAX
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray

#: Most ``ω·dt`` [-] of the fastest mode a default spring drives (critical damping, torque
#: held over ``dt``: stable below 1).
FREQUENCY_MAX = 0.5
#: Most ``dt·λ(M⁻¹D)`` [-] of the fastest mode a default damper drives (stable below 2,
#: without overshoot below 1).
DAMPING_RATE_MAX = 0.5


class JointCaps(NamedTuple):
    """Per-joint gains a loop sampled every ``dt`` can hold (see :func:`joint_caps`).

    Attributes:
        stiffness: Joint stiffness [N·m/rad] whose fastest mode rings at
            :data:`FREQUENCY_MAX` ``/ dt``, (n,).
        damping: Joint damping [N·m·s/rad] whose fastest mode has ``dt·λ(M⁻¹D) =``
            :data:`DAMPING_RATE_MAX`, (n,).
    """

    stiffness: FloatArray
    damping: FloatArray


def joint_caps(inertia: FloatArray, control_period: float) -> JointCaps:
    """The caps for the gain inertia ``inertia`` [kg·m²]
    (:func:`~roboctl.controllers.gains.gain_inertia`, whose coupled modes are at most 16 times
    faster than a joint alone: 4 in ``ω``):
    ``inertia · (FREQUENCY_MAX / (4 dt))²`` and ``inertia · DAMPING_RATE_MAX / (16 dt)``."""
    dt = positive_period(control_period)
    frequency = FREQUENCY_MAX / (np.sqrt(MODE_SPEED_UP_MAX) * dt)
    return JointCaps(
        stiffness=inertia * frequency**2,
        damping=inertia * (DAMPING_RATE_MAX / (MODE_SPEED_UP_MAX * dt)),
    )


def task_inverse_inertias(
    model: RobotModel, q: ArrayLike | None = None, frame: str | None = None
) -> tuple[float, float]:
    """``λ_max`` of the linear and of the angular block of ``J M⁻¹ Jᵀ`` at ``q`` (default:
    home) for ``frame`` (default: the tool): the inverse of the tool's lightest apparent mass
    [1/kg] and rotational inertia [1/(kg·m²)], world axes.

    A diagonal task gain ``G = diag(g_lin·I₃, g_ang·I₃)`` drives modes at ``λ(J M⁻¹ Jᵀ G)``,
    at most twice the larger of ``g_lin·λ_lin`` and ``g_ang·λ_ang`` (a positive semidefinite
    block matrix is at most twice its block diagonal), so a cap on each block bounds the whole.
    """
    terms = model.at(model.home if q is None else q)
    jacobian = terms.frame_jacobian_world(frame)
    inverse = jacobian @ terms.solve_mass(jacobian.T)
    linear = float(np.linalg.eigvalsh(inverse[:3, :3])[-1])
    angular = float(np.linalg.eigvalsh(inverse[3:, 3:])[-1])
    return linear, angular


class TaskCaps(NamedTuple):
    """Tool gains a loop sampled every ``dt`` can hold (see :func:`task_caps`).

    Attributes:
        stiffness_linear: Translational stiffness [N/m].
        stiffness_angular: Rotational stiffness [N·m/rad].
        damping_linear: Translational damping [N·s/m].
        damping_angular: Rotational damping [N·m·s/rad].
    """

    stiffness_linear: float
    stiffness_angular: float
    damping_linear: float
    damping_angular: float


def task_caps(model: RobotModel, control_period: float, q: ArrayLike | None = None) -> TaskCaps:
    """Tool stiffness [N/m, N·m/rad] and damping [N·s/m, N·m·s/rad] whose block alone (linear,
    angular: see :func:`task_inverse_inertias`) rings at :data:`FREQUENCY_MAX` ``/ dt``, or has
    ``dt·λ =`` :data:`DAMPING_RATE_MAX`, at ``q`` (default: home). The whole task is then at
    most √2 times faster, ``ω·dt ≤ 0.71`` (inside the limit of 1), and at most twice as
    damped, ``dt·λ ≤ 1`` (no overshoot, half the limit of 2)."""
    dt = positive_period(control_period)
    linear, angular = task_inverse_inertias(model, q)
    stiffness, damping = (FREQUENCY_MAX / dt) ** 2, DAMPING_RATE_MAX / dt
    return TaskCaps(
        stiffness_linear=_cap(stiffness, linear),
        stiffness_angular=_cap(stiffness, angular),
        damping_linear=_cap(damping, linear),
        damping_angular=_cap(damping, angular),
    )


def _cap(budget: float, inverse_inertia: float) -> float:
    """``budget / inverse_inertia``; unbounded where the block cannot move at all."""
    return budget / inverse_inertia if inverse_inertia > 0 else float("inf")
