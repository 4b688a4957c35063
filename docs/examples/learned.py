"""A residual policy on planar2: train PPO briefly, then run it as a controller."""

import tempfile

import numpy as np

from roboctl import PDGains, PDGravityController, RigidBodyPlant, RunLog, load_robot, simulate
from roboctl.learning import Algorithm, PolicyController, train
from roboctl.trajectories import SinusoidTrajectory

PLOTS = ("joint_error",)
ROBOT = "planar2"


def run() -> dict[str, RunLog]:
    with tempfile.TemporaryDirectory() as out:
        # One PPO update (2048 steps, ~10 s): the residual head starts at zero, so the policy
        # starts as its PD + gravity base and can only improve on it with more steps.
        train(Algorithm.PPO, "roboctl/ResidualTrack-v1", steps=2048, out_dir=out, seed=0)
        policy = PolicyController.load(out)
    model = load_robot(ROBOT)
    period = policy.control_period  # run the policy at the period it was trained at
    reference = SinusoidTrajectory(model.home, np.full(model.dof, 0.3), 0.5, -np.pi / 2)
    base = PDGravityController(model, PDGains.critically_damped(model, natural_frequency=20.0))
    return {
        label: simulate(RigidBodyPlant(model), law, reference, duration=2.0, control_period=period)
        for label, law in (("residual PPO policy", policy), ("PD + gravity base", base))
    }


if __name__ == "__main__":
    for label, log in run().items():
        print(label, f"RMS error {np.sqrt(np.mean(log.joint_error**2)):.1e} rad")
