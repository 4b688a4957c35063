"""Near and at kinematic singularities no law commands a non-finite torque, and in closed
loop the commanded torque stays within the joint limits."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from roboctl.controllers.joint.joint_impedance import (
    JointImpedanceController,
    JointImpedanceGains,
)
from roboctl.controllers.task_space import (
    AdmittanceController,
    AdmittanceGains,
    CartesianImpedanceController,
    CartesianImpedanceGains,
    ImpedanceController,
    ImpedanceGains,
)
from roboctl.models import load_robot, robot_description
from roboctl.plants import ForceTorqueSensor, MujocoPlant
from roboctl.runtime import simulate
from roboctl.trajectories import Setpoint
from roboctl.trajectories.task_space import PoseHold, TaskSpaceTrajectory
from roboctl.types import JointReference, RobotState, TaskReference

# Panda with the elbow stretched to its limit (q4 = −0.0698 rad) and the upper arm upright
# (q2 = 0), wrist straight (q6 = 0): the smallest singular value of J is 0.04 (vs ≈ 0.3 at
# home). UR5 with q5 = 0: wrist axes 4 and 6 aligned, J loses rank exactly.
PANDA_STRETCHED = np.array([0.0, 0.0, 0.0, -0.0698, 0.0, 0.0, 0.0])
UR5_WRIST_ALIGNED = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, 0.0, 0.0])
LAWS = ("cartesian_impedance", "impedance", "admittance", "joint_impedance")


def build(law: str, model):
    if law == "cartesian_impedance":
        return CartesianImpedanceController(model, CartesianImpedanceGains.defaults(model))
    if law == "impedance":
        return ImpedanceController(model, ImpedanceGains.defaults(model))
    if law == "admittance":
        inner = CartesianImpedanceController(model, CartesianImpedanceGains.defaults(model))
        return AdmittanceController(inner, AdmittanceGains.defaults(model), 1e-3)
    return JointImpedanceController(model, JointImpedanceGains.defaults(model))


def run_towards_the_singularity(robot: str, q: np.ndarray, law: str) -> np.ndarray:
    """0.5 s holding a target 2 cm further out (unreachable along the lost direction) while a
    small wrench pushes — joint impedance holds the joints at ``q`` instead; the commanded
    torques."""
    description = robot_description(robot)
    model = description.build_model()
    pose = model.frame_pose(q)
    target = pin.SE3(pose.rotation, pose.translation + np.array([0.01, 0.0, 0.02]))
    plant = MujocoPlant(description, force_sensor=ForceTorqueSensor())
    plant.set_external_wrench(np.array([1.0, -1.0, 2.0, 0.05, 0.05, -0.05]))
    reference = (
        Setpoint(q) if law == "joint_impedance" else TaskSpaceTrajectory(PoseHold(target), q)
    )
    log = simulate(plant, build(law, model), reference, duration=0.5, q0=q)
    return log.tau / model.limits.torque_max


@pytest.mark.parametrize("law", LAWS)
def test_near_the_panda_elbow_singularity_torques_stay_within_limits(law):
    # Measured peaks: 36 % of a limit (joint 6), so the plant never clips.
    relative = run_towards_the_singularity("panda", PANDA_STRETCHED, law)
    assert np.isfinite(relative).all()
    assert np.abs(relative).max() < 1.0


@pytest.mark.parametrize("law", ["impedance", "joint_impedance"])
def test_at_the_ur5_wrist_singularity_torques_stay_within_limits(law):
    # ImpedanceController resolves through the damped J̄ (λ² = 0.01 at the singularity), so
    # ẍ_cmd along the lost direction is attenuated, not amplified: ≈ 13 % of a limit.
    relative = run_towards_the_singularity("ur5", UR5_WRIST_ALIGNED, law)
    assert np.isfinite(relative).all()
    assert np.abs(relative).max() < 1.0


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize(("robot", "q"), [("ur5", UR5_WRIST_ALIGNED),
                                          ("planar2", np.array([0.3, 0.0]))])  # fmt: skip
def test_at_an_exact_singularity_every_tick_is_finite_and_bounded(law, robot, q, rng):
    # One tick at the singular configuration with random velocities, wrenches and nearby
    # targets: the spring–damper term needs no inverse (|Jᵀ (K e + D ė)| ≤ σ(J) |K e + D ė|),
    # and every inverse that appears (Λ in N and J̄) is damped, so the torque is finite and
    # of the order of the forces involved: 1e4 N·m would mean an undamped inverse.
    model = load_robot(robot)
    controller = build(law, model)
    pose = model.frame_pose(q)
    for k in range(5):
        state = RobotState(0.0, q, rng.uniform(-0.5, 0.5, model.dof), rng.uniform(-5, 5, 6))
        target = pin.SE3(pose.rotation, pose.translation + rng.uniform(-0.02, 0.02, 3))
        twist, zeros = rng.uniform(-0.1, 0.1, 6), np.zeros(model.dof)
        ref = (
            JointReference(0.0, q, zeros, zeros)
            if law == "joint_impedance"
            else TaskReference(0.0, target, twist, np.zeros(6), q)
        )
        controller.reset(state)
        tau = controller.compute(state, ref).tau
        assert np.isfinite(tau).all()
        assert np.abs(tau).max() < 1e4, k
