"""PD + gravity on the Panda, with and without compensating Gaz et al.'s joint friction."""

from roboctl import (
    MujocoPlant,
    PDGains,
    PDGravityController,
    QuinticTrajectory,
    RunLog,
    robot_description,
    simulate,
)

PLOTS = ("joint_error",)


def run() -> dict[str, RunLog]:
    description = robot_description("panda")
    model = description.build_model()  # what the controller believes
    gains = PDGains.critically_damped(model, natural_frequency=20.0)
    reference = QuinticTrajectory(model.home, model.home + 0.2, duration=1.0)
    runs = {}
    for label, friction in (("PD + g", None), ("PD + g + friction", description.friction)):
        plant = MujocoPlant(description, friction=description.friction)  # the robot as it is
        controller = PDGravityController(model, gains, friction=friction)
        runs[label] = simulate(plant, controller, reference, duration=2.0)
    return runs


if __name__ == "__main__":
    for label, log in run().items():
        print(label, f"max error {abs(log.joint_error).max():.1e} rad")
