"""The learning environments: Gymnasium and stable-baselines3 conformance, seeding, reward,
termination, vectorisation, domain randomisation and the actuation-delay wrapper."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gymnasium_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from roboctl.controllers import PDGains, PDGravityController
from roboctl.errors import UnknownName
from roboctl.learning import (
    ENVIRONMENTS,
    ActionMode,
    DomainRandomization,
    EnvConfig,
    ManipulatorEnv,
    PlantParameters,
    TaskKind,
    env_config,
    make_env,
    make_vector_env,
)
from roboctl.learning.manipulator_env import REWARD_TIME_UNIT
from roboctl.models import load_robot
from roboctl.plants import RigidBodyPlant
from roboctl.plants.delayed_plant import DelayedPlant, DelayStart
from roboctl.types import RobotState

#: Every registered id, plus the panda and the computed-torque residual variants.
CONFIGS = {
    **{env_id: (env_id, None) for env_id in ENVIRONMENTS},
    "panda-reach": ("roboctl/Reach-v1", env_config("roboctl/Reach-v1", robot="panda")),
    "residual-computed-torque": (
        "roboctl/ResidualTrack-v1",
        dataclasses.replace(
            ENVIRONMENTS["roboctl/ResidualTrack-v1"],
            action_mode=ActionMode.RESIDUAL_COMPUTED_TORQUE,
        ),
    ),
}


def rollout(env: gym.Env, seed: int, steps: int) -> list[tuple]:
    """Observations, rewards and flags of ``steps`` seeded random actions."""
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, *env.action_space.shape))
    observation, _ = env.reset(seed=seed)
    trace = [(observation.copy(), 0.0, False, False)]
    for action in actions.astype(np.float32):
        observation, reward, terminated, truncated, _ = env.step(action)
        trace.append((observation.copy(), reward, terminated, truncated))
        if terminated or truncated:
            observation, _ = env.reset()
    return trace


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_environment_passes_gymnasium_and_sb3_checkers(name):
    env_id, config = CONFIGS[name]
    env = make_env(env_id, config)
    # Any checker warning (bounds, dtypes, seeding, determinism) fails the test.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gymnasium_check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)


@pytest.mark.parametrize("env_id", sorted(ENVIRONMENTS))
def test_same_seed_gives_the_same_episode_and_another_seed_does_not(env_id):
    first = rollout(make_env(env_id), seed=7, steps=60)
    second = rollout(make_env(env_id), seed=7, steps=60)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:] == b[1:]
    other = rollout(make_env(env_id), seed=8, steps=60)
    assert not np.array_equal(first[0][0], other[0][0])


def test_gymnasium_make_builds_every_id_with_its_registered_config():
    for env_id, config in ENVIRONMENTS.items():
        env = gym.make(env_id)
        assert isinstance(env.unwrapped, ManipulatorEnv)
        assert env.unwrapped.config == config


def test_vector_env_copies_match_single_envs_seeded_consecutively():
    vector = make_vector_env("roboctl/Track-v1", 3)
    observations, _ = vector.reset(seed=11)
    assert observations.shape == (3, 12)
    actions = np.full((3, 2), 0.1, dtype=np.float32)
    stepped, rewards, *_ = vector.step(actions)
    for i in range(3):
        single = make_env("roboctl/Track-v1")
        observation, _ = single.reset(seed=11 + i)
        np.testing.assert_array_equal(observations[i], observation)
        observation, reward, *_ = single.step(actions[i])
        np.testing.assert_array_equal(stepped[i], observation)
        assert rewards[i] == reward


def test_reward_is_minus_the_normalised_cost_integrated_over_the_step():
    env = ManipulatorEnv(env_config("roboctl/Track-v1"))
    env.reset(seed=3)
    action = np.array([0.3, -0.2], dtype=np.float32)
    _, reward, terminated, _, _ = env.step(action)
    assert not terminated
    config = env.config
    truth = env.plant.ground_truth()
    e = env._trajectory.sample(config.control_period).q - truth.q
    u = action.astype(float)
    expected = -(np.sum((e / config.error_scale) ** 2) + config.torque_weight * u @ u)
    # Same float64 operations up to summation order: rounding only.
    assert reward == pytest.approx(expected * config.control_period / REWARD_TIME_UNIT, rel=1e-12)


def test_failure_terminates_and_charges_the_rest_of_the_episode():
    # A reach target farther than max_error fails on the first step.
    config = dataclasses.replace(env_config("roboctl/Reach-v1"), max_error=1e-3)
    env = ManipulatorEnv(config)
    env.reset(seed=0)
    _, reward, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
    assert terminated
    assert not truncated
    remaining = config.episode_duration - config.control_period
    worst_rate = 2 * (config.max_error / config.error_scale) ** 2 + 2 * config.torque_weight
    assert reward <= -worst_rate * remaining / REWARD_TIME_UNIT


def test_episode_is_truncated_at_its_duration():
    config = dataclasses.replace(ENVIRONMENTS["roboctl/ResidualTrack-v1"], episode_duration=0.1)
    env = ManipulatorEnv(config)
    env.reset(seed=0)
    flags = [env.step(np.zeros(2, dtype=np.float32))[2:4] for _ in range(10)]
    # PD + gravity tracks within max_error: nine running steps, then the time limit.
    assert flags == [(False, False)] * 9 + [(False, True)]


def test_zero_residual_is_exactly_the_base_controller():
    env = ManipulatorEnv(ENVIRONMENTS["roboctl/ResidualTrack-v1"])
    env.reset(seed=5)
    model = load_robot("planar2")
    base = PDGravityController(model, PDGains.critically_damped(model, natural_frequency=20.0))
    state, ref = env._state, env._ref
    _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    np.testing.assert_array_equal(info["tau"], base.compute(state, ref).tau)


def test_unknown_payload_lives_on_the_plant_only():
    config = dataclasses.replace(
        ENVIRONMENTS["roboctl/ResidualTrack-v1"], plant=PlantParameters(payload_mass=2.0)
    )
    env = ManipulatorEnv(config)
    q = env.model.home
    # 2 kg at the tool, 1 m from joint 2: M22 grows by m l² = 2 kg·m² on the plant side.
    assert plant_mass_matrix(env.plant, q)[1, 1] - env.model.mass_matrix(q)[1, 1] == (
        pytest.approx(2.0, rel=1e-9)
    )
    assert env.interface.model is env.model


def plant_mass_matrix(plant, q: np.ndarray) -> np.ndarray:
    """The mass matrix [kg·m²] the plant integrates at ``q``, probed through its steps.

    From rest, one semi-implicit Euler step under ``τ`` gives ``v₁ = Δt M⁻¹(τ − g(q))``,
    affine in ``τ``: unit torques on each joint give the columns of ``M⁻¹`` up to rounding
    (~1e-14 relative here), far inside the 1e-9 the caller asks for.
    """
    n = q.size
    plant.reset(q)
    at_rest = plant.step(np.zeros(n)).v
    columns = []
    for j in range(n):
        plant.reset(q)
        columns.append((plant.step(np.eye(n)[j]).v - at_rest) / plant.timestep)
    return np.linalg.inv(np.column_stack(columns))


def test_domain_randomization_is_seeded_and_stays_in_its_ranges():
    randomization = DomainRandomization()
    draws = [randomization.sample(np.random.default_rng(s)) for s in range(50)]
    assert randomization.sample(np.random.default_rng(3)) == draws[3]
    for field in ("mass_scale", "payload_mass", "viscous_friction", "coulomb_friction"):
        low, high = getattr(randomization, field)
        values = [getattr(d, field) for d in draws]
        assert all(low <= v <= high for v in values)
        assert len(set(values)) == len(values)  # continuous draws never repeat
    assert {d.delay_ticks for d in draws} == {0, 1}


def test_randomized_environment_draws_a_new_plant_each_episode():
    env = make_env("roboctl/RandomizedTrack-v1").unwrapped
    env.reset(seed=1)
    first = env.plant_parameters
    env.reset()
    assert env.plant_parameters != first
    env.reset(seed=1)
    assert env.plant_parameters == first


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_delayed_actuation_applies_each_command_delay_ticks_later(delay):
    plant = DelayedPlant(RigidBodyPlant(load_robot("planar2")), delay, start=DelayStart.ZERO_TORQUE)
    plant.reset(np.zeros(2))
    commands = [np.array([k + 1.0, -(k + 1.0)]) for k in range(6)]
    applied = [plant.step(tau).tau_applied for tau in commands]
    for k, tau in enumerate(applied):
        expected = commands[k - delay] if k >= delay else np.zeros(2)
        np.testing.assert_array_equal(tau, expected)
    plant.reset(np.zeros(2))  # reset drops the commands in flight
    first_after_reset = plant.step(np.ones(2)).tau_applied
    np.testing.assert_array_equal(first_after_reset, np.ones(2) if delay == 0 else np.zeros(2))


def test_env_config_survives_a_json_round_trip():
    config = dataclasses.replace(
        ENVIRONMENTS["roboctl/RandomizedTrack-v1"],
        action_mode=ActionMode.RESIDUAL_COMPUTED_TORQUE,
        plant=PlantParameters(payload_mass=1.5, delay_ticks=2),
        torque_scale=(10.0, 5.0),
    )
    assert EnvConfig.from_json(config.to_json()) == config


def test_bad_arguments_give_one_line_errors():
    cases = [
        (UnknownName, lambda: env_config("roboctl/Reech-v1"), "unknown environment 'roboctl/Re"),
        (UnknownName, lambda: EnvConfig(robot="pnda"), "unknown robot 'pnda'"),
        (ValueError, lambda: EnvConfig(control_period=0.0105), "not a multiple"),
        (TypeError, lambda: EnvConfig(task="reach"), "TaskKind member"),
        (ValueError, lambda: ManipulatorEnv(render_mode="human"), "does not render"),
        (ValueError, lambda: PlantParameters(payload_mass=-1.0), "payload_mass"),
        (ValueError, lambda: DomainRandomization(mass_scale=(1.2, 0.8)), "low <= high"),
        (ValueError, lambda: DelayedPlant(RigidBodyPlant(load_robot("planar2")), -1),
         "delay_ticks"),
        (ValueError, lambda: EnvConfig.from_json("{}"), "EnvConfig.to_json"),
    ]  # fmt: skip
    for error, call, fragment in cases:
        with pytest.raises(error, match=fragment) as info:
            call()
        assert "\n" not in str(info.value)


def test_reset_rejects_a_state_of_the_wrong_length():
    env = ManipulatorEnv()
    with pytest.raises(ValueError, match="shape"):
        env.interface.reset(RobotState(t=0.0, q=np.zeros(3), v=np.zeros(3)))


def test_import_roboctl_does_not_import_the_rl_extra():
    code = "import sys, roboctl; print(any(m in sys.modules for m in ('gymnasium', 'torch')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_missing_extra_is_one_line_naming_it():
    # sys.modules[name] = None makes `import name` raise ImportError, as if not installed.
    # (gymnasium, not torch: SciPy inspects sys.modules['torch'] and would trip over None.)
    code = (
        "import sys; sys.modules['gymnasium'] = None\n"
        "import roboctl.learning  # identification needs no extra: this import works\n"
        "try:\n    roboctl.learning.train\nexcept ImportError as e:\n    print(e)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    # stable-baselines3 imports gymnasium, so it is reported missing too.
    assert out.stdout == (
        "roboctl.learning needs gymnasium, stable_baselines3; "
        "install the rl extra: pip install 'roboctl[rl]'\n"
    )


def test_tasks_are_drawn_as_documented():
    reach = ManipulatorEnv(env_config("roboctl/Reach-v1"))
    reach.reset(seed=2)
    ref = reach._ref
    assert np.abs(ref.q - reach.model.home).max() <= reach.config.reach_radius
    np.testing.assert_array_equal(ref.v, 0.0)
    track = ManipulatorEnv(env_config("roboctl/Track-v1"))
    track.reset(seed=2)
    start = track.plant.ground_truth()
    # Tracking starts on the reference: zero error in position and velocity.
    np.testing.assert_array_equal(start.q, track._ref.q)
    np.testing.assert_array_equal(start.v, track._ref.v)
    assert track.config.task is TaskKind.TRACK
