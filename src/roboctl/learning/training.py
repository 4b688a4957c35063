"""train(): a stable-baselines3 run on a roboctl environment, evaluated and saved (or, on the
GPU backend, an skrl PPO run on MuJoCo Warp, saved the same way)."""

from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path
from typing import Any, NamedTuple

import gymnasium as gym
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from roboctl.experiments.scenario import PlantKind
from roboctl.learning.algorithm import Algorithm
from roboctl.learning.env_backend import EnvBackend
from roboctl.learning.env_config import EnvConfig
from roboctl.learning.numpy_actor import NumpyActor
from roboctl.learning.policy_file import (
    POLICY_DESCRIPTION,
    SB3_ARCHIVE,
    PolicyDescription,
    read_sb3_weights,
    save_policy,
    save_weights,
)
from roboctl.learning.progress import RichProgressCallback
from roboctl.learning.registration import (
    env_config,
    make_env,
    register_environments,
)
from roboctl.models.builtin import load_robot

logger = logging.getLogger(__name__)

#: Seed offset of the evaluation environment: it never replays a training episode.
_EVAL_SEED_OFFSET = 10_000
#: Where stable-baselines3's periodic evaluation saves the best model it has seen.
_BEST_ARCHIVE = "best_model.zip"


class TrainingResult(NamedTuple):
    """What a training run wrote and how long it took.

    Attributes:
        out_dir: The output folder (pass it to ``PolicyController.load``).
        policy_path: The final policy's weights (``policy.npz``).
        best_policy_path: The weights of the periodic evaluation's best policy
            (``best_model.npz``), ``None`` if no evaluation ran.
        metadata_path: ``policy.json``: the policy's description (architecture,
            observation and action spaces, robot, environment config, algorithm, seed).
        steps: Environment steps trained.
        wall_time_s: Wall time of the training [s].
        last_eval_mean_reward: Mean return of the last periodic evaluation, ``None`` if none.
    """

    out_dir: Path
    policy_path: Path
    best_policy_path: Path | None
    metadata_path: Path
    steps: int
    wall_time_s: float
    last_eval_mean_reward: float | None


