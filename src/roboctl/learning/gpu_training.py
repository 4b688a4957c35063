# skrl ships no type information.
# mypy: disable-error-code="misc"
"""PPO on MuJoCo Warp: skrl's PPO on a :class:`~roboctl.batch.skrl_env.SkrlVecEnv`, the actor
exported to roboctl's policy files (``train(..., backend=EnvBackend.GPU)`` calls it).

Needs the ``gpu`` extra (MuJoCo Warp, skrl) on top of ``rl`` (torch).
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import math
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch
from torch import nn

from roboctl.errors import RoboctlError
from roboctl.experiments.scenario import PlantKind
from roboctl.learning.algorithm import Algorithm
from roboctl.learning.env_config import EnvConfig
from roboctl.learning.numpy_actor import NumpyActor
from roboctl.learning.policy_file import PolicyDescription, save_policy
from roboctl.models.builtin import load_robot

logger = logging.getLogger(__name__)

#: The activation of the actor's and critic's hidden layers: stable-baselines3's PPO default,
#: so a policy trained on either backend has the same architecture.
ACTIVATION = "Tanh"
#: Samples per PPO minibatch (stable-baselines3's ``batch_size`` in ``train``'s PPO) ...
_MINIBATCH = 64
#: ... up to this many minibatches per epoch; larger rollouts (thousands of copies) make
#: larger minibatches instead, as GPU PPO setups do (Isaac Lab's use 4).
_MAX_MINIBATCHES = 32


class GpuBackendUnavailable(RoboctlError, RuntimeError):
    """The GPU backend cannot run here: no CUDA device, or its extra is missing."""


def resolve_device(device: str | None) -> str:
    """The Warp device the GPU backend simulates on: ``"cpu"`` when asked for (Warp's CPU
    device, the same code, for tests), else a CUDA device (the default one for ``None``).
    The learner runs on the same device when torch has CUDA, else on the CPU.

    Raises:
        GpuBackendUnavailable: If Warp finds no CUDA device (checked before any model is
            built), or the ``gpu`` extra is missing.
    """
    # Both imported here: a missing extra is one line now, not a traceback mid-training.
    try:
        import skrl  # type: ignore[import-untyped]  # noqa: F401
        import warp as wp
    except ImportError as e:
        raise GpuBackendUnavailable(
            f"the GPU backend needs {e.name}; install the gpu extra: pip install 'roboctl[gpu]'"
        ) from e
    if device == "cpu":
        return device
    wp.init()  # type: ignore[no-untyped-call]
    if not wp.is_cuda_available():
        raise GpuBackendUnavailable(
            f"no CUDA device: Warp sees only {', '.join(d.alias for d in wp.get_devices())}; "
            "use --backend cpu, or --device cpu (device='cpu' in Python) to run the GPU code on "
            "Warp's CPU device"
        )
    if not torch.cuda.is_available():
        logger.warning(
            "torch %s has no CUDA: PPO's networks train on the CPU, the physics on %s",
            torch.__version__, device or "cuda",
        )  # fmt: skip
    return device or "cuda"


def _mlp(sizes: tuple[int, ...], *, head_gain: float) -> nn.Sequential:
    """Linear layers of ``sizes`` (input first) with ``ACTIVATION`` between them, initialised
    as stable-baselines3's PPO (``ortho_init``): orthogonal weights of gain √2 in the hidden
    layers and ``head_gain`` in the last (0.01 for the actor: near-zero initial actions, so
    the untrained arm stays near its reference; 1 for the critic), zero biases."""
    layers: list[nn.Module] = []
    pairs = list(itertools.pairwise(sizes))
    for i, (inputs, outputs) in enumerate(pairs):
        if i:
            layers.append(getattr(nn, ACTIVATION)())
        linear = nn.Linear(inputs, outputs)
        nn.init.orthogonal_(linear.weight, gain=head_gain if i == len(pairs) - 1 else 2**0.5)
        nn.init.zeros_(linear.bias)
        layers.append(linear)
    return nn.Sequential(*layers)


def ppo_models(
    observation_space: gym.Space[Any],
    action_space: gym.Space[Any],
    device: torch.device,
    hidden_layers: tuple[int, ...],
) -> dict[str, Any]:
    """skrl's PPO models: a Gaussian actor (state-independent log std, initially 0) and a
    deterministic critic, separate MLPs, initialised as stable-baselines3's PPO does."""
    from skrl.models.torch import (  # type: ignore[import-untyped]
        DeterministicMixin,
        GaussianMixin,
        Model,
    )

    n_obs = int(observation_space.shape[0])  # type: ignore[index]
    n_act = int(action_space.shape[0])  # type: ignore[index]

    class Actor(GaussianMixin, Model):
        def __init__(self) -> None:
            Model.__init__(
                self,
                observation_space=observation_space,
                action_space=action_space,
                device=device,
            )
            # Unclipped samples, as stable-baselines3 stores them; the environment clips.
            GaussianMixin.__init__(self, clip_actions=False, clip_log_std=True)
            self.net = _mlp((n_obs, *hidden_layers, n_act), head_gain=0.01)
            self.log_std = nn.Parameter(torch.zeros(n_act))

        def compute(self, inputs: dict[str, Any], role: str = "") -> Any:
            return self.net(inputs["observations"]), {"log_std": self.log_std}

    class Critic(DeterministicMixin, Model):
        def __init__(self) -> None:
            Model.__init__(
                self,
                observation_space=observation_space,
                action_space=action_space,
                device=device,
            )
            DeterministicMixin.__init__(self, clip_actions=False)
            self.net = _mlp((n_obs, *hidden_layers, 1), head_gain=1.0)

        def compute(self, inputs: dict[str, Any], role: str = "") -> Any:
            return self.net(inputs["observations"]), {}

    return {"policy": Actor(), "value": Critic()}


