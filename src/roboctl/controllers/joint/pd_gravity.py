"""PD control with gravity compensation."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import PDGains
from roboctl.models.robot_model import RobotModel
from roboctl.types import Reference, RobotState, TorqueCommand


class PDGravityController:
    """``τ = Kp (q_ref − q) + Kd (q̇_ref − q̇) + g(q)``.

    For a constant setpoint and an exact gravity model, ``V = ½ eᵀ Kp e + ½ q̇ᵀ M q̇`` has
    ``V̇ = −q̇ᵀ Kd q̇ ≤ 0``, so the arm settles at the setpoint with zero steady-state error
    (Takegaki & Arimoto, 1981). Tracking a moving reference leaves an error that grows with
    speed, since the law has no feedforward of ``M q̈_ref + C q̇_ref``.

    Args:
        model: The model whose gravity is compensated.
        gains: Joint stiffness and damping.
    """

    requires: ClassVar[Capability] = Capability.MODEL

    def __init__(self, model: RobotModel, gains: PDGains) -> None:
        self.model = model
        self.gains = gains.for_dof(model.dof)
        self._kp = self.gains.kp
        self._kd = self.gains.kd

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.model.dof

    def reset(self, state: RobotState) -> None:
        """Check the state fits the model; the law has no memory to clear."""
        self.model.check_q(state.q)
        self.model.check_v(state.v)

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m]."""
        q = state.q
        tau = self._kp * (ref.q - q) + self._kd * (ref.v - state.v)
        tau += self.model.gravity(q)
        return TorqueCommand(tau)

    def lyapunov(self, state: RobotState, q_setpoint: np.ndarray) -> float:
        """``V = ½ eᵀ Kp e + ½ q̇ᵀ M(q) q̇`` [J] for a constant setpoint ``q_setpoint``."""
        e = q_setpoint - state.q
        M = self.model.mass_matrix(state.q)
        return float(0.5 * e @ (self._kp * e) + 0.5 * state.v @ M @ state.v)
