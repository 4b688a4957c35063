"""The registered environment ids, and their vectorised form."""

from __future__ import annotations

import dataclasses

import gymnasium as gym

from roboctl.errors import UnknownName
from roboctl.learning.action_mode import ActionMode
from roboctl.learning.domain_randomization import DomainRandomization
from roboctl.learning.env_backend import EnvBackend
from roboctl.learning.env_config import EnvConfig
from roboctl.learning.task_kind import TaskKind

#: The entry point every id builds (``gymnasium.make`` imports it by name).
ENTRY_POINT = "roboctl.learning.manipulator_env:ManipulatorEnv"
#: The vector entry point of every id: ``gymnasium.make_vec(id, N)`` (whose default mode is
#: the vector entry point when one is registered) builds the batched MuJoCo environment;
#: ``vectorization_mode="sync"`` gives N single environments instead.
VECTOR_ENTRY_POINT = "roboctl.batch.vector_env:BatchedManipulatorEnv"

#: Registered ids and their default configs (pass ``config=`` to ``gymnasium.make`` to change
#: any field, e.g. ``dataclasses.replace(ENVIRONMENTS[id], robot="panda")``).
ENVIRONMENTS: dict[str, EnvConfig] = {
    "roboctl/Reach-v1": EnvConfig(task=TaskKind.REACH),
    "roboctl/Track-v1": EnvConfig(task=TaskKind.TRACK),
    # A residual corrects a law that already tracks to a few centiradians: σ_e = 20 mrad
    # keeps the reward sensitive at that scale.
    "roboctl/ResidualTrack-v1": EnvConfig(
        task=TaskKind.TRACK, action_mode=ActionMode.RESIDUAL_PD_GRAVITY, error_scale=0.02
    ),
    "roboctl/RandomizedTrack-v1": EnvConfig(
        task=TaskKind.TRACK, randomization=DomainRandomization()
    ),
}


def env_config(env_id: str, *, robot: str | None = None) -> EnvConfig:
    """The default config of a registered id, optionally for another built-in robot.

    Raises:
        UnknownName: For an id that is not registered (the known ids are listed).
    """
    try:
        config = ENVIRONMENTS[env_id]
    except KeyError:
        raise UnknownName("environment", env_id, ENVIRONMENTS) from None
    return config if robot is None else dataclasses.replace(config, robot=robot)


def register_environments() -> None:
    """Register every id of :data:`ENVIRONMENTS` with Gymnasium (idempotent)."""
    for env_id, config in ENVIRONMENTS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=ENTRY_POINT,
            vector_entry_point=VECTOR_ENTRY_POINT,
            kwargs={"config": config},
        )


def make_env(env_id: str, config: EnvConfig | None = None) -> gym.Env:
    """``gymnasium.make(env_id)`` with ``config`` replacing the id's default config.

    Raises:
        UnknownName: For an id that is not registered.
    """
    env_config(env_id)  # a one-line UnknownName before Gymnasium's longer error
    if config is None:
        return gym.make(env_id)
    return gym.make(env_id, config=config)


def make_vector_env(
    env_id: str,
    num_envs: int,
    *,
    config: EnvConfig | None = None,
    backend: EnvBackend = EnvBackend.SINGLE,
    device: str | None = None,
) -> gym.vector.VectorEnv:
    """``num_envs`` copies of ``env_id``; seed them with ``reset(seed=s)`` (copy ``i`` gets
    ``s + i``).

    Args:
        env_id: A registered id.
        num_envs: Copies, ≥ 1.
        config: Replaces the id's default config.
        backend: ``SINGLE``: single environments stepped in lock-step (``SyncVectorEnv``),
            on ``config.plant_kind``'s physics (rigid-body by default); ``CPU_BATCH``: one
            :class:`~roboctl.batch.vector_env.BatchedManipulatorEnv` (MuJoCo physics, its
            thread pool); ``GPU``: the same on MuJoCo Warp (``device``, the gpu extra).
        device: The ``GPU`` backend's Warp device: ``None`` for the default CUDA device, or
            ``"cpu"`` (Warp's CPU device, for tests); other backends take ``None`` only.

    Raises:
        UnknownName: For an id that is not registered.
        ValueError: For ``num_envs`` < 1.
        TypeError: For a backend that is not an :class:`EnvBackend` member.
        DeviceUnavailable: For the ``GPU`` backend on a CUDA device that is not present.
    """
    if num_envs < 1:
        raise ValueError(f"num_envs must be at least 1, got {num_envs}")
    default = env_config(env_id)
    if not isinstance(backend, EnvBackend):
        raise TypeError(
            f"backend must be an EnvBackend member, got {backend!r}; "
            f"choose one of {', '.join(m.name for m in EnvBackend)}"
        )
    if device is not None and backend is not EnvBackend.GPU:
        raise ValueError(f"device={device!r} is the GPU backend's option; leave it out")
    if backend is not EnvBackend.SINGLE:
        from roboctl.batch.vector_env import BatchedManipulatorEnv

        warp_device = (device or "cuda") if backend is EnvBackend.GPU else None
        config = config if config is not None else default
        return BatchedManipulatorEnv(num_envs, config, warp_device=warp_device)
    return gym.vector.SyncVectorEnv([lambda: make_env(env_id, config) for _ in range(num_envs)])
