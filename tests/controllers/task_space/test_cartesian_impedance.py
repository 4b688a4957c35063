"""Cartesian impedance (no force sensor) against the claims theory makes for it: the tool
shows the commanded stiffness, and the posture term never accelerates the tool."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.controllers.task_space import (
    CartesianImpedanceController,
    CartesianImpedanceGains,
    CoriolisCompensation,
    MissingTaskReference,
)
from roboctl.errors import InvalidGains
from roboctl.models import load_robot, robot_description
from roboctl.plants import MujocoPlant
from roboctl.runtime import simulate
from roboctl.trajectories.task_space import PoseHold, TaskSpaceTrajectory
from roboctl.types import JointReference, RobotState

from ...conftest import ROBOTS, random_configuration
from .helpers import check_task_space_controller, random_task_reference, tool_error

# A small wrench (force on the robot [N], torque about the tool origin [N·m], world axes):
# with the default 1000 N/m and 50 N·m/rad it moves the tool ≈ 6 mm and turns it ≈ 6 mrad,
# small enough that the arm's configuration (hence J) barely changes.
WRENCH = np.array([5.0, -4.0, 6.0, 0.3, -0.2, 0.25])


@pytest.mark.parametrize("coriolis", list(CoriolisCompensation))
def test_a_constant_wrench_displaces_the_tool_by_the_compliance(coriolis):
    description = robot_description("panda")
    model = description.build_model()
    target = model.frame_pose(model.home)
    controller = CartesianImpedanceController(
        model, CartesianImpedanceGains.defaults(model), coriolis=coriolis
    )
    plant = MujocoPlant(description)  # no friction: nothing but the law resists the wrench
    plant.set_external_wrench(WRENCH)
    log = simulate(plant, controller, TaskSpaceTrajectory(PoseHold(target), model.home),
                   duration=2.0)  # fmt: skip
    # At rest Jᵀ (K (x_d − x) + F) + N Kn (q_p − q) = 0 and J̄ᵀ N = 0, so x − x_d = K⁻¹ F
    # exactly, rotation included (log₃, world axes). What remains is the ring-down after 2 s
    # (the slowest tool mode, ≈ 9 rad/s critically damped, is down to e^-18) and MuJoCo's
    # dynamics vs Pinocchio's (agree to 1e-9): 5 % is a wide margin per axis.
    assert np.abs(log.v[-1]).max() < 1e-3  # at rest
    expected = np.linalg.solve(controller.gains.stiffness, WRENCH)
    displacement = tool_error(model, log.q[-1], target)
    np.testing.assert_allclose(displacement, expected, rtol=0.05)


def test_without_the_law_the_check_fails():
    # Half the stiffness the check assumes: the displacement doubles, and the 5 % check
    # above would flag it (it can fail).
    description = robot_description("panda")
    model = description.build_model()
    target = model.frame_pose(model.home)
    gains = CartesianImpedanceGains.defaults(model)
    soft = CartesianImpedanceGains(
        stiffness=0.5 * gains.stiffness,
        damping=gains.damping,
        nullspace_stiffness=gains.nullspace_stiffness,
        nullspace_damping=gains.nullspace_damping,
    )
    plant = MujocoPlant(description)
    plant.set_external_wrench(WRENCH)
    log = simulate(plant, CartesianImpedanceController(model, soft),
                   TaskSpaceTrajectory(PoseHold(target), model.home), duration=2.0)  # fmt: skip
    expected = np.linalg.solve(gains.stiffness, WRENCH)
    ratio = tool_error(model, log.q[-1], target) / expected
    assert (np.abs(ratio - 1.0) > 0.5).all()


def test_the_law_is_the_formula_term_by_term(rng):
    model = load_robot("panda")
    gains = CartesianImpedanceGains.defaults(model)
    for coriolis in CoriolisCompensation:
        controller = CartesianImpedanceController(model, gains, coriolis=coriolis)
        for _ in range(3):
            q, v = random_configuration(model, rng), rng.uniform(-1, 1, 7)
            ref = random_task_reference(model, rng, 0.0, q)
            terms = model.at(q, v)
            osc = terms.operational_space()
            J = osc.J
            error = -tool_error(model, q, ref.pose)
            wrench = gains.stiffness @ error + gains.damping @ (ref.twist - J @ v)
            bias = terms.h if coriolis is CoriolisCompensation.CORIOLIS else terms.g
            N = np.eye(7) - J.T @ osc.J_bar.T
            posture = gains.nullspace_stiffness * (ref.posture - q) - gains.nullspace_damping * v
            expected = J.T @ wrench + bias + N @ posture
            tau = controller.compute(RobotState(0.0, q, v), ref).tau
            np.testing.assert_allclose(tau, expected, atol=1e-9 * np.abs(expected).max())


def test_the_posture_term_produces_no_tool_acceleration(rng):
    # Dynamically consistent projection: J M⁻¹ N τ₀ = 0, so switching the posture term on
    # changes the joint torques but not the tool's acceleration J M⁻¹ (τ − h) + J̇ q̇.
    model = load_robot("panda")
    gains = CartesianImpedanceGains.defaults(model)
    no_posture = CartesianImpedanceGains(
        stiffness=gains.stiffness, damping=gains.damping, nullspace_stiffness=0.0,
        nullspace_damping=0.0,
    )  # fmt: skip
    with_posture = CartesianImpedanceController(model, gains)
    without = CartesianImpedanceController(model, no_posture)
    for _ in range(5):
        q, v = random_configuration(model, rng), rng.uniform(-1, 1, 7)
        ref = random_task_reference(model, rng, 0.0, q)
        state = RobotState(0.0, q, v)
        difference = with_posture.compute(state, ref).tau - without.compute(state, ref).tau
        terms = model.at(q, v)
        J = terms.frame_jacobian_world()
        assert np.abs(difference).max() > 1.0  # the posture term does something [N·m]
        # Relative to |J M⁻¹| |Δτ|, the leak is round-off (1e-9) unless Λ is damped near a
        # singularity, which random configurations of the Panda rarely reach.
        if terms.operational_space().damping == 0.0:
            leak = J @ terms.solve_mass(difference)
            scale = np.abs(J @ terms.M_inv).max() * np.abs(difference).max()
            assert np.abs(leak).max() < 1e-9 * scale


def test_gains_are_validated_with_the_offending_field_named():
    model = load_robot("panda")
    with pytest.raises(InvalidGains, match=r"'stiffness'.*semi-definite"):
        CartesianImpedanceGains(stiffness=[1, 1, 1, 1, 1, -1], damping=1.0,
                                nullspace_stiffness=0.0, nullspace_damping=0.0)  # fmt: skip
    with pytest.raises(InvalidGains, match=r"'damping'.*symmetric"):
        CartesianImpedanceGains(stiffness=1.0, damping=np.triu(np.ones((6, 6))),
                                nullspace_stiffness=0.0, nullspace_damping=0.0)  # fmt: skip
    with pytest.raises(InvalidGains, match=r"'stiffness'.*shape"):
        CartesianImpedanceGains(stiffness=[1.0, 2.0], damping=1.0, nullspace_stiffness=0.0,
                                nullspace_damping=0.0)  # fmt: skip
    with pytest.raises(InvalidGains, match=r"'nullspace_damping'.*finite"):
        CartesianImpedanceGains(stiffness=1.0, damping=1.0, nullspace_stiffness=0.0,
                                nullspace_damping=np.nan)  # fmt: skip
    with pytest.raises(InvalidGains, match="'nullspace_stiffness': has 3 entries"):
        CartesianImpedanceController(
            model,
            CartesianImpedanceGains(
                stiffness=1.0, damping=1.0, nullspace_stiffness=[1, 2, 3], nullspace_damping=0.0
            ),
        )
    with pytest.raises(InvalidGains, match=r"'translational_stiffness'.*positive"):
        CartesianImpedanceGains.critically_damped(model, translational_stiffness=0.0)
    with pytest.raises(TypeError, match="CoriolisCompensation"):
        CartesianImpedanceController(model, CartesianImpedanceGains.defaults(model),
                                     coriolis="coriolis")  # type: ignore[arg-type]  # fmt: skip


def test_defaults_are_critically_damped_and_redundancy_aware():
    panda, ur5 = load_robot("panda"), load_robot("ur5")
    gains = CartesianImpedanceGains.defaults(panda)
    np.testing.assert_array_equal(np.diag(gains.stiffness), [1000.0] * 3 + [50.0] * 3)
    # Every mode of Λ ë + D ė + K e = 0 at home is critically damped: the generalised
    # eigenproblem of (K, Λ) has D's modal values at 2 √(k m).
    Lambda = panda.at(panda.home).operational_space().Lambda
    values, vectors = np.linalg.eig(np.linalg.solve(Lambda, gains.stiffness))
    for omega_sq, mode in zip(values.real, vectors.T.real, strict=True):
        d = mode @ gains.damping @ mode / (mode @ Lambda @ mode)
        assert abs(d - 2.0 * np.sqrt(omega_sq)) < 1e-6 * d
    assert not CartesianImpedanceGains.defaults(ur5).has_nullspace_term
    assert gains.nullspace_stiffness.shape == (7,)


def test_a_joint_reference_is_a_one_line_error():
    model = load_robot("panda")
    controller = CartesianImpedanceController(model, CartesianImpedanceGains.defaults(model))
    ref = JointReference(0.0, model.home, np.zeros(7), np.zeros(7))
    with pytest.raises(MissingTaskReference, match="TaskSpaceTrajectory") as info:
        controller.compute(RobotState(0.0, model.home, np.zeros(7)), ref)
    assert "CartesianImpedanceController needs a task reference" in str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("coriolis", list(CoriolisCompensation))
def test_conforms_on_every_robot(robot, coriolis, rng):
    model = load_robot(robot)
    controller = CartesianImpedanceController(
        model, CartesianImpedanceGains.defaults(model), coriolis=coriolis
    )
    check_task_space_controller(controller, model, rng)
