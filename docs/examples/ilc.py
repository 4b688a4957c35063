"""Iterative learning control on the Panda with 20 % heavier links: six trials of one move."""

import numpy as np

from roboctl import (
    MujocoPlant,
    PDGains,
    PDGravityController,
    QuinticTrajectory,
    RunLog,
    robot_description,
)
from roboctl.controllers.joint.ilc import LearnedFeedforwardController
from roboctl.controllers.joint.ilc_update import IterativeLearningUpdate
from roboctl.runtime import control_loop, run_trials

PLOTS = ("trials", "joint_error")
PERIOD = 1e-3  # [s]


def run() -> dict[str, RunLog]:
    description = robot_description("panda")
    model = description.build_model()
    gains = PDGains.critically_damped(model, natural_frequency=20.0)
    update = IterativeLearningUpdate.matched_to_pd(
        gains, natural_frequency=20.0, control_period=PERIOD
    )
    plant = MujocoPlant(description, friction=description.friction, mass_scale=1.2)
    # PD + gravity plus a feed-forward table (empty before the first trial): the table is
    # what the trials learn.
    learner = LearnedFeedforwardController(
        PDGravityController(model, gains), np.zeros((1, model.dof)), PERIOD
    )
    reference = QuinticTrajectory(model.home, model.home + 0.2, duration=1.0)
    engine = control_loop(plant, learner, reference, control_period=PERIOD)
    result = run_trials(engine, learner, update, trials=6, duration=1.5, q0=model.home)
    return {f"trial {k + 1}": log for k, log in enumerate(result.logs)}


if __name__ == "__main__":
    for label, log in run().items():
        print(label, f"max error {abs(log.joint_error).max():.1e} rad")
