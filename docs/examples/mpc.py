"""Model predictive control (iLQR) against computed torque at the same ω, on the exact model."""

from roboctl import QuinticTrajectory, RigidBodyPlant, RunLog, load_robot, simulate
from roboctl.controllers import ComputedTorqueController, PDGains
from roboctl.controllers.joint.mpc import MPCController, MPCSettings

PLOTS = ("joint_error", "torque")


def run() -> dict[str, RunLog]:
    model = load_robot("panda")
    reference = QuinticTrajectory(model.home, model.home + 0.3, duration=1.0)
    laws = {
        "MPC (iLQR, H = 20 × 10 ms)": MPCController(
            model, MPCSettings(natural_frequency=20.0), control_period=1e-3
        ),
        "computed torque, ω = 20 rad/s": ComputedTorqueController(
            model, PDGains.from_natural_frequency(20.0)
        ),
    }
    return {
        label: simulate(RigidBodyPlant(model), law, reference, duration=1.5)
        for label, law in laws.items()
    }


if __name__ == "__main__":
    for label, log in run().items():
        print(label, f"max error {abs(log.joint_error).max():.1e} rad")
