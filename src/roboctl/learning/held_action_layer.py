"""HeldActionLayer: a learning environment's action as the engine's servo layer."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from roboctl.controllers.controller import Capability
from roboctl.learning.policy_interface import PolicyInterface
from roboctl.types import FloatArray, JointReference, RobotState, TorqueCommand


class HeldActionLayer:
    """The servo layer of a Gymnasium step: the action last given to :meth:`hold`, turned into
    joint torques by :meth:`PolicyInterface.torque` at every tick it is held for.

    The environment holds each action for one engine tick; a replay holds recorded actions
    tick by tick — the same torques from the same states, so the same trajectory.

    Args:
        interface: The environment's observation and action map (and base controller).
    """

    requires: Capability = Capability.MODEL | Capability.JOINT_REFERENCE

    def __init__(self, interface: PolicyInterface) -> None:
        self.interface = interface
        self.action: FloatArray = np.zeros(interface.dof)
        self.tau: FloatArray = np.zeros(interface.dof)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.interface.dof

    def hold(self, action: NDArray[np.floating[Any]]) -> None:
        """Hold ``action`` (clipped to [-1, 1]) from the next tick on."""
        self.action = self.interface.clipped_action(action)

    def reset(self, state: RobotState) -> None:
        """Check ``state`` fits the model, reset the base controller and hold a zero action."""
        self.interface.reset(state)
        self.action = np.zeros(self.interface.dof)
        self.tau = np.zeros(self.interface.dof)

    def update(self, t: float, state: RobotState, upstream: JointReference) -> TorqueCommand:
        """Joint torques [N·m] of the held action in ``state`` against the reference at
        ``t`` [s]; kept in :attr:`tau` (what the environment reports)."""
        self.tau = self.interface.torque(self.action, state, upstream)
        return TorqueCommand(self.tau)
