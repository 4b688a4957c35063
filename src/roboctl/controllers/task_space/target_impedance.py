"""TargetImpedance: the mass–spring–damper ``M_d ë + D_d ė + K_d e = F`` a tool should obey."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roboctl.controllers.gains import _positive_number
from roboctl.controllers.task_space._gains import critical_damping, task_matrix
from roboctl.types import FloatArray


@dataclass(frozen=True, kw_only=True)
class TargetImpedance:
    """A task-space mass–spring–damper, world axes at the tool origin, linear axes first.

    Shared by the impedance and admittance laws (their gain sets carry one of these fields
    each). A scalar is that value on all six axes, a (6,) vector the diagonal.

    Attributes:
        inertia: ``M_d`` (6, 6) [kg, kg·m²], symmetric positive definite.
        damping: ``D_d`` (6, 6) [N·s/m, N·m·s/rad], symmetric positive definite.
        stiffness: ``K_d`` (6, 6) [N/m, N·m/rad], symmetric positive semi-definite (a zero
            axis is pure damping: the tool drifts where it is pushed and stays there).
    """

    inertia: FloatArray
    damping: FloatArray
    stiffness: FloatArray

    def __post_init__(self) -> None:
        _validate_target(self)

    @classmethod
    def critically_damped(
        cls,
        *,
        translational_inertia: float = 5.0,
        rotational_inertia: float = 0.1,
        natural_frequency: float = 10.0,
        damping_ratio: float = 1.0,
    ) -> TargetImpedance:
        """Diagonal ``M_d``, ``K_d = ω² M_d`` and ``D_d = 2ζω M_d``: every axis obeys
        ``ë + 2ζω ė + ω² e = F / m``.

        Args:
            translational_inertia: ``M_d`` on x, y, z [kg], positive.
            rotational_inertia: ``M_d`` about x, y, z [kg·m²], positive.
            natural_frequency: ``ω`` [rad/s], positive.
            damping_ratio: ``ζ``, positive.
        """
        m_t = _positive_number("translational_inertia", translational_inertia)
        m_r = _positive_number("rotational_inertia", rotational_inertia)
        omega = _positive_number("natural_frequency", natural_frequency)
        zeta = _positive_number("damping_ratio", damping_ratio)
        inertia = np.diag([m_t] * 3 + [m_r] * 3)
        return cls(
            inertia=inertia,
            damping=2.0 * zeta * omega * inertia,
            stiffness=omega**2 * inertia,
        )

    @classmethod
    def with_stiffness(
        cls, *, inertia: object, stiffness: object, damping_ratio: float = 1.0
    ) -> TargetImpedance:
        """``M_d`` and ``K_d`` as given, ``D_d`` giving every mode the ratio ``ζ``."""
        zeta = _positive_number("damping_ratio", damping_ratio)
        M = task_matrix("inertia", inertia, positive_definite=True)
        K = task_matrix("stiffness", stiffness, positive_definite=False)
        return cls(inertia=M, damping=critical_damping(K, M, zeta), stiffness=K)


def _validate_target(gains: object) -> None:
    """Check and normalise the ``inertia``, ``damping``, ``stiffness`` fields of ``gains`` (a
    frozen dataclass; shared by the gain sets that embed a target impedance)."""
    for name, definite in (("inertia", True), ("damping", True), ("stiffness", False)):
        value = task_matrix(name, getattr(gains, name), positive_definite=definite)
        object.__setattr__(gains, name, value)
