"""Learning benchmark: environment steps/s (single and vectorised), training wall time for a
demo budget, and the per-tick cost of PolicyController against stable-baselines3's predict.

Run: python benchmarks/bench_learning.py [--json]   (needs the rl extra)

Per-call figures are the median and the 99th percentile of individually timed calls; the
machine is shared and noisy, so quote medians.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from collections.abc import Callable

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from rich.console import Console
from rich.table import Table

from roboctl.learning import (
    Algorithm,
    PolicyController,
    make_env,
    make_vector_env,
    train,
)
from roboctl.models import load_robot
from roboctl.types import JointReference, RobotState

ENV_ID = "roboctl/Track-v1"


def per_call_us(function: Callable[[], object], calls: int = 20_000) -> tuple[float, float]:
    """Median and p99 [µs] of ``calls`` individually timed calls (after a warm-up), as in
    bench_foundation.py."""
    for _ in range(min(1000, calls)):
        function()
    clock = time.perf_counter_ns
    samples = np.empty(calls)
    for i in range(calls):
        start = clock()
        function()
        samples[i] = clock() - start
    return float(np.median(samples) / 1e3), float(np.percentile(samples, 99) / 1e3)


def steps_per_second(num_envs: int, steps: int = 2000) -> float:
    """Environment steps per second (all copies together) under random actions."""
    rng = np.random.default_rng(0)
    if num_envs == 1:
        env = make_env(ENV_ID)
        env.reset(seed=0)
        actions = rng.uniform(-0.2, 0.2, (steps, 2)).astype(np.float32)
        start = time.perf_counter()
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        return steps / (time.perf_counter() - start)
    vector = make_vector_env(ENV_ID, num_envs)
    vector.reset(seed=0)
    batches = steps // num_envs
    actions = rng.uniform(-0.2, 0.2, (batches, num_envs, 2)).astype(np.float32)
    start = time.perf_counter()
    for action in actions:
        vector.step(action)
    return batches * num_envs / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--sac-steps", type=int, default=2000, help="SAC demo budget")
    parser.add_argument("--ppo-steps", type=int, default=8000, help="PPO demo budget")
    args = parser.parse_args()

    throughput = {f"{n} env(s)": steps_per_second(n) for n in (1, 4, 8)}

    training: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as out:
        for algo, steps in ((Algorithm.SAC, args.sac_steps), (Algorithm.PPO, args.ppo_steps)):
            result = train(algo, ENV_ID, steps, f"{out}/{algo.value}", seed=0, eval_every=0)
            training[f"{algo.value.upper()} {steps} steps"] = result.wall_time_s
        controller = PolicyController.load(f"{out}/sac")
        from stable_baselines3 import SAC

        sb3_model = SAC.load(f"{out}/sac/policy.zip", device="cpu")

    model = load_robot("planar2")
    state = RobotState(t=0.0, q=model.home + 0.05, v=np.array([0.1, -0.2]))
    ref = JointReference(t=0.0, q=model.home, v=np.zeros(2), a=np.zeros(2))
    controller.reset(state)
    observation = controller.interface.observe(state, ref)
    ticks = {
        "PolicyController.compute (NumPy actor)": per_call_us(
            lambda: controller.compute(state, ref), calls=20_000
        ),
        "observation only": per_call_us(lambda: controller.interface.observe(state, ref)),
        "sb3 SAC.predict (torch), for comparison": per_call_us(
            lambda: sb3_model.predict(observation, deterministic=True), calls=3000
        ),
    }

    if args.json:
        print(json.dumps({"steps_per_s": throughput, "training_s": training, "tick_us": ticks}))
        return
    console = Console()
    table = Table(title=f"roboctl learning, planar2 {ENV_ID} ({platform.processor() or 'cpu'})")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    for name, rate in throughput.items():
        table.add_row(f"env steps/s, {name}", f"{rate:,.0f}")
    for name, seconds in training.items():
        table.add_row(f"training wall time, {name}", f"{seconds:.1f} s")
    for name, (median, p99) in ticks.items():
        table.add_row(f"{name} [µs] median / p99", f"{median:.1f} / {p99:.1f}")
    console.print(table)


if __name__ == "__main__":
    main()
