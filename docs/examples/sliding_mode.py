"""Sliding mode with an unknown 2 kg payload and 30 % heavier links: sign versus boundary layer."""

from roboctl import MujocoPlant, Payload, QuinticTrajectory, RunLog, robot_description, simulate
from roboctl.controllers import SlidingModeController, SlidingModeGains, SwitchingFunction

PLOTS = ("joint_error", "torque")
TORQUE_JOINT = 5  # the light wrist joint shows the chattering best
TORQUE_WINDOW = (1.0, 1.1)  # [s]: a zoom on 100 control ticks


def run() -> dict[str, RunLog]:
    description = robot_description("panda")
    model = description.build_model()  # nominal: no payload, nominal masses
    nominal = SlidingModeGains.defaults(model)  # sized for a 30 % model error
    # This model error is larger: triple K, keep φ (the layer's slope K/φ triples too).
    gains = SlidingModeGains(
        bandwidth=nominal.bandwidth,
        switching_gain=3.0 * nominal.switching_gain,
        boundary_layer=nominal.boundary_layer,
    )
    reference = QuinticTrajectory(model.home, model.home + 0.2, duration=1.0)
    runs = {}
    for label, switching in (
        ("sign(s)", SwitchingFunction.SIGN),
        ("boundary layer sat(s/φ)", SwitchingFunction.SATURATION),
    ):
        plant = MujocoPlant(
            description,
            friction=description.friction,
            mass_scale=1.3,
            payload=Payload(mass=2.0),
        )
        controller = SlidingModeController(model, gains, switching=switching)
        runs[label] = simulate(plant, controller, reference, duration=2.0)
    return runs


if __name__ == "__main__":
    for label, log in run().items():
        print(label, f"max error {abs(log.joint_error).max():.1e} rad")
