"""PolicyController: a trained policy run as a roboctl controller."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from roboctl.controllers.controller import Capability
from roboctl.controllers.references import joint_reference
from roboctl.learning.env_config import EnvConfig
from roboctl.learning.policy_file import load_policy
from roboctl.learning.policy_interface import PolicyInterface
from roboctl.models.builtin import load_robot
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand

Actor = Callable[[NDArray[np.float32]], FloatArray]


class PolicyController:
    """``τ = τ_base(q, q̇, ref) + ρ π(o) ⊙ τ_scale`` (residual) or ``τ = π(o) ⊙ τ_scale``.

    The observation ``o`` and the action map are the training environment's own
    (:class:`PolicyInterface`, rebuilt from the saved :class:`EnvConfig`), so the policy sees
    at every tick exactly what it saw in training; a residual policy runs on top of the same
    base controller. Run it at ``control_period`` (the period it was trained at).

    Args:
        actor: Maps an observation to a deterministic action in [-1, 1]ⁿ.
        interface: Observation and action map (holds the model and the base controller).
    """

    requires: Capability = Capability.MODEL | Capability.JOINT_REFERENCE

    def __init__(self, actor: Actor, interface: PolicyInterface) -> None:
        self.actor = actor
        self.interface = interface
        self.model = interface.model

    @classmethod
    def load(
        cls,
        path: str | Path,
        *,
        model: RobotModel | None = None,
        trust_policy_code: bool = False,
    ) -> PolicyController:
        """The controller of a saved policy, read as data (no code in the files runs).

        The actions keep the torque scale the policy was trained with, and a policy trained
        for another robot than ``model`` is refused before anything runs.

        Args:
            path: The folder ``roboctl train --out`` wrote, a weights file in it
                (``best_model.npz``), or a stable-baselines3 archive next to its
                ``policy.json`` (see :func:`~roboctl.learning.policy_file.load_policy`).
            model: The controller's model; default: the built-in robot it was trained for.
            trust_policy_code: Let stable-baselines3 unpickle an archive (runs any code it
                names); never needed for the folders ``roboctl train`` writes.

        Raises:
            PolicyFileError: Naming the file or folder, for anything missing or malformed.
            PolicyCodeRefused: For an archive holding pickled entries, unless trusted.
            PolicyMismatch: For a ``model`` other than the robot the policy was trained for.
        """
        actor, description, source = load_policy(path, trust_policy_code=trust_policy_code)
        model = model if model is not None else load_robot(description.robot)
        description.check_runs_on(model, source)
        config = dataclasses.replace(description.config, torque_scale=description.torque_scale)
        return cls(actor, PolicyInterface(config, model))

    @property
    def config(self) -> EnvConfig:
        """The environment the policy was trained in."""
        return self.interface.config

    @property
    def control_period(self) -> float:
        """The period [s] the policy was trained at; run it at this period."""
        return self.interface.config.control_period

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.interface.dof

    def reset(self, state: RobotState) -> None:
        """Check ``state`` fits the model and reset the base controller (the policy itself is
        memoryless)."""
        self.interface.reset(state)

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m]; MissingJointReference for anything but a JointReference."""
        ref = joint_reference(ref, "PolicyController")
        interface = self.interface
        u = interface.clipped_action(self.actor(interface.observe(state, ref)))
        return TorqueCommand(interface.torque(u, state, ref))
