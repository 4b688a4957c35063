"""Training: it writes a loadable policy, it learns, residual RL beats its base law under an
unknown payload, and the sim-to-real comparison runs end to end."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from stable_baselines3 import PPO

from roboctl.controllers import PDGains, PDGravityController
from roboctl.learning import (
    Algorithm,
    PlantParameters,
    PolicyController,
    PolicyInterface,
    compare_domain_randomization,
    env_config,
    evaluate_policy,
    make_env,
    train,
)
from roboctl.learning.numpy_actor import NumpyActor
from roboctl.models import load_robot


def test_train_writes_policy_metadata_and_evaluations(tmp_path):
    result = train(Algorithm.SAC, "roboctl/Reach-v1", 200, tmp_path, seed=1, eval_every=100)
    for path in (result.policy_path, result.best_policy_path, result.metadata_path):
        assert path is not None
        assert path.is_file()
    assert (tmp_path / "evaluations.npz").is_file()
    metadata = json.loads(result.metadata_path.read_text())
    assert metadata["algorithm"] == "sac"
    assert metadata["env_id"] == "roboctl/Reach-v1"
    assert np.isfinite(result.last_eval_mean_reward)


def test_train_refuses_a_backend_it_cannot_run_before_any_work(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(TypeError, match="CPU_BATCH"):
        train(Algorithm.PPO, "roboctl/Track-v1", 100, out, backend="cpu")
    assert not out.exists()


@pytest.mark.slow
def test_short_ppo_training_halves_the_tracking_error_of_the_untrained_policy(tmp_path):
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
    result = train(Algorithm.PPO, env_id, 12_000, tmp_path, seed=0, eval_every=0)
    after = evaluate_policy(PolicyController.load(result.out_dir), config, config.plant, episodes=4)
    # Same four held-out tasks (same evaluation seed). The untrained policy drives the arm
    # off the reference (errors of radians); 12k PPO steps learn a tracking law. Half is a
    # wide margin: at this budget the trained error is several times smaller.
    assert after.rms_joint_error_rad < 0.5 * before.rms_joint_error_rad


@pytest.mark.slow
def test_residual_sac_beats_pd_gravity_under_an_unknown_2kg_payload(tmp_path):
    env_id = "roboctl/ResidualTrack-v1"
    payload = PlantParameters(payload_mass=2.0)  # on the plant only: the model does not know it
    config = dataclasses.replace(env_config(env_id), plant=payload)
    model = load_robot("planar2")
    pd = PDGravityController(model, PDGains.critically_damped(model, natural_frequency=20.0))
    baseline = evaluate_policy(pd, config, payload, episodes=4)
    result = train(Algorithm.SAC, env_id, 3000, tmp_path, seed=0, config=config, eval_every=0)
    residual = evaluate_policy(PolicyController.load(result.out_dir), config, payload, episodes=4)
    # Same runtime, metrics and held-out tasks for both. The residual starts as exactly
    # PD + gravity (zeroed action head), so any learning shows as a lower error; 5 % is a
    # margin well above run-to-run noise of the deterministic evaluation (zero).
    assert residual.rms_joint_error_rad < 0.95 * baseline.rms_joint_error_rad


def test_sim_to_real_comparison_reports_both_policies_on_both_plants(tmp_path):
    comparison = compare_domain_randomization(
        "roboctl/Track-v1", 200, tmp_path, episodes=1, eval_every=0
    )
    for evaluation in comparison[1:]:
        assert np.isfinite(evaluation.rms_joint_error_rad)
        assert len(evaluation.metrics) == 1
    assert comparison.real_plant != PlantParameters()
    rows = comparison.rows()
    assert [r[0] for r in rows] == ["trained on nominal plant", "trained with randomisation"]
    metadata = json.loads((tmp_path / "randomized" / "policy.json").read_text())
    assert metadata["config"]["randomization"] is not None
