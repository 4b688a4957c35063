"""PolicyController: conformance with the Controller protocol, the runtime, and its NumPy
actor against stable-baselines3's own prediction."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3 import PPO, SAC

from roboctl.learning import (
    ENVIRONMENTS,
    Algorithm,
    PolicyController,
    PolicyInterface,
    make_env,
    train,
)
from roboctl.learning.numpy_actor import NumpyActor
from roboctl.learning.policy_file import PolicyCodeRefused, PolicyFileError
from roboctl.models import load_robot, robot_description
from roboctl.runtime import simulate
from roboctl.trajectories import SinusoidTrajectory

from ..controllers.test_conformance import check_controller


@pytest.fixture(scope="module", params=["roboctl/Track-v1", "roboctl/ResidualTrack-v1"])
def trained(request, tmp_path_factory):
    """A policy trained for a few hundred steps (enough to move every weight)."""
    out = tmp_path_factory.mktemp("policy")
    train(Algorithm.SAC, request.param, 300, out, seed=0, eval_every=0)
    return out


def test_policy_controller_conforms(trained, rng):
    controller = PolicyController.load(trained)
    check_controller(controller, load_robot("planar2"), rng)


def test_policy_controller_runs_in_simulate(trained):
    controller = PolicyController.load(trained)
    model = load_robot("planar2")
    reference = SinusoidTrajectory(model.home, 0.2, 0.5)
    plant = controller.config.plant.build(robot_description("planar2"), model)
    log = simulate(
        plant, controller, reference, duration=0.5, control_period=controller.control_period
    )
    assert log.steps == 50
    assert np.isfinite(log.tau).all()
    assert log.metadata["controller"] == "PolicyController"


def test_train_writes_data_that_acts_as_the_trained_archive(trained, rng):
    # What `roboctl run` loads (policy.json + policy.npz, no torch) against what
    # stable-baselines3 itself restores from the archive train also wrote.
    assert {"policy.json", "policy.npz", "policy.zip"} <= {p.name for p in trained.iterdir()}
    data = PolicyController.load(trained)
    archive = PolicyController.load(trained / "policy.zip", trust_policy_code=True)
    assert data.config == archive.config
    for _ in range(10):
        observation = rng.uniform(-3, 3, 12).astype(np.float32)
        # Both are the same float64 NumPy network on the same weights: bit for bit equal.
        np.testing.assert_array_equal(data.actor(observation), archive.actor(observation))


def test_load_refuses_a_missing_policy_and_an_untrusted_archive(trained, tmp_path):
    with pytest.raises(PolicyFileError, match=r"no policy\.json in"):
        PolicyController.load(tmp_path)
    with pytest.raises(PolicyCodeRefused, match="--trust-policy-code"):
        PolicyController.load(trained / "policy.zip")


@pytest.mark.parametrize("algorithm", list(Algorithm))
def test_numpy_actor_matches_stable_baselines3_prediction(algorithm, rng):
    env = make_env("roboctl/Track-v1")
    cls = SAC if algorithm is Algorithm.SAC else PPO
    model = cls("MlpPolicy", env, seed=3, device="cpu")
    actor = NumpyActor.from_model(model, algorithm)
    for _ in range(20):
        observation = rng.uniform(-3, 3, 12).astype(np.float32)
        expected, _ = model.predict(observation, deterministic=True)
        # float64 NumPy against float32 torch: agreement to float32 rounding through the net.
        np.testing.assert_allclose(actor(observation), expected, atol=1e-5)


def test_residual_policy_with_zero_output_is_its_base_controller(rng):
    config = ENVIRONMENTS["roboctl/ResidualTrack-v1"]
    model = load_robot("planar2")
    interface = PolicyInterface(config, model)
    controller = PolicyController(lambda observation: np.zeros(2), interface)
    assert interface.base is not None
    from roboctl.types import JointReference, RobotState

    state = RobotState(t=0.0, q=model.home + 0.1, v=np.array([0.2, -0.1]))
    ref = JointReference(t=0.0, q=model.home, v=np.zeros(2), a=np.ones(2))
    controller.reset(state)
    np.testing.assert_array_equal(
        controller.compute(state, ref).tau, interface.base.compute(state, ref).tau
    )
