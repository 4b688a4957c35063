"""``roboctl train``: a PPO or SAC policy on a roboctl environment."""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.markup import escape


def train(args: argparse.Namespace, console: Console) -> None:
    """``roboctl train``: train a policy and save it where ``--out`` says."""
    from roboctl import learning  # needs the rl extra; says so when it is missing

    config = None if args.robot is None else learning.env_config(args.env, robot=args.robot)
    if args.steps <= 0:
        raise ValueError(f"--steps must be a positive number of steps, got {args.steps}")
    if args.envs < 1:
        raise ValueError(f"--envs must be a positive number of copies, got {args.envs}")
    result = learning.train(
        learning.Algorithm(args.algo), args.env, args.steps, args.out, args.seed,
        config=config, progress_bar=True, n_envs=args.envs,
        backend=learning.EnvBackend(args.backend), device=args.device,
    )  # fmt: skip
    console.print(f"policy: {escape(str(result.policy_path))} ({result.wall_time_s:.1f} s)")
