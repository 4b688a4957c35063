"""PPO on the GPU backend, run here on Warp's CPU device (CI has no GPU; the same code runs on
CUDA, and ``benchmarks/gpu_check.py`` runs it there): the torch environment equals the CPU
batch to float32 tolerance, skrl's PPO on it writes a policy roboctl runs without torch, and a
machine without CUDA gets one line saying what to do."""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np
import pytest
import torch
import warp as wp

from roboctl.batch.torch_env import TorchBatchedEnv
from roboctl.batch.vector_env import BatchedManipulatorEnv
from roboctl.batch.warp_plant import BatchedWarpPlant, DeviceUnavailable
from roboctl.experiments.scenario import PlantKind
from roboctl.learning import Algorithm, PolicyController, evaluate_policy, train
from roboctl.learning.env_backend import EnvBackend
from roboctl.learning.gpu_training import GpuBackendUnavailable
from roboctl.learning.manipulator_env import REWARD_TIME_UNIT
from roboctl.learning.policy_file import load_policy
from roboctl.learning.policy_interface import observation_scales
from roboctl.learning.registration import env_config, make_vector_env
from tests.batch.test_warp_plant import EPS32, Q_ULPS, V_ULPS

#: The device the GPU backend runs on; gpu_check.py sets "cuda".
DEVICE = os.environ.get("ROBOCTL_WARP_DEVICE", "cpu")
ENV_ID = "roboctl/Track-v1"
#: Episodes of 10 ticks (100 plant steps): the comparison crosses two autoresets, and no
#: episode is longer than the Warp plant test's run, whose per-step float32 bounds apply.
CONFIG = dataclasses.replace(env_config(ENV_ID), episode_duration=0.1)
TICKS = 25
PLANT_STEPS_PER_EPISODE = round(CONFIG.episode_duration / CONFIG.plant_timestep)


def test_torch_env_equals_the_cpu_batch_to_float32_tolerance() -> None:
    N, n = 3, 2
    gpu = TorchBatchedEnv(N, CONFIG, device=DEVICE, seed=5)
    cpu = BatchedManipulatorEnv(N, CONFIG, nthread=0)
    first = gpu.reset()
    expected, _ = cpu.reset(seed=5)
    # Same seeds, same task draws; the first observation differs only by q0 rounded to float32.
    np.testing.assert_allclose(first.cpu().numpy(), expected, rtol=0, atol=20 * EPS32)
    # Tolerances. Both sides apply the same torques (torque actions: τ = u ⊙ τ_scale, no
    # feedback), so the states separate only by MuJoCo Warp's float32 rounding, bounded per
    # plant step as in tests/batch/test_warp_plant.py and restarted at each reset (both from
    # the same float64 q0): after k ≤ 100 steps δq ≤ Q_ULPS·ε32·k, δv ≤ V_ULPS·ε32·k.
    k = PLANT_STEPS_PER_EPISODE
    dq, dv = Q_ULPS * EPS32 * k, V_ULPS * EPS32 * k
    # Observation blocks (q − q_home, v, q_ref − q, v_ref − v, v_ref, a_ref) divide by their
    # scales; the references are the same float64 numbers on both sides. Plus one float32
    # rounding of entries up to the ±10 clip.
    errors = (dq, dv, dq, dv, 0.0, 0.0)
    block_tol = np.array(errors) / np.array(observation_scales(CONFIG)) + 10 * EPS32
    obs_tol = np.repeat(block_tol, n)
    # r = −(Σ (e/σ)² + w Σ u²)·Δt/Δt₀ with |e| ≤ max_error (else terminated): δr ≤
    # 2 n max_error δq / σ² · Δt/Δt₀, plus the float32 rounding of |r| ≤ 1e2.
    reward_tol = 2 * n * CONFIG.max_error * dq / CONFIG.error_scale**2
    reward_tol = reward_tol * CONFIG.control_period / REWARD_TIME_UNIT + 1e2 * EPS32
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(TICKS):
        actions = rng.uniform(-0.5, 0.5, (N, n)).astype(np.float32)
        step = gpu.step(torch.from_numpy(actions).to(gpu.device))
        reference = cpu.step_and_reset(actions)
        for tensor in step:
            assert tensor.device == gpu.device
        np.testing.assert_array_equal(step.terminated.cpu().numpy(), reference.terminated)
        np.testing.assert_array_equal(step.truncated.cpu().numpy(), reference.truncated)
        for ours, theirs in (
            (step.observations, reference.observations),
            (step.final_observations, reference.final_observations),
        ):
            assert np.all(np.abs(ours.cpu().numpy() - theirs) <= obs_tol)
        np.testing.assert_allclose(
            step.rewards.cpu().numpy(), reference.rewards, rtol=0, atol=reward_tol
        )
        ended += int(reference.truncated.sum() + reference.terminated.sum())
    assert ended >= 2 * N  # the autoresets were compared too
    gpu.close()
    cpu.close()


