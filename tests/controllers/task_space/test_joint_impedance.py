"""Joint impedance against the claims theory makes for it: each joint shows the commanded
stiffness, and PD+ keeps ``V = ½ ėᵀ M ė + ½ eᵀ K e`` non-increasing while it tracks."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.controllers.joint.joint_impedance import (
    JointImpedanceController,
    JointImpedanceFeedforward,
    JointImpedanceGains,
)
from roboctl.errors import InvalidGains
from roboctl.models import load_robot, robot_description
from roboctl.plants import MujocoPlant, RigidBodyPlant
from roboctl.runtime import simulate
from roboctl.trajectories import QuinticTrajectory, Setpoint
from roboctl.types import JointReference, RobotState

from ...conftest import ROBOTS, random_configuration
from ..test_conformance import check_controller

WRENCH = np.array([5.0, -4.0, 6.0, 0.3, -0.2, 0.25])  # [N, N·m] on the tool


@pytest.mark.parametrize("feedforward", list(JointImpedanceFeedforward))
def test_a_constant_wrench_displaces_each_joint_by_its_compliance(feedforward):
    description = robot_description("panda")
    model = description.build_model()
    gains = JointImpedanceGains.defaults(model)
    plant = MujocoPlant(description)
    plant.set_external_wrench(WRENCH)
    controller = JointImpedanceController(model, gains, feedforward=feedforward)
    log = simulate(plant, controller, Setpoint(model.home), duration=2.0)
    # At rest K (q_d − q) + Jᵀ(q) F = 0: q − q_d = K⁻¹ Jᵀ F with J at the displaced pose
    # (evaluated there, so no linearisation error). Ring-down after 2 s at ω = 10 rad/s,
    # ζ = 1 is e^-20; 1 % per joint is generous.
    q = log.q[-1]
    expected = (model.frame_jacobian_world(q).T @ WRENCH) / gains.stiffness
    np.testing.assert_allclose(q - model.home, expected, rtol=0.01)


def lyapunov_run(feedforward: JointImpedanceFeedforward, offset: float = 0.02):
    model = load_robot("panda")
    controller = JointImpedanceController(
        model, JointImpedanceGains.defaults(model), feedforward=feedforward
    )
    reference = QuinticTrajectory(model.home, model.home + 0.4, duration=1.0)
    plant = RigidBodyPlant(model, apply_torque_limits=False)
    log = simulate(plant, controller, reference, duration=1.0,
                   q0=model.home + offset, v0=np.full(7, 5 * offset))  # fmt: skip
    V = np.array([
        controller.lyapunov(RobotState(t, q, v), reference.sample(t))
        for t, q, v in zip(log.t, log.q, log.v, strict=True)
    ])  # fmt: skip
    return V


def test_pd_plus_never_increases_the_tracking_energy():
    # On the exact model the PD+ closed loop is M ë + (C + D) ė + K e = 0, and Ṁ − 2C skew
    # gives V̇ = −ėᵀ D ė ≤ 0 along a moving reference. The torque is held for 1 ms, which
    # adds O(h) per tick; 1e-3 of V(0) per tick covers it (measured increases: none).
    V = lyapunov_run(JointImpedanceFeedforward.PD_PLUS)
    assert (np.diff(V) <= 1e-3 * V[0]).all()
    assert V[-1] < 1e-2 * V[0]


def test_without_feedforward_the_tracking_energy_grows():
    # Starting on the reference (V = 0): PD+ stays there up to the hold's O(h²) residue,
    # while the gravity-only form, lacking M q̈_d + C q̇_d, falls behind the accelerating
    # reference and V grows (so the check above can fail).
    pd_plus = lyapunov_run(JointImpedanceFeedforward.PD_PLUS, offset=0.0)
    gravity_only = lyapunov_run(JointImpedanceFeedforward.GRAVITY, offset=0.0)
    assert gravity_only.max() > 1e-3  # [J]
    assert pd_plus.max() < 1e-4 * gravity_only.max()


def test_the_law_is_the_formula_term_by_term(rng):
    model = load_robot("panda")
    gains = JointImpedanceGains.defaults(model)
    controller = JointImpedanceController(model, gains)
    q, v = random_configuration(model, rng), rng.uniform(-1, 1, 7)
    ref_q, ref_v, ref_a = (
        random_configuration(model, rng),
        rng.uniform(-1, 1, 7),
        rng.uniform(-1, 1, 7),
    )
    terms = model.at(q, v)
    expected = (gains.stiffness * (ref_q - q) + gains.damping * (ref_v - v) + terms.M @ ref_a
                + terms.C @ ref_v + terms.g)  # fmt: skip
    tau = controller.compute(RobotState(0.0, q, v), JointReference(0.0, ref_q, ref_v, ref_a)).tau
    np.testing.assert_allclose(tau, expected, atol=1e-9 * np.abs(expected).max())


def test_gains_are_validated_with_the_offending_field_named():
    with pytest.raises(InvalidGains, match=r"'stiffness'.*positive"):
        JointImpedanceGains(stiffness=[1.0, 0.0], damping=1.0)
    with pytest.raises(InvalidGains, match="'damping': has 3 entries but stiffness has 2"):
        JointImpedanceGains(stiffness=[1.0, 2.0], damping=[1.0, 2.0, 3.0])
    with pytest.raises(InvalidGains, match="'stiffness': has 2 entries for a robot with 7"):
        JointImpedanceController(load_robot("panda"), JointImpedanceGains(stiffness=[1, 2],
                                                                          damping=1.0))  # fmt: skip
    with pytest.raises(TypeError, match="JointImpedanceFeedforward"):
        JointImpedanceController(load_robot("panda"), JointImpedanceGains(stiffness=1, damping=1),
                                 feedforward="pd_plus")  # type: ignore[arg-type]  # fmt: skip


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("feedforward", list(JointImpedanceFeedforward))
def test_conforms_on_every_robot(robot, feedforward, rng):
    model = load_robot(robot)
    controller = JointImpedanceController(
        model, JointImpedanceGains.defaults(model), feedforward=feedforward
    )
    check_controller(controller, model, rng)
