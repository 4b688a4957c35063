"""PID on the Panda, no dynamics model: the integral finds the gravity torque PD lacks."""

from roboctl import MujocoPlant, QuinticTrajectory, RunLog, robot_description, simulate
from roboctl.controllers import PIDController, PIDGains

PLOTS = ("joint_error", "torque")


def run() -> dict[str, RunLog]:
    description = robot_description("panda")
    model = description.build_model()
    reference = QuinticTrajectory(model.home, model.home + 0.2, duration=1.0)
    pid = PIDGains.defaults(model, natural_frequency=20.0)  # poles at −20 rad/s
    laws = {
        "PID": pid,
        "PD (ki = 0)": PIDGains(
            kp=pid.kp,
            ki=0.0,
            kd=pid.kd,
            derivative_time_constant=pid.derivative_time_constant,
            tracking_gain=pid.tracking_gain,
        ),
    }
    runs = {}
    for label, gains in laws.items():
        plant = MujocoPlant(description, friction=description.friction)
        controller = PIDController(model, gains, control_period=1e-3)
        runs[label] = simulate(plant, controller, reference, duration=2.5)
    return runs


if __name__ == "__main__":
    for label, log in run().items():
        print(label, f"final error {abs(log.joint_error[-1]).max():.1e} rad")
