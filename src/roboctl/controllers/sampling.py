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

import numpy as np

from roboctl._validation import ArrayLike, positive_period
from roboctl.controllers.gains import MODE_SPEED_UP_MAX, gain_inertia
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray

#: Most ``ω·dt`` [-] of the fastest mode a default spring drives (critical damping, torque
#: held over ``dt``: stable below 1).
FREQUENCY_MAX = 0.5
#: Most ``dt·λ(M⁻¹D)`` [-] of the fastest mode a default damper drives (stable below 2,
#: without overshoot below 1).
DAMPING_RATE_MAX = 0.5


def joint_stiffness_max(
    model: RobotModel, control_period: float, q: ArrayLike | None = None
) -> FloatArray:
    """Per-joint stiffness [N·m/rad] whose fastest mode at ``q`` (default: home) rings at
    :data:`FREQUENCY_MAX` ``/ dt``: ``gain_inertia · (FREQUENCY_MAX / (√16 · dt))²``, with the
    arm's coupled modes at most 16 times faster than a joint alone (in ``λ``, 4 in ``ω``)."""
    dt = positive_period(control_period)
    frequency = FREQUENCY_MAX / (np.sqrt(MODE_SPEED_UP_MAX) * dt)
    stiffness: FloatArray = gain_inertia(model, q) * frequency**2
    return stiffness


def joint_damping_max(
    model: RobotModel, control_period: float, q: ArrayLike | None = None
) -> FloatArray:
    """Per-joint damping [N·m·s/rad] whose fastest mode at ``q`` (default: home) has
    ``dt·λ(M⁻¹D) =`` :data:`DAMPING_RATE_MAX`: ``gain_inertia · DAMPING_RATE_MAX / (16 dt)``."""
    dt = positive_period(control_period)
    damping: FloatArray = gain_inertia(model, q) * (DAMPING_RATE_MAX / (MODE_SPEED_UP_MAX * dt))
    return damping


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


def task_stiffness_max(
    model: RobotModel, control_period: float, q: ArrayLike | None = None
) -> tuple[float, float]:
    """Translational [N/m] and rotational [N·m/rad] tool stiffness whose block alone rings
    at :data:`FREQUENCY_MAX` ``/ dt`` at ``q`` (default: home); the whole task then at most
    √2 times faster (see :func:`task_inverse_inertias`), ``ω·dt ≤ 0.71``, inside the limit
    of 1."""
    dt = positive_period(control_period)
    linear, angular = task_inverse_inertias(model, q)
    budget = (FREQUENCY_MAX / dt) ** 2
    return _cap(budget, linear), _cap(budget, angular)


def task_damping_max(
    model: RobotModel, control_period: float, q: ArrayLike | None = None
) -> tuple[float, float]:
    """Translational [N·s/m] and rotational [N·m·s/rad] tool damping whose block alone has
    ``dt·λ =`` :data:`DAMPING_RATE_MAX` at ``q`` (default: home); the whole task then at most
    twice that (see :func:`task_inverse_inertias`), ``dt·λ ≤ 1``: no overshoot, half the
    limit of 2."""
    dt = positive_period(control_period)
    linear, angular = task_inverse_inertias(model, q)
    budget = DAMPING_RATE_MAX / dt
    return _cap(budget, linear), _cap(budget, angular)


def _cap(budget: float, inverse_inertia: float) -> float:
    """``budget / inverse_inertia``; unbounded where the block cannot move at all."""
    return budget / inverse_inertia if inverse_inertia > 0 else float("inf")
