"""Joint impedance: a soft and a stiff arm following the same move."""

from roboctl import MujocoPlant, QuinticTrajectory, RunLog, robot_description, simulate
from roboctl.controllers.joint.joint_impedance import (
    JointImpedanceController,
    JointImpedanceGains,
)

PLOTS = ("joint_error", "torque")


def run() -> dict[str, RunLog]:
    description = robot_description("panda")
    model = description.build_model()
    reference = QuinticTrajectory(model.home, model.home + 0.2, duration=1.0)
    runs = {}
    for omega in (5.0, 20.0):  # [rad/s]: K = ω² Mii, D = 2ω Mii
        gains = JointImpedanceGains.critically_damped(model, natural_frequency=omega)
        plant = MujocoPlant(description, friction=description.friction)
        controller = JointImpedanceController(model, gains)
        runs[f"ω = {omega:g} rad/s"] = simulate(plant, controller, reference, duration=2.0)
    return runs


if __name__ == "__main__":
    for label, log in run().items():
        print(label, f"max error {abs(log.joint_error).max():.1e} rad")
