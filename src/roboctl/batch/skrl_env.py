# skrl ships no type information.
# mypy: disable-error-code="misc"
"""SkrlVecEnv: a :class:`~roboctl.batch.torch_env.TorchBatchedEnv` as an skrl environment
(skrl's torch ``Wrapper``), so skrl's PPO trains on MuJoCo Warp with the tensors on the
device.

skrl's trainers take the observation a step returns as the next one to act on, and expect a
batch of environments to reset its ended copies itself: the torch environment does, within
the step.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import torch
from skrl.envs.wrappers.torch import Wrapper  # type: ignore[import-untyped]

from roboctl.batch.torch_env import TorchBatchedEnv


class SkrlVecEnv(Wrapper):
    """skrl's environment interface over one torch batched environment.

    ``step`` returns skrl's shapes: observations (N, obs), rewards, terminated and truncated
    (N, 1) each, on the environment's device; the info holds ``tracking_error_rad`` (N,)
    [rad]. :meth:`reset` starts the episodes once (skrl calls it once, before training).

    Args:
        env: The torch batched environment (its ``num_envs`` copies are skrl's envs).
    """

    def __init__(self, env: TorchBatchedEnv) -> None:
        super().__init__(env)
        self._env: TorchBatchedEnv = env
        self._device = env.device
        self._observations: torch.Tensor | None = None

    @property
    def observation_space(self) -> gym.Space[Any]:
        """One copy's observation space (skrl's convention for vectorised environments)."""
        return self._env.single_observation_space

    @property
    def action_space(self) -> gym.Space[Any]:
        """One copy's action space."""
        return self._env.single_action_space

    @property
    def num_envs(self) -> int:
        """Copies stepped together."""
        return self._env.num_envs

    def reset(self) -> tuple[torch.Tensor, dict[str, Any]]:
        """Every copy's first observation (N, obs); later calls return the current ones
        (the copies reset themselves when their episodes end)."""
        if self._observations is None:
            self._observations = self._env.reset()
        return self._observations, {}

    def step(
        self, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, dict[str, Any]]:
        """One control period of every copy with ``actions`` (N, n) [-]."""
        step = self._env.step(actions)
        self._observations = step.observations
        return (
            step.observations,
            step.rewards.view(-1, 1),
            step.terminated.view(-1, 1),
            step.truncated.view(-1, 1),
            {"tracking_error_rad": step.tracking_error_rad},
        )

    def state(self) -> torch.Tensor | None:
        """No separate critic state: the critic sees the observation."""
        return None

    def render(self) -> None:
        """No frames: skrl's trainer calls this (without arguments) unless it runs headless."""
        return None

    def close(self) -> None:
        """Close the torch environment."""
        self._env.close()
