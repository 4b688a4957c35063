"""The batched VectorEnv against Gymnasium's own SyncVectorEnv of single environments, and
Gymnasium's vector-environment conventions."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

from roboctl.batch.vector_env import BatchedManipulatorEnv
from roboctl.experiments.scenario import PlantKind
from roboctl.learning.action_mode import ActionMode
from roboctl.learning.domain_randomization import DomainRandomization
from roboctl.learning.env_config import EnvConfig
from roboctl.learning.manipulator_env import ManipulatorEnv
from roboctl.learning.plant_parameters import PlantParameters
from roboctl.learning.registration import ENVIRONMENTS

N = 5
STEPS = 32
#: Short episodes with a tight error bound: both truncations and terminations (and so both
#: kinds of autoreset) happen within STEPS.
SHORT = {"episode_duration": 0.1, "max_error": 0.05}
CONFIGS = {
    "track_perturbed": EnvConfig(
        **SHORT,
        plant=PlantParameters(
            mass_scale=1.2,
            payload_mass=0.3,
            viscous_friction=0.05,
            coulomb_friction=0.1,
            delay_ticks=1,
            position_noise_std=1e-4,
            velocity_noise_std=1e-3,
            noise_seed=4,
        ),
    ),
    "residual_track": dataclasses.replace(ENVIRONMENTS["roboctl/ResidualTrack-v1"], **SHORT),
    "randomized_track": dataclasses.replace(
        ENVIRONMENTS["roboctl/RandomizedTrack-v1"],
        **SHORT,
        randomization=DomainRandomization(delay_ticks=(0, 2)),
    ),
    "reach_computed_torque": EnvConfig(
        **SHORT,
        task=ENVIRONMENTS["roboctl/Reach-v1"].task,
        action_mode=ActionMode.RESIDUAL_COMPUTED_TORQUE,
    ),
}


def on_mujoco(config: EnvConfig) -> EnvConfig:
    """``config`` whose single environments simulate MuJoCo (the batch's physics), built
    through their own PlantParameters.build: the batch's parameter mapping is checked
    against it."""
    return dataclasses.replace(config, plant_kind=PlantKind.MUJOCO)


def _actions(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, (N, n)).astype(np.float32)


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_batch_equals_sync_vector_env(name: str) -> None:
    config = on_mujoco(CONFIGS[name])
    batched = BatchedManipulatorEnv(N, config, nthread=2)
    reference = gym.vector.SyncVectorEnv([lambda: ManipulatorEnv(config) for _ in range(N)])
    obs, info = batched.reset(seed=7)
    ref_obs, ref_info = reference.reset(seed=7)
    np.testing.assert_allclose(obs, ref_obs, rtol=0, atol=1e-5)  # float32 of equal states
    np.testing.assert_allclose(
        info["tracking_error_rad"], ref_info["tracking_error_rad"], atol=1e-12
    )
    rng = np.random.default_rng(0)
    ended = {"terminated": 0, "truncated": 0}
    for _ in range(STEPS):
        actions = _actions(rng, batched.model.dof)
        out = batched.step(actions)
        expected = reference.step(actions)
        np.testing.assert_allclose(out[0], expected[0], rtol=0, atol=1e-5)
        np.testing.assert_allclose(out[1], expected[1], rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(out[2], expected[2])
        np.testing.assert_array_equal(out[3], expected[3])
        for key in ("tracking_error_rad", "tau"):
            np.testing.assert_allclose(out[4][key], expected[4][key], rtol=1e-9, atol=1e-9)
            np.testing.assert_array_equal(out[4][f"_{key}"], expected[4][f"_{key}"])
        ended["terminated"] += int(out[2].sum())
        ended["truncated"] += int(out[3].sum())
    assert ended["truncated"] > 0
    if config.action_mode is ActionMode.TORQUE:
        assert ended["terminated"] > 0  # random whole torques leave the 0.05 rad bound
    batched.close()
    reference.close()


def test_gymnasium_vector_conventions() -> None:
    """Spaces hold every output, seeding is reproducible, returned arrays are fresh, and
    Gymnasium's vector wrappers (which check the autoreset mode) accept the env."""
    config = CONFIGS["track_perturbed"]
    env = BatchedManipulatorEnv(N, config, nthread=0)
    assert env.metadata["autoreset_mode"] is gym.vector.AutoresetMode.NEXT_STEP
    assert env.observation_space.shape == (N, *env.single_observation_space.shape)
    assert env.action_space.shape == (N, *env.single_action_space.shape)
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    rng = np.random.default_rng(1)
    actions = [_actions(rng, env.model.dof) for _ in range(15)]
    first = []
    for a in actions:
        o, r, term, trunc, _ = env.step(a)
        assert env.observation_space.contains(o)
        assert r.shape == (N,)
        assert r.dtype == np.float64
        assert term.dtype == np.bool_
        assert trunc.dtype == np.bool_
        first.append((o, r))
    assert not np.shares_memory(first[0][0], first[1][0])
    again, _ = env.reset(seed=3)
    np.testing.assert_array_equal(again, obs)
    for a, (o, r) in zip(actions, first, strict=True):
        o2, r2, *_ = env.step(a)
        np.testing.assert_array_equal(o2, o)
        np.testing.assert_array_equal(r2, r)
    # A partial reset leaves the other copies where they are.
    before, _, _, _, _ = env.step(actions[0])
    mask = np.zeros(N, dtype=bool)
    mask[1] = True
    partial, _ = env.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(partial[~mask], before[~mask])
    wrapped = gym.wrappers.vector.NormalizeObservation(
        gym.wrappers.vector.RecordEpisodeStatistics(env)
    )
    wrapped.reset(seed=0)
    for a in actions:
        wrapped.step(a)
    wrapped.close()
    with pytest.raises(ValueError, match="num_envs"):
        BatchedManipulatorEnv(0, config)


def test_sb3_adapter_equals_dummy_vec_env() -> None:
    """SB3's own DummyVecEnv over single environments is the reference: same observations,
    rewards, dones, terminal observations and truncation flags (same-step autoreset)."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from roboctl.batch.sb3 import batched_vec_env

    config = on_mujoco(CONFIGS["track_perturbed"])
    batched = batched_vec_env(config, N, seed=11, nthread=2)
    reference = DummyVecEnv([lambda: ManipulatorEnv(config) for _ in range(N)])
    reference.seed(11)
    np.testing.assert_allclose(batched.reset(), reference.reset(), rtol=0, atol=1e-5)
    rng = np.random.default_rng(2)
    dones = 0
    for _ in range(STEPS):
        actions = _actions(rng, batched.env.model.dof)
        obs, rewards, done, infos = batched.step(actions)
        ref_obs, ref_rewards, ref_done, ref_infos = reference.step(actions)
        np.testing.assert_allclose(obs, ref_obs, rtol=0, atol=1e-5)
        np.testing.assert_allclose(rewards, ref_rewards, rtol=1e-6)
        np.testing.assert_array_equal(done, ref_done)
        for info, ref_info in zip(infos, ref_infos, strict=True):
            assert info["TimeLimit.truncated"] == ref_info["TimeLimit.truncated"]
            assert ("terminal_observation" in info) == ("terminal_observation" in ref_info)
            if "terminal_observation" in info:
                np.testing.assert_allclose(
                    info["terminal_observation"], ref_info["terminal_observation"], atol=1e-5
                )
        dones += int(done.sum())
    assert dones > 0
    batched.close()
    reference.close()


def test_make_vec_builds_the_batch_from_the_vector_entry_point() -> None:
    from roboctl.learning.registration import register_environments

    register_environments()
    env_id = "roboctl/ResidualTrack-v1"
    config = dataclasses.replace(ENVIRONMENTS[env_id], **SHORT)
    env = gym.make_vec(env_id, 3, vectorization_mode="vector_entry_point", config=config)
    assert isinstance(env, BatchedManipulatorEnv)
    assert env.num_envs == 3
    assert env.config == config
    observations, _ = env.reset(seed=0)
    assert observations.shape == (3, env.interface.observation_size)
    env.close()
    # Gymnasium's default mode is the vector entry point once one is registered; the
    # registered default config reaches the batch too.
    default = gym.make_vec(env_id, 2)
    assert isinstance(default, BatchedManipulatorEnv)
    assert default.config == ENVIRONMENTS[env_id]
    default.close()
    sync = gym.make_vec(env_id, 2, vectorization_mode="sync")
    assert isinstance(sync, gym.vector.SyncVectorEnv)
    sync.close()


def test_make_vector_env_backends() -> None:
    import roboctl.learning.registration as registration
    from roboctl.learning.env_backend import EnvBackend

    env_id = "roboctl/Track-v1"
    config = CONFIGS["track_perturbed"]
    batch = registration.make_vector_env(env_id, 2, config=config, backend=EnvBackend.CPU_BATCH)
    assert isinstance(batch, BatchedManipulatorEnv)
    assert batch.config == config
    batch.close()
    single = registration.make_vector_env(env_id, 2, config=config)
    assert isinstance(single, gym.vector.SyncVectorEnv)
    single.close()
    with pytest.raises(TypeError, match="CPU_BATCH"):
        registration.make_vector_env(env_id, 2, backend="cpu")  # type: ignore[arg-type]


def test_the_stacked_references_equal_each_trajectorys_own_samples_bit_for_bit() -> None:
    from roboctl.batch.vector_env import _SinusoidRows
    from roboctl.trajectories.setpoint import Setpoint
    from roboctl.trajectories.sinusoid import SinusoidTrajectory

    rng = np.random.default_rng(3)
    n = 7
    trajectories = [
        SinusoidTrajectory(
            rng.uniform(-1, 1, n),
            rng.uniform(0, 0.3, n),
            rng.uniform(0, 2, n),
            rng.uniform(-3, 3, n),
        )
        for _ in range(4)
    ] + [Setpoint(rng.uniform(-1, 1, n))]
    rows = _SinusoidRows(len(trajectories), Setpoint(np.zeros(n)))
    for i, trajectory in enumerate(trajectories):
        rows.set(i, trajectory)
    ticks = rng.integers(0, 5000, len(trajectories))
    batch = rows.sample(ticks / 1000.0)
    for i, (trajectory, tick) in enumerate(zip(trajectories, ticks.tolist(), strict=True)):
        single = trajectory.sample(tick / 1000.0)
        # The same element-wise operations on the same floats: equal, not merely close.
        np.testing.assert_array_equal(batch.q[i], single.q)
        np.testing.assert_array_equal(batch.v[i], single.v)
        np.testing.assert_array_equal(batch.a[i], single.a)
