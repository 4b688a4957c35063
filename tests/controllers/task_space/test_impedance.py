"""Impedance control with the full model and the measured wrench: the tool obeys the target
``M_d ë + D_d ė + K_d e = F_ext``, in steady state and through the transient."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.controllers.task_space import ImpedanceController, ImpedanceGains, TargetImpedance
from roboctl.errors import InvalidGains, RoboctlError
from roboctl.estimators import EstimatorPipeline, MomentumObserver
from roboctl.models import load_robot, robot_description
from roboctl.plants import ForceTorqueSensor, MujocoPlant
from roboctl.runtime import simulate
from roboctl.trajectories.task_space import PoseHold, TaskSpaceTrajectory
from roboctl.types import RobotState

from ...conftest import ROBOTS, random_configuration
from .helpers import check_task_space_controller, random_task_reference, tool_error

WRENCH = np.array([5.0, -4.0, 6.0, 0.3, -0.2, 0.25])  # [N, N·m]: ≈ 1 cm and ≈ 0.03 rad
OMEGA = 10.0  # [rad/s] of the default target, ζ = 1


def step_response(t: np.ndarray, compliance: np.ndarray) -> np.ndarray:
    """``e(t)`` of ``ë + 2ω ė + ω² e = ω² K⁻¹ F`` from rest (ζ = 1, double root at −ω):
    ``e = K⁻¹ F (1 − (1 + ω t) e^{−ω t})``, one column per axis."""
    t = t[:, None]
    return compliance * (1.0 - (1.0 + OMEGA * t) * np.exp(-OMEGA * t))


def pushed_run(control_period: float = 1e-3, duration: float = 1.0):
    description = robot_description("panda")
    model = description.build_model()
    target = model.frame_pose(model.home)
    gains = ImpedanceGains.defaults(model)
    plant = MujocoPlant(description, timestep=control_period, force_sensor=ForceTorqueSensor())
    plant.set_external_wrench(WRENCH)
    log = simulate(plant, ImpedanceController(model, gains),
                   TaskSpaceTrajectory(PoseHold(target), model.home), duration=duration,
                   control_period=control_period)  # fmt: skip
    errors = np.array([tool_error(model, q, target) for q in log.q])
    return log, errors, np.linalg.solve(gains.stiffness, WRENCH)


def test_the_tool_follows_the_target_step_response():
    log, errors, compliance = pushed_run()
    # The loop cancels M, C q̇, g and the measured wrench, so the tool obeys the target
    # exactly in continuous time (translation literally; rotation to first order in the
    # ≈ 0.03 rad angle, i.e. ≈ 1e-3 relative). What is left is the zero-order hold: each
    # torque is held for h = 1 ms while the state moves, an O(ω h) = 1 % relative effect on
    # the trajectory. Measured ≈ 0.3 %; the claim is 1 % of K⁻¹F per axis, for all t.
    deviation = np.abs(errors - step_response(log.t, compliance)).max(axis=0)
    assert (deviation < 0.01 * np.abs(compliance)).all()
    # Steady state (after 10 time constants): x − x_d = K_d⁻¹ F per axis, well within 5 %.
    np.testing.assert_allclose(errors[-1], compliance, rtol=0.01)


def test_the_remaining_deviation_is_the_zero_order_hold():
    # Halving the period halves the deviation: first order in h, so it is the hold and not a
    # model or formula error (which would not shrink with h).
    deviations = []
    for period in (1e-3, 5e-4):
        log, errors, compliance = pushed_run(period, duration=0.6)
        deviations.append(np.abs(errors - step_response(log.t, compliance)).max())
    assert 1.8 < deviations[0] / deviations[1] < 2.2


def test_the_check_catches_a_model_that_ignores_the_wrench():
    # Without force feedback the apparent inertia is Λ, not M_d: the transient leaves the
    # target response by far more than the 1 % tolerance (a test that can fail).
    description = robot_description("panda")
    model = description.build_model()
    target = model.frame_pose(model.home)
    plant = MujocoPlant(description, force_sensor=ForceTorqueSensor(bias=-WRENCH))  # reads 0
    plant.set_external_wrench(WRENCH)
    log = simulate(plant, ImpedanceController(model, ImpedanceGains.defaults(model)),
                   TaskSpaceTrajectory(PoseHold(target), model.home), duration=0.6)  # fmt: skip
    errors = np.array([tool_error(model, q, target) for q in log.q])
    compliance = np.linalg.solve(ImpedanceGains.defaults(model).stiffness, WRENCH)
    assert np.abs(errors - step_response(log.t, compliance)).max() > 0.1 * np.abs(compliance).min()


def test_an_observed_wrench_gives_the_same_stiffness():
    # No F/T sensor: De Luca's momentum observer estimates F from the joint torques. For a
    # constant wrench its residual converges (first order, 1/K_O = 20 ms) to τ_ext = Jᵀ F
    # and its damped least squares returns F (λ² = 1e-6 m² against J Jᵀ ≈ 0.1–1: 1e-5
    # relative), so the steady state is again K_d⁻¹ F; 5 % as for the sensor.
    description = robot_description("panda")
    model = description.build_model()
    target = model.frame_pose(model.home)
    plant = MujocoPlant(description)
    plant.set_external_wrench(WRENCH)
    estimator = EstimatorPipeline(observer=MomentumObserver(model, 50.0, 1e-3))
    gains = ImpedanceGains.defaults(model)
    log = simulate(plant, ImpedanceController(model, gains),
                   TaskSpaceTrajectory(PoseHold(target), model.home), duration=1.5,
                   estimator=estimator)  # fmt: skip
    expected = np.linalg.solve(gains.stiffness, WRENCH)
    np.testing.assert_allclose(tool_error(model, log.q[-1], target), expected, rtol=0.05)


def test_the_runtime_refuses_it_without_a_wrench():
    description = robot_description("panda")
    model = description.build_model()
    controller = ImpedanceController(model, ImpedanceGains.defaults(model))
    trajectory = TaskSpaceTrajectory(PoseHold(model.frame_pose(model.home)), model.home)
    with pytest.raises(RoboctlError, match=r"requires .*FT_SENSOR"):
        simulate(MujocoPlant(description), controller, trajectory, duration=0.01)
    ref = trajectory.sample(0.0)
    with pytest.raises(RoboctlError, match=r"RobotState\.wrench"):
        controller.compute(RobotState(0.0, model.home, np.zeros(7)), ref)


def test_the_law_is_the_formula_term_by_term(rng):
    model = load_robot("panda")
    gains = ImpedanceGains.defaults(model)
    controller = ImpedanceController(model, gains)
    for _ in range(3):
        q, v = random_configuration(model, rng), rng.uniform(-1, 1, 7)
        ref = random_task_reference(model, rng, 0.0, q)
        wrench = rng.uniform(-5, 5, 6)
        terms = model.at(q, v)
        osc = terms.operational_space()
        J, J_bar = osc.J, osc.J_bar
        e = tool_error(model, q, ref.pose)
        x_dd = ref.acceleration + np.linalg.solve(
            gains.inertia, wrench - gains.damping @ (J @ v - ref.twist) - gains.stiffness @ e
        )
        a0 = gains.posture_stiffness * (ref.posture - q) - gains.posture_damping * v
        a = J_bar @ (x_dd - terms.frame_bias_acceleration_world()) + (np.eye(7) - J_bar @ J) @ a0
        expected = terms.M @ a + terms.h - J.T @ wrench
        tau = controller.compute(RobotState(0.0, q, v, wrench), ref).tau
        np.testing.assert_allclose(tau, expected, atol=1e-9 * np.abs(expected).max())


def test_gains_are_validated_with_the_offending_field_named():
    with pytest.raises(InvalidGains, match=r"'inertia'.*positive definite"):
        ImpedanceGains(inertia=0.0, damping=1.0, stiffness=1.0, posture_stiffness=0.0,
                       posture_damping=0.0)  # fmt: skip
    with pytest.raises(InvalidGains, match=r"'posture_damping'.*non-negative"):
        ImpedanceGains(inertia=1.0, damping=1.0, stiffness=1.0, posture_stiffness=0.0,
                       posture_damping=-1.0)  # fmt: skip
    with pytest.raises(InvalidGains, match=r"'natural_frequency'.*positive"):
        TargetImpedance.critically_damped(natural_frequency=-1.0)
    target = TargetImpedance.critically_damped(natural_frequency=10.0)
    np.testing.assert_allclose(np.diag(target.stiffness), [500.0] * 3 + [10.0] * 3)
    np.testing.assert_allclose(np.diag(target.damping), [100.0] * 3 + [2.0] * 3)


@pytest.mark.parametrize("robot", ROBOTS)
def test_conforms_on_every_robot(robot, rng):
    model = load_robot(robot)
    controller = ImpedanceController(model, ImpedanceGains.defaults(model))
    check_task_space_controller(controller, model, rng)
