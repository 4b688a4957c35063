"""Posture: a joint-space PD pulling the self-motion toward the reference posture."""

from __future__ import annotations

from roboctl.controllers.gains import PDGains
from roboctl.models.robot_model import DynamicsTerms, RobotModel
from roboctl.types import FloatArray, RobotState, TaskReference


class PostureTask:
    """``τ₀ = Kp (q_posture − q) − Kd q̇`` with ``q_posture = ref.posture``.

    Projected into the null space it moves the arm along its self-motion toward the posture
    (exactly onto it when the posture is consistent with the tool pose) and damps the
    self-motion, which a redundant arm needs: without any null-space term the self-motion
    of a 7-joint arm under a 6-D task is undamped.

    Args:
        model: The robot model.
        gains: Joint stiffness [N·m/rad] and damping [N·m·s/rad]; default
            ``PDGains.critically_damped(model, natural_frequency=10)`` (see :meth:`defaults`).
    """

    def __init__(self, model: RobotModel, gains: PDGains | None = None) -> None:
        self.gains = (gains if gains is not None else self.default_gains(model)).for_dof(model.dof)
        self._kp = self.gains.kp
        self._kd = self.gains.kd
        self._dof = model.dof

    @staticmethod
    def default_gains(model: RobotModel) -> PDGains:
        """``ω = 10`` rad/s per joint, critically damped on ``diag M`` at home: half the
        task's default bandwidth, so the posture never competes with the tool for torque."""
        return PDGains.critically_damped(model, natural_frequency=10.0)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self._dof

    def torque(self, terms: DynamicsTerms, state: RobotState, ref: TaskReference) -> FloatArray:
        """``Kp (ref.posture − q) − Kd q̇`` [N·m]."""
        tau = self._kp * (ref.posture - state.q)
        tau -= self._kd * state.v
        return tau