def test_short_ppo_on_the_gpu_backend_writes_a_policy_roboctl_runs(tmp_path) -> None:
    result = train(
        Algorithm.PPO,
        ENV_ID,
        128,
        tmp_path,
        seed=0,
        config=CONFIG,
        n_envs=4,
        backend=EnvBackend.GPU,
        device=DEVICE,
    )
    assert result.steps == 128
    assert result.best_policy_path is None
    assert result.last_eval_mean_reward is None
    metadata = json.loads(result.metadata_path.read_text())
    assert metadata["config"]["plant_kind"] == PlantKind.MUJOCO.value
    loaded = load_policy(result.out_dir)
    assert loaded.description.algorithm is Algorithm.PPO
    assert loaded.description.layer_sizes == (12, 64, 64, 2)
    assert loaded.description.steps == 128
    controller = PolicyController.load(result.out_dir)
    evaluation = evaluate_policy(controller, CONFIG, CONFIG.plant, episodes=1)
    assert np.isfinite(evaluation.rms_joint_error_rad)


def test_the_exported_actor_is_the_skrl_actors_clipped_mean() -> None:
    from roboctl.learning.gpu_training import actor_of, ppo_models

    env = BatchedManipulatorEnv(1, CONFIG, nthread=0)
    space, actions = env.single_observation_space, env.single_action_space
    env.close()
    policy = ppo_models(space, actions, torch.device("cpu"), (16, 16))["policy"]
    with torch.no_grad():  # trained-looking weights: large enough to drive the clip
        for parameter in policy.parameters():
            parameter.normal_(0.0, 1.0)
    rows = np.random.default_rng(2).normal(size=(32, space.shape[0])).astype(np.float32)
    with torch.no_grad():
        mean, _ = policy.compute({"observations": torch.from_numpy(rows)})
    expected = np.clip(mean.numpy(), -1.0, 1.0)
    ours = actor_of(policy)(rows)
    assert (np.abs(expected) == 1.0).any()  # the clip is exercised
    # Same weights, float64 here against torch's float32 (inputs exact in both): three
    # layers of 16-term sums of O(1) terms differ by a few hundred ε32 at most.
    np.testing.assert_allclose(ours, expected, rtol=0, atol=1e3 * EPS32)


def test_the_gpu_backend_says_in_one_line_that_cuda_is_missing(tmp_path, monkeypatch) -> None:
    # A machine without CUDA, on any machine: Warp sees no GPU.
    monkeypatch.setattr(wp, "is_cuda_available", lambda: False)
    with pytest.raises(GpuBackendUnavailable) as caught:
        train(Algorithm.PPO, ENV_ID, 64, tmp_path, n_envs=2, backend=EnvBackend.GPU)
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith("no CUDA device: ")
    assert message.endswith(
        "use --backend cpu, or --device cpu (device='cpu' in Python) to run the GPU code on "
        "Warp's CPU device"
    )
    assert not any(tmp_path.iterdir())  # refused before anything was built or written


@pytest.mark.parametrize(
    ("algo", "backend", "options", "match"),
    [
        (Algorithm.SAC, EnvBackend.GPU, {"device": "cpu"}, "PPO only"),
        (Algorithm.PPO, EnvBackend.GPU, {"device": "cpu", "eval_every": 32}, "no periodic"),
        (Algorithm.PPO, EnvBackend.CPU_BATCH, {"device": "cpu"}, "GPU backend's option"),
    ],
)
def test_options_a_backend_lacks_are_refused(tmp_path, algo, backend, options, match) -> None:
    with pytest.raises(ValueError, match=match):
        train(algo, ENV_ID, 64, tmp_path, n_envs=2, backend=backend, **options)


def test_torch_tensors_on_cuda_need_a_cuda_torch(monkeypatch) -> None:
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(DeviceUnavailable, match="has no CUDA for tensors on cuda"):
        TorchBatchedEnv(1, CONFIG, device="cpu", torch_device="cuda")


def test_make_vector_env_builds_the_warp_batch_on_the_gpu_backend() -> None:
    env = make_vector_env(ENV_ID, 2, config=CONFIG, backend=EnvBackend.GPU, device=DEVICE)
    assert isinstance(env, BatchedManipulatorEnv)
    assert isinstance(env.plant, BatchedWarpPlant)
    env.close()
    with pytest.raises(ValueError, match="GPU backend's option"):
        make_vector_env(ENV_ID, 2, backend=EnvBackend.CPU_BATCH, device="cpu")
    # Per-episode plant draws change what the Warp batch fixes when built: refused up front.
    with pytest.raises(ValueError, match="cannot randomise plants"):
        make_vector_env("roboctl/RandomizedTrack-v1", 2, backend=EnvBackend.GPU, device="cpu")
