"""PolicyController: a trained policy run as a roboctl controller."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from roboctl.controllers.controller import Capability
from roboctl.controllers.references import joint_reference
from roboctl.learning.algorithm import Algorithm
from roboctl.learning.env_config import EnvConfig
from roboctl.learning.numpy_actor import NumpyActor
from roboctl.learning.policy_interface import PolicyInterface
from roboctl.models.builtin import load_robot
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand

#: The file next to every saved policy that says how to rebuild its environment.
POLICY_METADATA = "policy.json"
#: The policy archive :func:`roboctl.learning.train` writes at the end of training.
POLICY_ARCHIVE = "policy.zip"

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
    def load(cls, path: str | Path, *, model: RobotModel | None = None) -> PolicyController:
        """The controller of a policy saved by :func:`~roboctl.learning.train`.

        Args:
            path: The training output folder, or a ``.zip`` in it (``policy.zip``, or
                ``best_model.zip`` from the periodic evaluation).
            model: The controller's model; default: the config's built-in robot.

        Raises:
            FileNotFoundError: If the archive or its ``policy.json`` is missing.
        """
        path = Path(path)
        archive = path / POLICY_ARCHIVE if path.is_dir() else path
        metadata_path = archive.parent / POLICY_METADATA
        for required in (archive, metadata_path):
            if not required.is_file():
                raise FileNotFoundError(
                    f"no {required.name} at {required.parent}; pass the folder "
                    "`roboctl train --out` wrote (it holds policy.zip and policy.json)"
                )
        metadata = json.loads(metadata_path.read_text())
        algorithm = Algorithm(metadata["algorithm"])
        config = EnvConfig.from_json(json.dumps(metadata["config"]))
        model = model if model is not None else load_robot(config.robot)
        sb3_model = _load_sb3(archive, algorithm)
        return cls(NumpyActor.from_model(sb3_model, algorithm), PolicyInterface(config, model))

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


def _load_sb3(archive: Path, algorithm: Algorithm) -> object:
    # Imported here: stable-baselines3 pulls in torch, which only loading needs.
    from stable_baselines3 import PPO, SAC

    algorithm_class = SAC if algorithm is Algorithm.SAC else PPO
    return algorithm_class.load(archive, device="cpu")