def actor_of(policy: nn.Module) -> NumpyActor:
    """The deterministic (mean) action map of the skrl actor ``policy`` as a
    :class:`NumpyActor` (clipped output, PPO's)."""
    linears = [m for m in policy.get_submodule("net").children() if isinstance(m, nn.Linear)]
    return NumpyActor(
        [m.weight.detach().cpu().double().numpy() for m in linears],
        [m.bias.detach().cpu().double().numpy() for m in linears],
        [ACTIVATION] * (len(linears) - 1),
        squash=False,
    )


def train_ppo_on_warp(
    env_id: str,
    steps: int,
    out_dir: Path,
    seed: int,
    *,
    config: EnvConfig,
    n_envs: int,
    device: str | None,
    hidden_layers: tuple[int, ...],
    learning_rate: float,
    progress_bar: bool,
) -> tuple[Path, PolicyDescription, int, float]:
    """Train skrl's PPO for at least ``steps`` environment steps on ``n_envs`` MuJoCo Warp
    copies of ``config`` and save the actor (``policy.json``, ``policy.npz``) in ``out_dir``.

    The hyperparameters are ``train``'s stable-baselines3 PPO ones: rollouts of at most 1024
    steps of all copies together (at least 16 per copy), minibatches of 64 (at most 32 per
    epoch: thousands of copies make larger minibatches), 10 epochs,
    γ = 0.98, λ = 0.95, clip 0.2, value-loss weight 0.5, gradient norm 0.5, no entropy bonus.
    Truncated episodes are not bootstrapped (skrl's trainer hands the next episode's first
    observation, not the last one). Residual policies start as their base law (zeroed
    action head).

    Returns:
        The weights' path, the policy's description, the environment steps trained (a
        multiple of ``n_envs``) and the training's wall time [s].

    Raises:
        GpuBackendUnavailable: Without CUDA (unless ``device="cpu"``) or the gpu extra.
    """
    warp_device = resolve_device(device)
    from skrl.agents.torch.ppo import PPO, PPO_CFG  # type: ignore[import-untyped]
    from skrl.memories.torch import RandomMemory  # type: ignore[import-untyped]
    from skrl.trainers.torch import SequentialTrainer  # type: ignore[import-untyped]

    from roboctl.batch.skrl_env import SkrlVecEnv
    from roboctl.batch.torch_env import TorchBatchedEnv

    config = dataclasses.replace(config, plant_kind=PlantKind.MUJOCO)
    vector_steps = math.ceil(steps / n_envs)
    rollouts = max(min(1024, steps) // n_envs, 16)
    torch.manual_seed(seed)
    env = SkrlVecEnv(TorchBatchedEnv(n_envs, config, device=warp_device, seed=seed))
    try:
        models = ppo_models(env.observation_space, env.action_space, env.device, hidden_layers)
        if config.action_mode.is_residual:
            head = models["policy"].net[-1]
            with torch.no_grad():
                head.weight.zero_()
                head.bias.zero_()
        cfg = PPO_CFG(
            rollouts=rollouts,
            learning_epochs=10,
            mini_batches=min(max(rollouts * n_envs // _MINIBATCH, 1), _MAX_MINIBATCHES),
            discount_factor=0.98,
            gae_lambda=0.95,
            learning_rate=learning_rate,
            grad_norm_clip=0.5,
            ratio_clip=0.2,
            value_clip=0.0,
            entropy_loss_scale=0.0,
            value_loss_scale=0.5,
            time_limit_bootstrap=False,
        )
        cfg.experiment.write_interval = 0  # no TensorBoard files
        cfg.experiment.checkpoint_interval = 0  # the policy files are the output
        memory = RandomMemory(memory_size=rollouts, num_envs=n_envs, device=env.device)
        agent = PPO(
            models=models,
            memory=memory,
            observation_space=env.observation_space,
            action_space=env.action_space,
            device=env.device,
            cfg=cfg,
        )
        trainer = SequentialTrainer(
            env=env,
            agents=agent,
            cfg={
                "timesteps": vector_steps,
                "headless": True,
                "disable_progressbar": not progress_bar,
                "close_environment_at_exit": False,
            },
        )
        start = time.perf_counter()
        trainer.train()
        wall_time = time.perf_counter() - start
    finally:
        env.close()
    actor = actor_of(models["policy"])
    trained = vector_steps * n_envs
    description = PolicyDescription.of(
        actor,
        config,
        load_robot(config.robot),
        algorithm=Algorithm.PPO,
        env_id=env_id,
        seed=seed,
        steps=trained,
    )
    out_dir.mkdir(parents=True, exist_ok=True)
    policy_path = save_policy(out_dir, actor, description)
    logger.info(
        "trained skrl PPO on %s (%d copies, %s) for %d steps in %.1f s",
        env_id, n_envs, warp_device, trained, wall_time,
    )  # fmt: skip
    return policy_path, description, trained, wall_time
