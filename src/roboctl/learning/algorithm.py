"""The reinforcement-learning algorithms :func:`roboctl.learning.train` offers."""

from __future__ import annotations

import enum


class Algorithm(enum.Enum):
    """A stable-baselines3 algorithm, by its command-line name."""

    PPO = "ppo"
    """Proximal policy optimisation (on-policy; cheap updates, needs many samples)."""
    SAC = "sac"
    """Soft actor-critic (off-policy; sample-efficient, one gradient step per sample)."""
