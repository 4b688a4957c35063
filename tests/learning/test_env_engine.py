"""The Gymnasium step is a mode of the engine, not a loop of its own: an episode of the
environment and a plain run of the engine (``MultiRateExecutor.run``) with the same servo layer
replaying the episode's actions on a fresh plant are the same loop — tick for tick, bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from roboctl.learning import (
    ENVIRONMENTS,
    HeldActionLayer,
    ManipulatorEnv,
    PlantParameters,
    PolicyInterface,
)
from roboctl.models import robot_description
from roboctl.runtime.executor import LayerRole, MultiRateExecutor, ScheduledLayer, TrajectoryLayer
from roboctl.types import JointReference, RobotState, TorqueCommand

#: Whole torques, a residual on PD + gravity, that residual on a plant with everything a
#: plant can add (payload, friction, a tick of delay, sensor noise), and a randomised plant.
CONFIGS = {
    "torque": ENVIRONMENTS["roboctl/Track-v1"],
    "residual": ENVIRONMENTS["roboctl/ResidualTrack-v1"],
    "residual-perturbed-plant": dataclasses.replace(
        ENVIRONMENTS["roboctl/ResidualTrack-v1"],
        plant=PlantParameters(
            mass_scale=1.1,
            payload_mass=1.0,
            viscous_friction=0.3,
            coulomb_friction=0.3,
            delay_ticks=1,
            position_noise_std=5e-4,
            velocity_noise_std=5e-3,
            noise_seed=11,
        ),
    ),
    "randomized": ENVIRONMENTS["roboctl/RandomizedTrack-v1"],
}


class ReplayedActions:
    """A servo layer that holds the ``k``-th recorded action at tick ``k`` on the
    environment's own servo layer (which then computes the torque, as in a step)."""

    def __init__(self, layer: HeldActionLayer, actions: np.ndarray) -> None:
        self.layer = layer
        self.actions = actions
        self.dof = layer.dof
        self.requires = layer.requires
        self.tick = 0

    def reset(self, state: RobotState) -> None:
        self.layer.reset(state)
        self.tick = 0

    def update(self, t: float, state: RobotState, upstream: JointReference) -> TorqueCommand:
        self.layer.hold(self.actions[self.tick])
        self.tick += 1
        return self.layer.update(t, state, upstream)


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_gym_episode_is_an_engine_run_replaying_its_actions(name):
    config = CONFIGS[name]
    steps = config.steps_per_episode
    env = ManipulatorEnv(config)
    first_observation, _ = env.reset(seed=4)
    start = env.plant.ground_truth()
    trajectory = env._trajectory
    # Beyond ±1 on purpose: the clipping is part of the step.
    actions = np.random.default_rng(4).uniform(-1.2, 1.2, (steps, env.model.dof))
    actions = actions.astype(np.float32)
    observations, measured, truths, torques = [], [], [], []
    for action in actions:
        # Stepped past a termination too: the loop is the same whatever the episode's outcome.
        observation, _, _, _, info = env.step(action)
        observations.append(observation)
        measured.append((env._state.q, env._state.v))
        truth = env.plant.ground_truth()
        truths.append((truth.q, truth.v))
        torques.append(info["tau"])

    model = env.model
    plant = env.plant_parameters.build(
        robot_description(config.robot), model, timestep=config.plant_timestep
    )
    interface = PolicyInterface(config, model)
    rate = 1.0 / config.control_period
    engine = MultiRateExecutor(
        plant,
        [
            ScheduledLayer(LayerRole.MOTION, TrajectoryLayer(trajectory), rate),
            ScheduledLayer(
                LayerRole.SERVO, ReplayedActions(HeldActionLayer(interface), actions), rate
            ),
        ],
    )
    log = engine.run(config.episode_duration, q0=start.q, v0=start.v).log
    assert log is not None
    assert log.steps == steps

    # Row k of the log is tick k before the plant steps: the state after env step k is row
    # k + 1 (the last one is the plant's final state). Identical: exact equality throughout.
    final = plant.ground_truth()
    np.testing.assert_array_equal(np.array([q for q, _ in truths]), [*log.q[1:], final.q])
    np.testing.assert_array_equal(np.array([v for _, v in truths]), [*log.v[1:], final.v])
    np.testing.assert_array_equal(np.array([q for q, _ in measured[:-1]]), log.q_measured[1:])
    np.testing.assert_array_equal(np.array([v for _, v in measured[:-1]]), log.v_measured[1:])
    np.testing.assert_array_equal(np.array(torques), log.tau)
    # The observations are what the policy saw: the logged measurement and reference.
    for k, observation in enumerate([first_observation, *observations[:-1]]):
        state = RobotState(log.t[k], log.q_measured[k], log.v_measured[k])
        ref = JointReference(log.t[k], log.q_ref[k], log.v_ref[k], log.a_ref[k])
        np.testing.assert_array_equal(observation, interface.observe(state, ref))
