"""Iterative learning control on the Panda with 20 % heavier links: six trials of one move."""

from roboctl import (
    MujocoPlant,
    PDGains,
    PDGravityController,
    QuinticTrajectory,
    RunLog,
    robot_description,
)
from roboctl.controllers.joint.ilc_update import IterativeLearningUpdate
from roboctl.runtime.trials import run_trials

PLOTS = ("trials", "joint_error")


def run() -> dict[str, RunLog]:
    description = robot_description("panda")
    model = description.build_model()
    gains = PDGains.critically_damped(model, natural_frequency=20.0)
    update = IterativeLearningUpdate.matched_to_pd(
        gains, natural_frequency=20.0, control_period=1e-3
    )
    plant = MujocoPlant(description, friction=description.friction, mass_scale=1.2)
    result = run_trials(
        plant,
        PDGravityController(model, gains),
        QuinticTrajectory(model.home, model.home + 0.2, duration=1.0),
        update,
        trials=6,
        duration=1.5,
    )
    return {f"trial {k + 1}": log for k, log in enumerate(result.logs)}


if __name__ == "__main__":
    for label, log in run().items():
        print(label, f"max error {abs(log.joint_error).max():.1e} rad")
