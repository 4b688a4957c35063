"""Where the copies of a learning environment are simulated: the choice ``train`` offers."""

from __future__ import annotations

import enum


class EnvBackend(enum.Enum):
    """How ``n_envs`` environment copies are simulated, by their command-line name."""

    SINGLE = "single"
    """One ``ManipulatorEnv`` per copy, stepped one after another (SB3's ``DummyVecEnv``);
    physics: ``EnvConfig.plant_kind`` (rigid-body model by default)."""
    CPU_BATCH = "cpu"
    """Every copy in one batched MuJoCo plant stepped by MuJoCo's thread pool
    (:class:`~roboctl.batch.vector_env.BatchedManipulatorEnv`); physics: always MuJoCo."""
    GPU = "gpu"
    """Every copy in one MuJoCo Warp batch on a CUDA device, trained by skrl's PPO with the
    tensors on the device (:mod:`roboctl.learning.gpu_training`, the ``gpu`` extra); physics:
    MuJoCo Warp (float32)."""
