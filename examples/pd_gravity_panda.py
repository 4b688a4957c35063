"""PD + gravity on the Panda: the same law on the exact model and on the realistic plant.

Run: python examples/pd_gravity_panda.py
"""

from __future__ import annotations

from roboctl import (
    JointSensors,
    MujocoPlant,
    PDGains,
    PDGravityController,
    QuinticTrajectory,
    RigidBodyPlant,
    robot_description,
    simulate,
    summarize,
)


def main() -> None:
    description = robot_description("panda")
    model = description.build_model()  # what the controller believes
    gains = PDGains.critically_damped(model, natural_frequency=20.0)
    reference = QuinticTrajectory(model.home, model.home + 0.2, duration=2.0)

    plants = {
        "exact rigid-body model": RigidBodyPlant(model),
        "MuJoCo, Gaz friction, noisy encoders": MujocoPlant(
            description,
            friction=description.friction,
            sensors=JointSensors.from_counts(2**20, velocity_noise_std=1e-3, seed=0),
        ),
    }
    for name, plant in plants.items():
        log = simulate(plant, PDGravityController(model, gains), reference, duration=3.0)
        summary = summarize(log)
        print(
            f"{name:40s} RMS error {summary.rms_joint_error_rad:.2e} rad, "
            f"final {summary.final_joint_error_rad:.1e} rad"
        )


if __name__ == "__main__":
    main()
