"""Slotine–Li adaptation of an unknown 2 kg payload along an exciting Fourier trajectory."""

import dataclasses

import numpy as np

from roboctl import MujocoPlant, Payload, RunLog, robot_description, simulate
from roboctl.controllers import (
    AdaptedParameters,
    AdaptiveController,
    AdaptiveGains,
    ComputedTorqueController,
    PDGains,
)
from roboctl.trajectories import FourierTrajectory

PLOTS = ("joint_error", "payload")
PAYLOAD_KG = 2.0


def run() -> dict[str, RunLog]:
    description = robot_description("panda")
    model = description.build_model()  # believes there is no payload
    # Rich in frequencies, so the payload's parameters are identifiable along it.
    gentle = dataclasses.replace(
        model.limits,
        velocity_max=np.minimum(model.limits.velocity_max, 1.0),  # [rad/s]
        acceleration_max=np.minimum(model.limits.acceleration_max, 3.0),  # [rad/s²]
    )
    reference = FourierTrajectory.random_within_limits(
        gentle, harmonics=5, base_frequency=1 / 3, seed=0, q0=model.home
    )
    laws = {
        "adaptive": AdaptiveController(
            model,
            AdaptiveGains.defaults(model),
            control_period=1e-3,
            adapted=AdaptedParameters.PAYLOAD,
        ),
        "computed torque": ComputedTorqueController(model, PDGains.from_natural_frequency(10.0)),
    }
    runs = {}
    for label, controller in laws.items():
        plant = MujocoPlant(description, payload=Payload(mass=PAYLOAD_KG))
        runs[label] = simulate(plant, controller, reference, duration=3.0)
    return runs


if __name__ == "__main__":
    log = run()["adaptive"]
    print(f"estimated payload after 3 s: {log.extras['parameter_estimate'][-1, 0]:.2f} kg")
