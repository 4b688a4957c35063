"""PPO on the CPU batch: train() on BatchedVecEnv learns, records the physics it trained on,
and the pieces it runs on (batched actor, batched observation) equal their single forms."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from stable_baselines3 import PPO

from roboctl.experiments.scenario import PlantKind
from roboctl.learning import (
    Algorithm,
    PolicyController,
    PolicyInterface,
    env_config,
    evaluate_policy,
    make_env,
    train,
)
from roboctl.learning.env_backend import EnvBackend
from roboctl.learning.env_config import EnvConfig
from roboctl.learning.numpy_actor import NumpyActor
from roboctl.learning.plant_parameters import PlantParameters
from roboctl.models import load_robot
from roboctl.types import JointReference, RobotState


def test_numpy_actor_takes_a_batch_of_observations() -> None:
    rng = np.random.default_rng(0)
    sizes = (12, 16, 16, 2)
    weights = [rng.normal(size=(o, i)) for i, o in itertools.pairwise(sizes)]
    biases = [rng.normal(size=o) for o in sizes[1:]]
    rows = rng.normal(size=(9, sizes[0]))
    for squash in (True, False):
        actor = NumpyActor(weights, biases, ["Tanh", "ReLU"], squash=squash)
        batch = actor(rows)
        assert batch.shape == (9, 2)
        # One matrix product for all rows against one matrix-vector product per row: the
        # same sums in a different order, so equal to a few ulps of O(1) values.
        np.testing.assert_allclose(batch, [actor(r) for r in rows], rtol=0, atol=1e-12)


def test_observe_batch_is_observe_row_by_row() -> None:
    config = EnvConfig(robot="panda")
    model = load_robot("panda")
    interface = PolicyInterface(config, model)
    rng = np.random.default_rng(1)
    N, n = 6, model.dof
    q, v, q_ref, v_ref, a_ref = (rng.normal(scale=s, size=(N, n)) for s in (1, 5, 1, 5, 50))
    batch = interface.observe_batch(q, v, q_ref, v_ref, a_ref)
    assert batch.dtype == np.float32
    assert batch.shape == (N, interface.observation_size)
    for i in range(N):
        single = interface.observe(
            RobotState(t=0.0, q=q[i], v=v[i]), JointReference(0.0, q_ref[i], v_ref[i], a_ref[i])
        )
        # The same float64 operations per entry, then the same float32 rounding: bit-equal
        # (the large scales above drive entries into the ±10 clip as well).
        np.testing.assert_array_equal(batch[i], single)
    assert (np.abs(batch) == 10.0).any()


def test_plant_kind_picks_the_single_environment_physics_and_round_trips() -> None:
    from roboctl.models.builtin import robot_description
    from roboctl.plants.mujoco_plant import MujocoPlant
    from roboctl.plants.rigid_body_plant import RigidBodyPlant

    model = load_robot("planar2")
    description = robot_description("planar2")
    parameters = PlantParameters(payload_mass=0.5)
    assert isinstance(parameters.build(description, model), RigidBodyPlant)  # the default
    assert isinstance(parameters.build(description, model, kind=PlantKind.MUJOCO), MujocoPlant)
    config = EnvConfig(plant_kind=PlantKind.MUJOCO)
    assert EnvConfig.from_json(config.to_json()) == config
    legacy = json.loads(EnvConfig().to_json())
    del legacy["plant_kind"]  # a policy saved before the field existed: a rigid-body run
    assert EnvConfig.from_json(json.dumps(legacy)).plant_kind is PlantKind.RIGID_BODY
    with pytest.raises(TypeError, match="PlantKind member"):
        EnvConfig(plant_kind="mujoco")  # type: ignore[arg-type]


def test_cpu_batch_training_records_mujoco_physics(tmp_path) -> None:
    result = train(
        Algorithm.PPO,
        "roboctl/Track-v1",
        64,
        tmp_path,
        seed=0,
        n_envs=4,
        backend=EnvBackend.CPU_BATCH,
        eval_every=32,
        eval_episodes=1,
    )
    metadata = json.loads(result.metadata_path.read_text())
    assert metadata["config"]["plant_kind"] == PlantKind.MUJOCO.value
    assert np.isfinite(result.last_eval_mean_reward)
    controller = PolicyController.load(result.out_dir)
    assert controller.interface.config.plant_kind is PlantKind.MUJOCO


@pytest.mark.slow
def test_short_ppo_on_the_cpu_batch_halves_the_tracking_error_of_the_untrained_policy(
    tmp_path,
) -> None:
    # The single-environment test's task, budget, evaluation and margin
    # (tests/learning/test_training.py), trained on 8 batched MuJoCo copies instead.
    env_id = "roboctl/Track-v1"
    config = env_config(env_id)
    model = load_robot("planar2")
    untrained = PPO(
        "MlpPolicy",
        make_env(env_id),
        seed=0,
        policy_kwargs={"net_arch": {"pi": [64, 64], "vf": [64, 64]}},
    )
    before = evaluate_policy(
        PolicyController(
            NumpyActor.from_model(untrained, Algorithm.PPO), PolicyInterface(config, model)
        ),
        config,
        config.plant,
        episodes=4,
    )
    result = train(
        Algorithm.PPO,
        env_id,
        12_000,
        tmp_path,
        seed=0,
        n_envs=8,
        backend=EnvBackend.CPU_BATCH,
        eval_every=0,
    )
    after = evaluate_policy(PolicyController.load(result.out_dir), config, config.plant, episodes=4)
    # Same four held-out tasks for both. The untrained policy drives the arm off the
    # reference (errors of radians); 12k PPO steps on the batch learn a tracking law (the
    # evaluation's rigid-body plant and the batch's MuJoCo plant are the same planar arm to
    # the Pinocchio-MuJoCo cross-check tolerance, far below the errors compared here).
    assert after.rms_joint_error_rad < 0.5 * before.rms_joint_error_rad
