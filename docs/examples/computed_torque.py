"""Computed torque against PD + gravity at the same bandwidth, on a fast move."""

from roboctl import (
    PDGains,
    PDGravityController,
    QuinticTrajectory,
    RigidBodyPlant,
    RunLog,
    load_robot,
    simulate,
)
from roboctl.controllers import ComputedTorqueController

PLOTS = ("joint_error", "torque")


def run() -> dict[str, RunLog]:
    model = load_robot("panda")
    reference = QuinticTrajectory(model.home, model.home + 0.5, duration=0.8)
    laws = {
        "computed torque": ComputedTorqueController(model, PDGains.from_natural_frequency(20.0)),
        "PD + gravity": PDGravityController(
            model, PDGains.critically_damped(model, natural_frequency=20.0)
        ),
    }
    # The exact rigid-body plant: computed torque's error then obeys ë + Kd ė + Kp e = 0.
    return {
        label: simulate(RigidBodyPlant(model), law, reference, duration=1.5)
        for label, law in laws.items()
    }


if __name__ == "__main__":
    for label, log in run().items():
        print(label, f"max error {abs(log.joint_error).max():.1e} rad")