def train(
    algo: Algorithm,
    env_id: str,
    steps: int,
    out_dir: str | Path,
    seed: int = 0,
    *,
    config: EnvConfig | None = None,
    n_envs: int = 1,
    backend: EnvBackend = EnvBackend.SINGLE,
    eval_every: int | None = None,
    eval_episodes: int = 3,
    progress_bar: bool = False,
    hidden_layers: tuple[int, ...] = (64, 64),
    learning_rate: float = 1e-3,
    torch_threads: int = 1,
    device: str | None = None,
) -> TrainingResult:
    """Train ``algo`` on ``env_id`` for ``steps`` environment steps and save the policy.

    Writes the policy as data to ``out_dir``: ``policy.json`` (its description) and
    ``policy.npz`` (the final weights), plus ``best_model.npz`` and ``evaluations.npz`` from
    the periodic evaluation on a separately seeded environment; ``PolicyController.load``
    reads these. stable-baselines3's own archives (``policy.zip``, ``best_model.zip``) are
    kept for continuing training with it; roboctl runs them only when told to trust them.

    Residual policies start as exactly their base controller: the action head's weights and
    bias are zeroed, so the mean residual is 0 until learning moves it (residual policy
    learning, Silver et al. 2018), and an early stop never does worse than the base law.

    Args:
        algo: PPO or SAC.
        env_id: A registered id (``roboctl/Track-v1``, ...).
        steps: Training budget [environment steps, all copies together], positive.
        out_dir: Output folder (created).
        seed: Seed of the algorithm and of the environments (copy ``i`` gets ``seed + i``).
        config: Replaces the id's default config (robot, plant, randomisation, ...).
        n_envs: Environment copies stepped together.
        backend: How the copies are simulated: ``SINGLE``, one ``ManipulatorEnv`` each in
            SB3's ``DummyVecEnv``, on ``config.plant_kind``'s physics (rigid-body by
            default); ``CPU_BATCH``, all in one batched MuJoCo plant
            (:func:`~roboctl.batch.sb3.batched_vec_env`, MuJoCo's thread pool): the physics
            is then MuJoCo, the periodic evaluation runs on a batch of one, and the saved
            config says so (``plant_kind=MUJOCO``); ``GPU``, all in one MuJoCo Warp batch
            on ``device``, trained by skrl's PPO
            (:func:`~roboctl.learning.gpu_training.train_ppo_on_warp`; PPO only, no
            periodic evaluation, the budget rounded up to a multiple of ``n_envs``, the
            saved config says ``plant_kind=MUJOCO``).
        eval_every: Evaluate every this many steps; default ``steps // 5``; 0 for never.
        eval_episodes: Episodes per evaluation.
        progress_bar: Show a rich progress bar on the terminal (for the CLI).
        hidden_layers: Hidden layer widths of the actor and the critic.
        learning_rate: Adam step size.
        torch_threads: Threads torch may use while training (restored afterwards); small
            networks run fastest on one.
        device: The ``GPU`` backend's device: ``None`` for the default CUDA device,
            ``"cuda:1"``, or ``"cpu"`` to run the GPU code on Warp's CPU device (slow, for
            tests); other backends take ``None`` only.

    Raises:
        UnknownName: For an unregistered id.
        ValueError: For a non-positive budget or copy count, or options the backend lacks.
        GpuBackendUnavailable: For the ``GPU`` backend without a CUDA device (unless
            ``device="cpu"``) or without the gpu extra, before anything is built.
    """
    register_environments()
    if steps < 1 or n_envs < 1:
        raise ValueError(f"steps and n_envs must be positive, got steps={steps}, n_envs={n_envs}")
    if not isinstance(algo, Algorithm):
        raise TypeError(f"algo must be an Algorithm member (PPO or SAC), got {algo!r}")
    if not isinstance(backend, EnvBackend):
        raise TypeError(
            f"backend must be an EnvBackend member, got {backend!r}; "
            f"choose one of {', '.join(m.name for m in EnvBackend)}"
        )
    config = config if config is not None else env_config(env_id)
    if backend is EnvBackend.GPU:
        return _train_on_gpu(
            algo, env_id, steps, Path(out_dir), seed,
            config=config, n_envs=n_envs, device=device, eval_every=eval_every,
            progress_bar=progress_bar, hidden_layers=hidden_layers,
            learning_rate=learning_rate, torch_threads=torch_threads,
        )  # fmt: skip
    if device is not None:
        raise ValueError(
            f"device={device!r} (--device) is the GPU backend's option; use backend="
            "EnvBackend.GPU (--backend gpu) or leave the device out"
        )
    if backend is EnvBackend.CPU_BATCH:
        # The batch simulates MuJoCo whatever the config says: record the physics trained on.
        config = dataclasses.replace(config, plant_kind=PlantKind.MUJOCO)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    # A factory rather than the id: make_vec_env would ask an id for an rgb_array renderer.
    def factory() -> gym.Env:
        return make_env(env_id, config)

    def vec_env(count: int, first_seed: int) -> VecEnv:
        if backend is EnvBackend.CPU_BATCH:
            from roboctl.batch.sb3 import batched_vec_env

            # VecMonitor records the episode returns make_vec_env's Monitor records.
            return VecMonitor(batched_vec_env(config, count, seed=first_seed))
        return make_vec_env(factory, n_envs=count, seed=first_seed)

    env = vec_env(n_envs, seed)
    eval_every = max(steps // 5, 1) if eval_every is None else eval_every
    callbacks: list[BaseCallback] = []
    evaluation: EvalCallback | None = None
    eval_env: VecEnv | None = None
    if eval_every > 0:
        # One copy on the training backend: the evaluation sees the physics trained on.
        eval_env = vec_env(1, seed + _EVAL_SEED_OFFSET)
        evaluation = EvalCallback(
            eval_env,
            n_eval_episodes=eval_episodes,
            eval_freq=max(eval_every // n_envs, 1),
            log_path=str(out),
            best_model_save_path=str(out),
            deterministic=True,
            verbose=0,
        )
        callbacks.append(evaluation)
    if progress_bar:
        callbacks.append(RichProgressCallback(steps, f"{algo.value} on {env_id}"))

    threads = torch.get_num_threads()
    torch.set_num_threads(torch_threads)
    try:
        model = _build(algo, env, seed, hidden_layers, learning_rate, steps, n_envs)
        if config.action_mode.is_residual:
            _zero_action_head(model, algo)
        start = time.perf_counter()
        model.learn(total_timesteps=steps, callback=callbacks)
        wall_time = time.perf_counter() - start
    finally:
        torch.set_num_threads(threads)
        for vec in (env, eval_env):
            if vec is not None:
                vec.close()  # a batch's thread pool
    # The archive lets stable-baselines3 continue training; what roboctl runs is the data.
    model.save(out / SB3_ARCHIVE)
    actor = NumpyActor.from_model(model, algo)
    description = PolicyDescription.of(
        actor,
        config,
        load_robot(config.robot),
        algorithm=algo,
        env_id=env_id,
        seed=seed,
        steps=steps,
    )
    policy_path = save_policy(out, actor, description)
    # The evaluation's best model, saved by stable-baselines3 as an archive, as data too: its
    # weights alone, read tensors-only (same architecture, so policy.json describes it).
    best: Path | None = None
    if evaluation is not None and (out / _BEST_ARCHIVE).is_file():
        best = out / "best_model.npz"
        save_weights(best, read_sb3_weights(out / _BEST_ARCHIVE, algo))
    last_reward = None
    if evaluation is not None and evaluation.evaluations_results:
        last_reward = float(sum(evaluation.evaluations_results[-1]) / eval_episodes)
    logger.info("trained %s on %s for %d steps in %.1f s", algo.value, env_id, steps, wall_time)
    return TrainingResult(
        out_dir=out,
        policy_path=policy_path,
        best_policy_path=best,
        metadata_path=out / POLICY_DESCRIPTION,
        steps=steps,
        wall_time_s=wall_time,
        last_eval_mean_reward=last_reward,
    )


def _train_on_gpu(
    algo: Algorithm,
    env_id: str,
    steps: int,
    out: Path,
    seed: int,
    *,
    config: EnvConfig,
    n_envs: int,
    device: str | None,
    eval_every: int | None,
    progress_bar: bool,
    hidden_layers: tuple[int, ...],
    learning_rate: float,
    torch_threads: int,
) -> TrainingResult:
    """``train`` on the GPU backend: skrl's PPO on MuJoCo Warp, no periodic evaluation."""
    if algo is not Algorithm.PPO:
        raise ValueError(
            f"the GPU backend trains PPO only, not {algo.value}; use --algo ppo, or "
            "--backend cpu for SAC"
        )
    if eval_every:
        raise ValueError(
            f"the GPU backend runs no periodic evaluation (eval_every={eval_every}); leave it "
            "out and evaluate the saved policy with roboctl.learning.evaluate_policy"
        )
    from roboctl.learning.gpu_training import train_ppo_on_warp

    threads = torch.get_num_threads()
    torch.set_num_threads(torch_threads)
    try:
        policy_path, _, trained, wall_time = train_ppo_on_warp(
            env_id, steps, out, seed,
            config=config, n_envs=n_envs, device=device, hidden_layers=hidden_layers,
            learning_rate=learning_rate, progress_bar=progress_bar,
        )  # fmt: skip
    finally:
        torch.set_num_threads(threads)
    return TrainingResult(
        out_dir=out,
        policy_path=policy_path,
        best_policy_path=None,
        metadata_path=out / POLICY_DESCRIPTION,
        steps=trained,
        wall_time_s=wall_time,
        last_eval_mean_reward=None,
    )


def _build(
    algo: Algorithm,
    env: Any,
    seed: int,
    hidden_layers: tuple[int, ...],
    learning_rate: float,
    steps: int,
    n_envs: int,
) -> BaseAlgorithm:
    layers = list(hidden_layers)
    if algo is Algorithm.SAC:
        return SAC(
            "MlpPolicy",
            env,
            learning_rate=learning_rate,
            # Random actions first fill the buffer; a tenth of a small budget, at most 1000.
            learning_starts=min(1000, steps // 10),
            batch_size=128,
            gamma=0.98,
            policy_kwargs={"net_arch": layers},
            seed=seed,
            device="cpu",
            verbose=0,
        )
    # Rollouts of at most 1024 steps in all copies together, never longer than the budget:
    # many copies collect the same rollout faster (same updates per sample as one copy),
    # rather than fewer, larger rollouts (fewer policy updates in the same budget).
    n_steps = max(min(1024, steps) // n_envs, 16)
    return PPO(
        "MlpPolicy",
        env,
        learning_rate=learning_rate,
        n_steps=n_steps,
        batch_size=min(64, n_steps * n_envs),
        gamma=0.98,
        policy_kwargs={"net_arch": {"pi": layers, "vf": layers}},
        seed=seed,
        device="cpu",
        verbose=0,
    )


def _zero_action_head(model: BaseAlgorithm, algo: Algorithm) -> None:
    policy: Any = model.policy
    head = policy.actor.mu if algo is Algorithm.SAC else policy.action_net
    with torch.no_grad():
        head.weight.zero_()
        head.bias.zero_()
