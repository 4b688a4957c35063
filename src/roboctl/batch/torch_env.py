"""TorchBatchedEnv: the roboctl learning environments on MuJoCo Warp, with torch tensors on
the Warp device in and out: the environment GPU reinforcement-learning libraries step.

It is :class:`~roboctl.batch.vector_env.BatchedManipulatorEnv` on a
:class:`~roboctl.batch.warp_plant.BatchedWarpPlant` (the same task, observation, action map,
reward, termination and seeding code as the CPU batch: no second copy), with the ended copies
reset within the step (Isaac Lab's and skrl's convention). Needs the ``gpu`` and ``rl``
extras (MuJoCo Warp, torch).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
import torch
import warp as wp

from roboctl.batch.vector_env import BatchedManipulatorEnv
from roboctl.batch.warp_plant import BatchedWarpPlant, DeviceUnavailable
from roboctl.learning.env_config import EnvConfig


class TorchStep(NamedTuple):
    """One step of every copy as torch tensors on the environment's device.

    Attributes:
        observations: (N, obs) float32 [-]; an ended copy's is its next episode's first.
        rewards: (N,) float32 [-].
        terminated: (N,) bool: the episode failed (diverged, off the reference, limits).
        truncated: (N,) bool: the episode reached its duration without failing.
        final_observations: (N, obs) float32 [-]: the observation after the step, before any
            reset (what a time-limit bootstrap evaluates).
        tracking_error_rad: (N,) float32 [rad]: RMS joint tracking error after the step.
    """

    observations: torch.Tensor
    rewards: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    final_observations: torch.Tensor
    tracking_error_rad: torch.Tensor


class TorchBatchedEnv:
    """``num_envs`` copies of a roboctl environment on MuJoCo Warp, stepped with torch
    tensors.

    The physics state lives on the Warp device; the task layer (references, observation,
    reward, resets) is the CPU batch's NumPy code, so each step moves the torques (N, n) to
    the device, the readings back, and the observations (N, obs) and rewards (N,) to the
    torch device once each (float32, tens of bytes per copy). The copies are seeded at the first
    :meth:`reset` with ``seed + i``, as ``make_vec_env`` seeds single environments.

    Args:
        num_envs: Copies ``N`` ≥ 1.
        config: The environment (``plant_kind`` is not read: the physics is MuJoCo Warp).
        device: Warp device of the physics: ``"cuda"`` (default), ``"cuda:1"``, or ``"cpu"``
            (Warp's CPU device: the same code, slow, for tests).
        torch_device: Where the tensors live; default: the torch device of the Warp device
            when torch can use it, else the CPU (a CPU build of torch, as the ``rl`` extra
            pins, still trains on GPU physics: the task layer is on the host either way).
        seed: Seed of copy 0.

    Raises:
        DeviceUnavailable: If a CUDA device is asked for and Warp has none, or
            ``torch_device`` is a CUDA device this torch cannot use.
    """

    def __init__(
        self,
        num_envs: int,
        config: EnvConfig | None = None,
        *,
        device: str | None = None,
        torch_device: str | torch.device | None = None,
        seed: int = 0,
    ) -> None:
        if torch_device is not None:
            torch_device = torch.device(torch_device)
            if torch_device.type == "cuda" and not torch.cuda.is_available():
                raise DeviceUnavailable(
                    f"torch {torch.__version__} has no CUDA for tensors on {torch_device}; "
                    "install a CUDA build of torch, or leave torch_device out"
                )
        self.env = env = BatchedManipulatorEnv(num_envs, config, warp_device=device or "cuda")
        plant = env.plant
        assert isinstance(plant, BatchedWarpPlant)  # warp_device given: always one
        self.plant = plant
        if torch_device is None:
            torch_device = torch.device(wp.device_to_torch(plant.device))
            if torch_device.type == "cuda" and not torch.cuda.is_available():
                torch_device = torch.device("cpu")
        self.device: torch.device = torch_device
        self.num_envs = num_envs
        self.config = env.config
        self.single_observation_space: gym.Space[Any] = env.single_observation_space
        self.single_action_space: gym.Space[Any] = env.single_action_space
        self._seed = seed
        self._started = False

    def reset(self) -> torch.Tensor:
        """Start every copy's episode (seeded on the first call); the observations (N, obs)."""
        observations, _ = self.env.reset(seed=None if self._started else self._seed)
        self._started = True
        return self._tensor(observations)

    def step(self, actions: torch.Tensor) -> TorchStep:
        """Apply ``actions`` (N, n) [-] (any device; clipped to [-1, 1]) for one control period;
        copies whose episode ends are reset within the step.

        Raises:
            RuntimeError: Before the first :meth:`reset`.
        """
        if not self._started:
            raise RuntimeError("call reset() before step()")
        step = self.env.step_and_reset(actions.detach().to("cpu", torch.float32).numpy())
        return TorchStep(
            observations=self._tensor(step.observations),
            rewards=self._tensor(step.rewards.astype(np.float32)),
            terminated=self._tensor(step.terminated),
            truncated=self._tensor(step.truncated),
            final_observations=self._tensor(step.final_observations),
            tracking_error_rad=self._tensor(step.infos["tracking_error_rad"].astype(np.float32)),
        )

    def close(self) -> None:
        """Release the plant."""
        self.env.close()

    def _tensor(self, array: np.ndarray[Any, Any]) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(array)).to(self.device)

    def __repr__(self) -> str:
        return f"TorchBatchedEnv(num_envs={self.num_envs}, device={str(self.device)!r})"
