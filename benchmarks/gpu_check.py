"""GPU check: the MuJoCo Warp batch's equivalence tests, its throughput, and PPO on it, on one
device.

Run: python benchmarks/gpu_check.py [--device cuda|cpu] [--json]

1. Equivalence: ``tests/batch/test_warp_plant.py`` (the batch against N separate
   MujocoPlants to a float32 tolerance, plus its interface tests),
   ``tests/batch/test_warp_laws.py`` (the device laws against the NumPy batched laws on the
   same worlds' terms) and ``tests/batch/test_gpu_training.py`` (the torch environment
   against the CPU batch, a short skrl PPO run, the policy it writes) on the chosen device,
   with 64 heterogeneous worlds on CUDA (6 on the CPU device).
2. Throughput: the panda batch with PD + gravity evaluated on the device
   (:class:`~roboctl.batch.warp_laws.DevicePDGravity`: each world's own ``g``, one MuJoCo
   Warp position-and-velocity pass a tick), nothing leaving the device, one tick = 10 plant
   steps of 1 ms (the Track task's control period), for N = 1k, 4k and 16k worlds on CUDA
   (16 and 64 with ``--device cpu``, a smoke run). Per tick: median and p99 of individually
   timed ticks (each synchronised); env steps/s = worlds × ticks / total time; plant steps/s
   ten times that: what the physics and a law allow.
3. Training: ``train(..., backend=EnvBackend.GPU)`` (skrl's PPO) on the panda Track task with
   1,024 copies for 64 steps each on CUDA (4 copies, 32 steps on the CPU device), then the
   torch environment's own steps/s with 4,096 copies (16 on the CPU device; random actions,
   ended copies reset within the step): the figure held to issue 17's target, ≥ 500k env
   steps/s with 4,096 worlds on one H100-class GPU (reported, not enforced;
   ``--require-target`` enforces it). The environment's task layer (references,
   observations, rewards, resets) runs on the host in NumPy: on this project's 2-core
   machine it alone costs about 4.6 ms a step at 4,096 copies, 700k steps/s at most
   (``bench_batch.py --task-layer``); then
   the learning tests' criterion (benchmarks/bench_batch.py): 3,000 PPO steps on 8 copies of
   planar2 Track must halve the untrained policy's tracking error (about 50 s on the CPU
   device; measured there: 0.642 -> 0.208 rad).

Prints PASS or FAIL per part and overall; exits 1 on any failure. Runs in well under five
minutes on one GPU once Warp's kernel cache is warm (the first run compiles MuJoCo Warp's
kernels: about a minute on CUDA, up to two on a busy CPU).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import warp as wp

from roboctl.batch.plant import WorldPerturbation
from roboctl.batch.warp_laws import DeviceJointReference, DevicePDGravity
from roboctl.batch.warp_plant import BatchedWarpPlant
from roboctl.controllers.gains import PDGains
from roboctl.models.builtin import robot_description
from roboctl.models.friction import ViscousCoulombFriction
from roboctl.models.robot_model import Payload

ROOT = Path(__file__).resolve().parent.parent
SUBSTEPS = 10
TARGET_WORLDS, TARGET_STEPS_PER_S = 4096, 500_000.0


def equivalence(device: str, timeout_s: float) -> dict[str, Any]:
    """The test file in a fresh interpreter (its device and world count come from the
    environment, read at import)."""
    env = dict(os.environ, ROBOCTL_WARP_DEVICE=device)
    env["ROBOCTL_WARP_WORLDS"] = "64" if device.startswith("cuda") else "6"
    command = [sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider"]
    for name in ("test_warp_plant.py", "test_warp_laws.py", "test_gpu_training.py"):
        command.append(str(ROOT / "tests" / "batch" / name))
    start = time.perf_counter()
    try:
        done = subprocess.run(
            command, env=env, cwd=ROOT, capture_output=True, text=True, timeout=timeout_s
        )
        output, passed = done.stdout + done.stderr, done.returncode == 0
    except subprocess.TimeoutExpired as e:
        output, passed = f"timed out after {timeout_s:.0f} s: {e}", False
    lines = [line for line in output.splitlines() if not line.startswith("Module ")]
    return {
        "passed": passed,
        "wall_s": time.perf_counter() - start,
        "float32_error": next((x for x in lines if "float32 error" in x), ""),
        "tail": "\n".join(lines[-15:]),
    }


def _worlds(count: int, dof: int) -> list[WorldPerturbation]:
    """Eight distinct perturbations (mass, payload, friction, delay), cycled."""
    friction = ViscousCoulombFriction(viscous=np.full(dof, 0.2), coulomb=np.full(dof, 0.3))
    kinds = [
        WorldPerturbation(
            mass_scale=0.9 + 0.05 * k,
            payload=Payload(mass=0.5 * k) if k % 2 else None,
            friction=friction if k % 3 == 0 else None,
            delay_ticks=k % 2,
        )
        for k in range(8)
    ]
    return [kinds[i % len(kinds)] for i in range(count)]


def throughput(device: str, count: int, budget_s: float) -> dict[str, Any]:
    description = robot_description("panda")
    assert description.home is not None
    start = time.perf_counter()
    plant = BatchedWarpPlant(description, _worlds(count, description.dof), device=device)
    build_s = time.perf_counter() - start
    plant.reset(description.home)
    # PD + gravity about the home pose: 100 N·m/rad, 10 N·m·s/rad.
    law = DevicePDGravity(plant, PDGains(kp=np.full(description.dof, 100.0),
                                         kd=np.full(description.dof, 10.0)))  # fmt: skip
    zero = np.zeros(description.dof)
    reference = DeviceJointReference.from_host(plant, description.home, zero, zero)
    reading = plant.step_device(np.zeros((count, description.dof)), SUBSTEPS)

    def tick() -> None:
        nonlocal reading
        reading = plant.step_device(law.compute(reading.q, reading.v, reference), SUBSTEPS)

    for _ in range(3):  # compiles, captures the CUDA graph
        tick()
    wp.synchronize_device(plant.device)
    samples: list[float] = []
    begin = time.perf_counter()
    while len(samples) < 10 or time.perf_counter() - begin < budget_s:
        t0 = time.perf_counter()
        tick()
        wp.synchronize_device(plant.device)
        samples.append(time.perf_counter() - t0)
    total = time.perf_counter() - begin
    diverged = int(reading.diverged.numpy().sum())
    array = np.asarray(samples)
    env_rate = count * len(samples) / total
    return {
        "worlds": count,
        "build_s": build_s,
        "ticks": len(samples),
        "tick_median_ms": float(np.median(array) * 1e3),
        "tick_p99_ms": float(np.percentile(array, 99) * 1e3),
        "env_steps_per_s": env_rate,
        "plant_steps_per_s": env_rate * SUBSTEPS,
        "diverged": diverged,
        "passed": diverged == 0,
    }


def training(
    device: str, count: int, steps_per_env: int, budget_s: float, env_count: int
) -> dict[str, Any]:
    """PPO through ``train`` on the GPU backend (``count`` copies), then the torch
    environment's step rate with ``env_count`` copies (the issue's figure at 4,096)."""
    import torch

    from roboctl.batch.torch_env import TorchBatchedEnv
    from roboctl.learning import Algorithm, train
    from roboctl.learning.env_backend import EnvBackend
    from roboctl.learning.policy_file import load_policy
    from roboctl.learning.registration import ENVIRONMENTS

    env_id = "roboctl/Track-v1"
    config = dataclasses.replace(ENVIRONMENTS[env_id], robot="panda")
    with tempfile.TemporaryDirectory() as out:
        result = train(
            Algorithm.PPO,
            env_id,
            count * steps_per_env,
            out,
            config=config,
            n_envs=count,
            backend=EnvBackend.GPU,
            device=device,
        )
        loaded = load_policy(out)  # the policy files roboctl runs without torch
    env = TorchBatchedEnv(env_count, config, device=device)
    env.reset()
    generator = torch.Generator().manual_seed(0)
    actions = torch.rand((env_count, 7), generator=generator).to(env.device) * 0.4 - 0.2
    for _ in range(3):
        env.step(actions)
    ticks = 0
    begin = time.perf_counter()
    while ticks < 10 or time.perf_counter() - begin < budget_s:
        env.step(actions)
        ticks += 1
    total = time.perf_counter() - begin
    env.close()
    from bench_batch import criterion_row, untrained_error  # beside this script

    halving = criterion_row(EnvBackend.GPU, 8, untrained_error(), (3000,), device=device)
    return {
        "envs": count,
        "criterion_untrained_rad": halving["untrained_rad"],
        "criterion_trained_rad": halving["tried"][0][2],
        "criterion_wall_s": halving["tried"][0][1],
        "torch_device": str(env.device),
        "ppo_steps": result.steps,
        "ppo_wall_s": result.wall_time_s,
        "ppo_env_steps_per_s": result.steps / result.wall_time_s,
        "env_count": env_count,
        "env_steps_per_s": env_count * ticks / total,
        "policy_layers": list(loaded.description.layer_sizes),
        "passed": loaded.description.steps == result.steps and halving["steps"] is not None,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cuda", help="Warp device: cuda (default), cpu")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--budget", type=float, default=None, help="seconds timed per size")
    parser.add_argument(
        "--require-target",
        action="store_true",
        help=f"fail below {TARGET_STEPS_PER_S:,.0f} env steps/s at {TARGET_WORLDS} worlds",
    )
    args = parser.parse_args()
    # No banner or kernel-load lines on stdout (which --json owns); warnings still show.
    wp.config.log_level = wp.LOG_WARNING
    cuda = args.device.startswith("cuda")
    if cuda and not wp.is_cuda_available():
        print("FAIL: no CUDA device found by Warp; run on an NVIDIA GPU, or --device cpu")
        return 1
    counts = (1024, TARGET_WORLDS, 16384) if cuda else (16, 64)
    budget = args.budget if args.budget is not None else (10.0 if cuda else 3.0)
    result: dict[str, Any] = {
        "device": args.device,
        "device_name": wp.get_device(args.device).name,
        "python": platform.python_version(),
        "warp": wp.__version__,
    }
    result["equivalence"] = equivalence(args.device, timeout_s=200.0)
    rows = []
    for count in counts:
        try:
            rows.append(throughput(args.device, count, budget))
        except Exception as e:  # a failure is reported, and the others still run
            rows.append({"worlds": count, "passed": False, "error": f"{type(e).__name__}: {e}"})
    result["throughput"] = rows
    try:
        learned = training(
            args.device, 1024 if cuda else 4, 64 if cuda else 32, budget,
            TARGET_WORLDS if cuda else 16,
        )  # fmt: skip
    except Exception as e:  # reported like a throughput failure
        learned = {"passed": False, "error": f"{type(e).__name__}: {e}"}
    result["training"] = learned
    # The target is the panda Track environment's rate (the torch environment, task layer
    # included) at 4,096 copies; the plant-and-law rows above are what the physics allows.
    met = learned.get("env_steps_per_s", 0.0) >= TARGET_STEPS_PER_S
    result["target_met"] = met if cuda else None
    passed = result["equivalence"]["passed"] and all(r["passed"] for r in rows)
    passed = passed and learned["passed"]
    if args.require_target and cuda:
        passed = passed and met
    result["passed"] = passed
    if args.json:
        print(json.dumps(result, indent=2))
        return 0 if passed else 1
    print(f"device: {result['device_name']} ({args.device}), warp {result['warp']}")
    eq = result["equivalence"]
    print(f"equivalence: {'PASS' if eq['passed'] else 'FAIL'} ({eq['wall_s']:.0f} s)")
    print(f"  {eq['float32_error'] or eq['tail']}")
    print("throughput (tick = 10 plant steps of 1 ms, PD + gravity on the device):")
    for r in rows:
        if "error" in r:
            print(f"  {r['worlds']:>6} worlds: FAIL {r['error']}")
            continue
        print(
            f"  {r['worlds']:>6} worlds: tick median {r['tick_median_ms']:8.2f} ms, "
            f"p99 {r['tick_p99_ms']:8.2f} ms; {r['env_steps_per_s']:>12,.0f} env steps/s, "
            f"{r['plant_steps_per_s']:>13,.0f} plant steps/s; diverged {r['diverged']}; "
            f"build {r['build_s']:.1f} s  {'PASS' if r['passed'] else 'FAIL'}"
        )
    if "error" in learned:
        print(f"training: FAIL {learned['error']}")
    else:
        print(
            f"training (skrl PPO, {learned['envs']} copies, tensors on "
            f"{learned['torch_device']}): {learned['ppo_steps']} steps in "
            f"{learned['ppo_wall_s']:.1f} s = {learned['ppo_env_steps_per_s']:,.0f} steps/s; "
            f"torch env ({learned['env_count']} copies, Track, resets within the step) "
            f"{learned['env_steps_per_s']:,.0f} env steps/s"
        )
        print(
            f"  error-halving: 3000 steps on 8 copies in {learned['criterion_wall_s']:.1f} s: "
            f"{learned['criterion_untrained_rad']:.3f} -> "
            f"{learned['criterion_trained_rad']:.3f} rad  "
            f"{'PASS' if learned['passed'] else 'FAIL'}"
        )
    if cuda:
        print(
            f"target ≥ {TARGET_STEPS_PER_S:,.0f} env steps/s at {TARGET_WORLDS} worlds: "
            f"{'met' if met else 'NOT met'}"
        )
    print("PASS" if passed else "FAIL")
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
