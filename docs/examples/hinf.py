"""H∞ outer loop against computed torque of the same bandwidth, under an unknown payload."""

from roboctl import MujocoPlant, Payload, QuinticTrajectory, RunLog, robot_description, simulate
from roboctl.controllers import (
    ComputedTorqueController,
    HInfinityController,
    HInfinityDesign,
    PDGains,
)

PLOTS = ("joint_error",)


def run() -> dict[str, RunLog]:
    description = robot_description("panda")
    model = description.build_model()
    reference = QuinticTrajectory(model.home, model.home + 0.2, duration=1.0)
    design = HInfinityDesign.defaults(model, bandwidth=20.0)  # ωb = 20 rad/s
    laws = {
        "H∞ (PD inner loop + K(s))": lambda: HInfinityController(
            model, design, control_period=1e-3
        ),
        "computed torque, ω = 20 rad/s": lambda: ComputedTorqueController(
            model, PDGains.from_natural_frequency(20.0)
        ),
    }
    runs = {}
    for label, build in laws.items():
        plant = MujocoPlant(description, friction=description.friction, payload=Payload(mass=2.0))
        runs[label] = simulate(plant, build(), reference, duration=2.0)
    return runs


if __name__ == "__main__":
    for label, log in run().items():
        print(label, f"max error {abs(log.joint_error).max():.1e} rad")
