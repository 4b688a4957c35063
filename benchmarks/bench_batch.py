"""Batch benchmark: robots stepped per second by the batched MuJoCo plant against N separate
MujocoPlants in a Python loop (same run, same machine), panda Track environment steps per
second, batched VectorEnv against the single environment, PPO's wall time for a fixed
budget on the single environment against the CPU batch (with the SB3 VecEnv step it calls),
and, with ``--criterion``, PPO's wall time to the error-halving criterion, single against
batched.

Run: python benchmarks/bench_batch.py [--json] [--quick] [--ppo-steps STEPS] [--criterion]
     [--task-layer]

``--task-layer`` times the environment's host task layer alone (the plant's step hands back
a held reading) at 1,024 and 4,096 copies: the bound it puts on a GPU plant's environment
rate, since the GPU environment runs the same NumPy task code on the host.

The error-halving criterion is the learning tests' (tests/learning/test_training.py,
tests/batch/test_training.py): planar2 Track, the trained policy's RMS tracking error on the
four held-out evaluation tasks below half the untrained PPO policy's. train() cannot resume,
so each backend trains from scratch on a ladder of budgets (``CRITERION_BUDGETS``) until one
meets the criterion; its training wall time (evaluations excluded) is the time to criterion,
at the ladder's resolution.

A plant step is one control period: 10 plant steps of 1 ms, the panda Track task's. Per-call
figures are the median and the 99th percentile of individually timed calls. Throughputs are
counted over the whole timed interval, not from the median: on a shared machine a long call
(a batch of 256 worlds) is time-sliced with the other processes while a short one often
fits in one slice, so medians of short and long calls are not comparable, totals are.
Ratios compare figures measured in the same run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import tempfile
import time
from collections.abc import Callable
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from rich.console import Console
from rich.table import Table

from roboctl.batch.plant import BatchedMujocoPlant, WorldPerturbation
from roboctl.batch.sb3 import batched_vec_env
from roboctl.batch.vector_env import BatchedManipulatorEnv
from roboctl.learning.algorithm import Algorithm
from roboctl.learning.env_backend import EnvBackend
from roboctl.learning.manipulator_env import ManipulatorEnv
from roboctl.learning.registration import ENVIRONMENTS
from roboctl.models.builtin import robot_description
from roboctl.models.robot_model import Payload
from roboctl.plants.mujoco_plant import MujocoPlant

SUBSTEPS = 10
COUNTS = (1, 16, 64, 256)
#: PPO runs: (backend, environment copies).
PPO_RUNS = ((EnvBackend.SINGLE, 1), (EnvBackend.CPU_BATCH, 16), (EnvBackend.CPU_BATCH, 64))
#: Error-halving runs: (backend, environment copies), and the budgets tried [env steps].
CRITERION_RUNS = ((EnvBackend.SINGLE, 1), (EnvBackend.CPU_BATCH, 8), (EnvBackend.CPU_BATCH, 16))
CRITERION_BUDGETS = (1500, 3000, 6000, 12_000, 24_000)


class Timing:
    """Individually timed calls of one function for a time budget."""

    def __init__(self, function: Callable[[], object], budget_s: float) -> None:
        for _ in range(3):
            function()
        clock = time.perf_counter_ns
        samples: list[int] = []
        begin = clock()
        end = begin + int(budget_s * 1e9)
        while len(samples) < 20 or clock() < end:
            start = clock()
            function()
            samples.append(clock() - start)
        total = clock() - begin
        array = np.asarray(samples, dtype=float)
        self.median_us = float(np.median(array) / 1e3)
        self.p99_us = float(np.percentile(array, 99) / 1e3)
        self.calls_per_s = len(samples) / (total / 1e9)


def plant_rows(budget_s: float) -> list[dict[str, float]]:
    description = robot_description("panda")
    assert description.home is not None
    home, n = description.home, description.dof
    rows = []
    for count in COUNTS:
        worlds = [
            WorldPerturbation(mass_scale=1.0 + 0.01 * i, payload=Payload(mass=0.1 + 0.01 * i))
            for i in range(count)
        ]
        pooled = BatchedMujocoPlant(description, worlds)
        # The same rollout on the calling thread: what the pool adds (or costs, on a busy box).
        inline = BatchedMujocoPlant(description, worlds, nthread=0)
        singles = [
            MujocoPlant(description, mass_scale=w.mass_scale, payload=w.payload) for w in worlds
        ]
        for plant in (pooled, inline, *singles):
            plant.reset(home)
        tau = np.zeros((count, n))

        def loop(tau: np.ndarray = tau, singles: list[MujocoPlant] = singles) -> None:
            for i, plant in enumerate(singles):
                plant.step(tau[i], SUBSTEPS)

        batch = Timing(lambda p=pooled, tau=tau: p.step(tau, SUBSTEPS), budget_s)
        no_pool = Timing(lambda p=inline, tau=tau: p.step(tau, SUBSTEPS), budget_s)
        python = Timing(loop, budget_s)
        pooled.close()
        inline.close()
        rows.append(
            {
                "worlds": count,
                "batch_step_median_us": batch.median_us,
                "batch_step_p99_us": batch.p99_us,
                "no_pool_step_median_us": no_pool.median_us,
                "loop_step_median_us": python.median_us,
                "loop_step_p99_us": python.p99_us,
                "batch_robot_steps_per_s": count * batch.calls_per_s,
                "no_pool_robot_steps_per_s": count * no_pool.calls_per_s,
                "loop_robot_steps_per_s": count * python.calls_per_s,
                "batch_vs_loop": batch.calls_per_s / python.calls_per_s,
            }
        )
    return rows


def env_rows(budget_s: float) -> list[dict[str, Any]]:
    config = dataclasses.replace(ENVIRONMENTS["roboctl/Track-v1"], robot="panda")
    rng = np.random.default_rng(0)
    description = robot_description("panda")
    rows: list[dict[str, Any]] = []
    single_rate = 0.0
    for kind in ("rigid-body plant", "MuJoCo plant"):
        env = ManipulatorEnv(config)
        if kind == "MuJoCo plant":
            env.plant = MujocoPlant(description, timestep=config.plant_timestep)
        env.reset(seed=0)
        action = rng.uniform(-0.2, 0.2, 7).astype(np.float32)

        def step(env: ManipulatorEnv = env, action: np.ndarray = action) -> None:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()

        timing = Timing(step, budget_s)
        single_rate = single_rate or timing.calls_per_s
        rows.append(_env_row(1, f"ManipulatorEnv ({kind})", timing, 1, single_rate))
    for count in COUNTS[1:]:
        batched = BatchedManipulatorEnv(count, config)
        batched.reset(seed=0)
        actions = rng.uniform(-0.2, 0.2, (count, 7)).astype(np.float32)
        timing = Timing(lambda e=batched, a=actions: e.step(a), budget_s)
        batched.close()
        rows.append(_env_row(count, "BatchedManipulatorEnv", timing, count, single_rate))
    return rows


def task_layer_rows(budget_s: float) -> list[dict[str, Any]]:
    """The vector environment's host task layer alone (references, observations, rewards,
    terminations, resets within the step), the physics left out: the plant's step hands back
    one held reading. What it costs bounds a GPU plant's environment rate from above, since
    the GPU environment runs this same NumPy code on the host."""
    config = dataclasses.replace(ENVIRONMENTS["roboctl/Track-v1"], robot="panda")
    rows: list[dict[str, Any]] = []
    for count in (1024, 4096):
        env = BatchedManipulatorEnv(count, config)
        env.reset(seed=0)
        held = env.plant.step(np.zeros((count, 7)), config.substeps)
        env.plant.step = lambda tau, substeps=1, held=held: held  # type: ignore[method-assign]
        actions = np.random.default_rng(0).uniform(-0.2, 0.2, (count, 7)).astype(np.float32)
        timing = Timing(lambda e=env, a=actions: e.step_and_reset(a), budget_s)
        env.close()
        rows.append({
            "envs": count,
            "step_median_us": timing.median_us,
            "step_p99_us": timing.p99_us,
            "env_steps_per_s_at_most": count * timing.calls_per_s,
        })  # fmt: skip
    return rows


def _env_row(envs: int, kind: str, timing: Timing, count: int, single: float) -> dict[str, Any]:
    rate = count * timing.calls_per_s
    return {
        "envs": envs,
        "kind": kind,
        "step_median_us": timing.median_us,
        "step_p99_us": timing.p99_us,
        "env_steps_per_s": rate,
        "vs_single_rigid_body": rate / single,
    }


def ppo_rows(steps: int, budget_s: float) -> list[dict[str, Any]]:
    """PPO (roboctl's defaults, one torch thread) for ``steps`` environment steps on the panda
    Track task, and the SB3 VecEnv step it calls, timed on its own."""
    from stable_baselines3.common.env_util import make_vec_env

    from roboctl.learning.training import train

    config = dataclasses.replace(ENVIRONMENTS["roboctl/Track-v1"], robot="panda")
    rng = np.random.default_rng(0)
    rows: list[dict[str, Any]] = []
    single_wall = 0.0
    for backend, count in PPO_RUNS:
        with tempfile.TemporaryDirectory() as out:
            result = train(
                Algorithm.PPO,
                "roboctl/Track-v1",
                steps,
                out,
                config=config,
                n_envs=count,
                backend=backend,
                eval_every=0,
            )
        single_wall = single_wall or result.wall_time_s
        if backend is EnvBackend.CPU_BATCH:
            env: Any = batched_vec_env(config, count)
        else:
            env = make_vec_env(lambda: ManipulatorEnv(config), n_envs=count, seed=0)
        env.reset()
        actions = rng.uniform(-0.2, 0.2, (count, 7)).astype(np.float32)
        timing = Timing(lambda e=env, a=actions: e.step(a), budget_s)
        env.close()
        rows.append(
            {
                "backend": backend.value,
                "envs": count,
                "steps": steps,
                "ppo_wall_s": result.wall_time_s,
                "ppo_env_steps_per_s": steps / result.wall_time_s,
                "ppo_vs_single": single_wall / result.wall_time_s,
                "vec_step_median_us": timing.median_us,
                "vec_step_p99_us": timing.p99_us,
                "env_steps_per_s": count * timing.calls_per_s,
            }
        )
    return rows


CRITERION_ENV = "roboctl/Track-v1"


def untrained_error() -> float:
    """RMS tracking error [rad] of the untrained PPO policy (stable-baselines3's initial
    weights, seed 0) on the learning tests' four held-out tasks: the criterion's reference."""
    from stable_baselines3 import PPO

    from roboctl.learning import PolicyController, PolicyInterface, evaluate_policy
    from roboctl.learning.numpy_actor import NumpyActor
    from roboctl.learning.registration import make_env
    from roboctl.models.builtin import load_robot

    config = ENVIRONMENTS[CRITERION_ENV]
    untrained = PPO(
        "MlpPolicy",
        make_env(CRITERION_ENV),
        seed=0,
        policy_kwargs={"net_arch": {"pi": [64, 64], "vf": [64, 64]}},
    )
    actor = NumpyActor.from_model(untrained, Algorithm.PPO)
    controller = PolicyController(actor, PolicyInterface(config, load_robot(config.robot)))
    return evaluate_policy(controller, config, config.plant, episodes=4).rms_joint_error_rad


def criterion_row(
    backend: EnvBackend,
    count: int,
    before: float,
    budgets: tuple[int, ...] = CRITERION_BUDGETS,
    device: str | None = None,
) -> dict[str, Any]:
    """PPO from scratch on each budget in turn until the trained error is below half of
    ``before`` [rad]; the first such budget's training wall time."""
    from roboctl.learning import PolicyController, evaluate_policy
    from roboctl.learning.training import train

    config = ENVIRONMENTS[CRITERION_ENV]
    row: dict[str, Any] = {"backend": backend.value, "envs": count, "untrained_rad": before}
    row.update(steps=None, wall_s=None, error_rad=None, tried=[])
    for steps in budgets:
        with tempfile.TemporaryDirectory() as out:
            result = train(
                Algorithm.PPO, CRITERION_ENV, steps, out, seed=0, n_envs=count,
                backend=backend, eval_every=0, device=device,
            )  # fmt: skip
            trained = PolicyController.load(out)
        error = evaluate_policy(trained, config, config.plant, episodes=4).rms_joint_error_rad
        row["tried"].append((steps, result.wall_time_s, error))
        if error < 0.5 * before:
            row.update(steps=steps, wall_s=result.wall_time_s, error_rad=error)
            break
    return row


def criterion_rows(budgets: tuple[int, ...] = CRITERION_BUDGETS) -> list[dict[str, Any]]:
    """Training wall time until PPO halves the untrained policy's tracking error, per backend
    (the learning tests' task, evaluation and margin)."""
    before = untrained_error()
    rows = [criterion_row(backend, count, before, budgets) for backend, count in CRITERION_RUNS]
    single = rows[0]["wall_s"]
    for row in rows:
        met = single is not None and row["wall_s"] is not None
        row["vs_single"] = single / row["wall_s"] if met else None
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--quick", action="store_true", help="0.3 s per figure instead of 1 s")
    parser.add_argument(
        "--ppo-steps", type=int, default=4096, help="PPO budget per run [env steps]"
    )
    parser.add_argument(
        "--criterion",
        action="store_true",
        help="also time PPO to the error-halving criterion (minutes)",
    )
    parser.add_argument(
        "--task-layer",
        action="store_true",
        help="also time the environment's host task layer alone at 1,024 and 4,096 copies",
    )
    args = parser.parse_args()
    budget = 0.3 if args.quick else 1.0
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"
    load = os.getloadavg()[0]
    results = {
        "machine": machine,
        "load_average_1min": load,
        "plant": plant_rows(budget),
        "env": env_rows(budget),
        "ppo": ppo_rows(args.ppo_steps, budget),
        "criterion": criterion_rows() if args.criterion else [],
        "task_layer": task_layer_rows(budget) if args.task_layer else [],
    }
    if args.json:
        print(json.dumps(results, indent=2))
        return
    console = Console(width=140)
    table = Table(
        title=f"panda, one step = {SUBSTEPS} × 1 ms; {machine}, load {load:.1f} at the start"
    )
    columns = (
        "worlds",
        "batch step µs (p99)",
        "no-pool step µs",
        "loop step µs (p99)",
        "robot-steps/s batch",
        "no pool",
        "loop",
        "batch / loop",
    )
    for column in columns:
        table.add_column(column, justify="right")
    for row in results["plant"]:
        table.add_row(
            f"{row['worlds']:.0f}",
            f"{row['batch_step_median_us']:.0f} ({row['batch_step_p99_us']:.0f})",
            f"{row['no_pool_step_median_us']:.0f}",
            f"{row['loop_step_median_us']:.0f} ({row['loop_step_p99_us']:.0f})",
            f"{row['batch_robot_steps_per_s']:,.0f}",
            f"{row['no_pool_robot_steps_per_s']:,.0f}",
            f"{row['loop_robot_steps_per_s']:,.0f}",
            f"{row['batch_vs_loop']:.2f}×",
        )
    console.print(table)
    env_table = Table(title="panda Track: environment steps per second (all copies)")
    for column in ("envs", "kind", "step µs (p99)", "env steps/s", "vs single (rigid body)"):
        env_table.add_column(column, justify="right")
    for row in results["env"]:
        env_table.add_row(
            f"{row['envs']:.0f}",
            str(row["kind"]),
            f"{row['step_median_us']:.0f} ({row['step_p99_us']:.0f})",
            f"{row['env_steps_per_s']:,.0f}",
            f"{row['vs_single_rigid_body']:.2f}×",
        )
    console.print(env_table)
    if results["task_layer"]:
        layer_table = Table(title="panda Track: the host task layer alone (physics left out)")
        for column in ("envs", "step µs (p99)", "env steps/s at most"):
            layer_table.add_column(column, justify="right")
        for row in results["task_layer"]:
            layer_table.add_row(
                f"{row['envs']:.0f}",
                f"{row['step_median_us']:.0f} ({row['step_p99_us']:.0f})",
                f"{row['env_steps_per_s_at_most']:,.0f}",
            )
        console.print(layer_table)
    ppo_table = Table(
        title=f"panda Track: PPO for {args.ppo_steps} env steps; the SB3 VecEnv step it calls"
    )
    columns = ("backend", "envs", "PPO wall s", "vs single", "VecEnv step µs (p99)", "steps/s")
    for column in columns:
        ppo_table.add_column(column, justify="right")
    for row in results["ppo"]:
        ppo_table.add_row(
            str(row["backend"]),
            f"{row['envs']:.0f}",
            f"{row['ppo_wall_s']:.1f}",
            f"{row['ppo_vs_single']:.2f}×",
            f"{row['vec_step_median_us']:.0f} ({row['vec_step_p99_us']:.0f})",
            f"{row['env_steps_per_s']:,.0f}",
        )
    console.print(ppo_table)
    if not results["criterion"]:
        return
    first = results["criterion"][0]
    criterion_table = Table(
        title="planar2 Track: PPO training wall time to half the untrained tracking error "
        f"({first['untrained_rad']:.3f} rad), budgets {list(CRITERION_BUDGETS)}"
    )
    columns = ("backend", "envs", "steps", "wall s", "error rad", "vs single", "tried")
    for column in columns:
        criterion_table.add_column(column, justify="right")
    for row in results["criterion"]:
        met = row["wall_s"] is not None
        criterion_table.add_row(
            str(row["backend"]),
            f"{row['envs']:.0f}",
            f"{row['steps']}" if met else "not met",
            f"{row['wall_s']:.1f}" if met else "-",
            f"{row['error_rad']:.3f}" if met else "-",
            f"{row['vs_single']:.2f}×" if row["vs_single"] is not None else "-",
            ", ".join(f"{s}: {w:.1f} s, {e:.3f} rad" for s, w, e in row["tried"]),
        )
    console.print(criterion_table)


if __name__ == "__main__":
    main()
