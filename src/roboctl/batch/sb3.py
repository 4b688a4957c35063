"""BatchedVecEnv: a :class:`~roboctl.batch.vector_env.BatchedManipulatorEnv` as a
stable-baselines3 ``VecEnv`` (the ``rl`` extra), so SB3's PPO and SAC train on the batch.

SB3 resets an ended copy within the same step (its observation is then the next episode's
first, the last one goes to ``info["terminal_observation"]``); Gymnasium's vector API resets
at the next step. The adapter converts by resetting the ended copies right away
(:meth:`~roboctl.batch.vector_env.BatchedManipulatorEnv.step_and_reset`), which draws from
each copy's generator in the same order as SB3's ``DummyVecEnv`` over single environments, so
both give the same transitions.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from roboctl.batch.vector_env import BatchedManipulatorEnv
from roboctl.learning.env_config import EnvConfig


class BatchedVecEnv(VecEnv):
    """stable-baselines3's ``VecEnv`` over one batched environment.

    Args:
        env: The batched environment (its ``num_envs`` copies are SB3's envs).
    """

    def __init__(self, env: BatchedManipulatorEnv) -> None:
        self.env = env
        self._actions: np.ndarray | None = None
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)

    def reset(self) -> VecEnvObs:
        """Reset every copy (with the seeds given to :meth:`seed`, once)."""
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        observations, info = self.env.reset(seed=seeds)
        self.reset_infos = _split(info, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return observations

    def step_async(self, actions: np.ndarray) -> None:
        """Hold ``actions`` (N, n) for the next :meth:`step_wait`."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """One step of every copy, ended copies reset at once (SB3's convention)."""
        if self._actions is None:
            raise RuntimeError("call step_async(actions) before step_wait()")
        step = self.env.step_and_reset(self._actions)
        self._actions = None
        terminated, truncated = step.terminated, step.truncated
        dones = terminated | truncated
        infos = _split(step.infos, self.num_envs)
        for i in range(self.num_envs):
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        if dones.any():
            reset_infos = _split(step.reset_infos, self.num_envs)
            for i in np.flatnonzero(dones).tolist():
                infos[i]["terminal_observation"] = step.final_observations[i].copy()
                self.reset_infos[i] = reset_infos[i]
        observations, rewards = step.observations, step.rewards
        return observations, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        """Close the batched environment."""
        self.env.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The batched environment's attribute, once per selected copy."""
        return [getattr(self.env, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Refused: the copies share one environment object."""
        raise AttributeError(
            f"cannot set {attr_name!r} on single copies of a batched environment; set it on "
            "BatchedVecEnv.env (all copies) instead"
        )

    def env_method(  # type: ignore[override]  # refuses every call, keywords included
        self, method_name: str, *method_args: Any, indices: Any = None
    ) -> list[Any]:
        """Refused: the copies share one environment object."""
        raise AttributeError(
            f"cannot call {method_name!r} on single copies of a batched environment; call it "
            "on BatchedVecEnv.env (all copies) instead"
        )

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """No copy is wrapped (the batch is one environment)."""
        return [False for _ in self._indices(indices)]

    def _indices(self, indices: int | Iterable[int] | None) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return list(indices)


def _split(info: dict[str, Any], count: int) -> list[dict[str, Any]]:
    """Gymnasium's vector info (arrays with ``_key`` masks) as one dict per copy."""
    infos: list[dict[str, Any]] = [{} for _ in range(count)]
    for key, value in info.items():
        if key.startswith("_"):
            continue
        mask = info.get(f"_{key}", np.ones(count, dtype=bool))
        for i in np.flatnonzero(mask).tolist():
            infos[i][key] = value[i]
    return infos


def batched_vec_env(
    config: EnvConfig, num_envs: int, *, seed: int = 0, nthread: int | None = None
) -> BatchedVecEnv:
    """``num_envs`` batched copies of ``config``'s environment as an SB3 ``VecEnv``, seeded
    like ``make_vec_env(..., seed=seed)`` (copy ``i`` gets ``seed + i`` at the first reset):
    the drop-in for ``roboctl.learning.train``'s DummyVecEnv.

    Args:
        config: The environment.
        num_envs: Copies stepped together, ≥ 1.
        seed: Seed of copy 0.
        nthread: Threads of the rollout pool (default: every core).
    """
    env = BatchedVecEnv(BatchedManipulatorEnv(num_envs, config, nthread=nthread))
    env.seed(seed)
    return env
