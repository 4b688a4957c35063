"""Generalised-momentum observer on the Panda in MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.controllers import PDGains, PDGravityController
from roboctl.estimators import EstimatorPipeline, MomentumObserver
from roboctl.models import robot_description
from roboctl.plants import MujocoPlant
from roboctl.runtime import simulate
from roboctl.trajectories import QuinticTrajectory, Setpoint
from roboctl.types import RobotState

GAIN = 50.0  # [1/s]: time constant 20 ms, so 5/K = 0.1 s of transient
WRENCH = np.array([10.0, -5.0, 8.0, 0.5, 0.2, -0.3])  # [N, N·m] on the tool, world axes


def observe(plant, model, controller, reference, observer, ticks, wrench_at=None):
    """Run the loop by hand, returning the residual and wrench histories."""
    reading = plant.reset(model.home)
    state = RobotState(reading.t, reading.q, reading.v)
    controller.reset(state)
    observer.reset(state)
    residuals, wrenches = [], []
    for k in range(ticks):
        if wrench_at is not None and k == wrench_at:
            plant.set_external_wrench(WRENCH)
        tau = controller.compute(state, reference.sample(k * 1e-3)).tau
        reading = plant.step(tau)
        state = RobotState(reading.t, reading.q, reading.v)
        residuals.append(observer.update(state, reading.tau_applied).copy())
        wrenches.append(observer.wrench())
    return np.array(residuals), np.array(wrenches), state


def test_recovers_a_constant_tool_wrench_after_the_transient():
    description = robot_description("panda")
    model = description.build_model()
    plant = MujocoPlant(description)
    controller = PDGravityController(model, PDGains.critically_damped(model))
    observer = MomentumObserver(model, GAIN, 1e-3)
    residuals, wrenches, state = observe(
        plant, model, controller, Setpoint(model.home), observer, ticks=1000, wrench_at=200
    )
    settled = 200 + int(5 / GAIN / 1e-3)
    expected_torque = model.frame_jacobian_world(state.q).T @ WRENCH
    for r in residuals[settled + 50 :]:
        assert np.linalg.norm(r - expected_torque) < 0.05 * np.linalg.norm(expected_torque)
    for w in wrenches[settled + 50 :]:
        assert np.linalg.norm(w - WRENCH) < 0.05 * np.linalg.norm(WRENCH)
    # Before contact it reads (numerically) nothing.
    assert np.abs(residuals[50:200]).max() < 1e-3


def test_reads_nothing_without_contact_while_the_arm_moves_fast():
    # 0.8 rad on every joint in 0.8 s: peak speeds of 1.9 rad/s. The residual's error comes from
    # the rectangle-rule integration at 1 kHz; it must stay a small fraction of the torques
    # that move the arm.
    description = robot_description("panda")
    model = description.build_model()
    plant = MujocoPlant(description)
    controller = PDGravityController(model, PDGains.critically_damped(model))
    signs = np.where(np.arange(7) % 2 == 0, 1.0, -1.0)
    goal = np.clip(model.home + 0.8 * signs, model.limits.position_min + 0.05,
                   model.limits.position_max - 0.05)  # fmt: skip
    reference = QuinticTrajectory(model.home, goal, duration=0.8)
    observer = MomentumObserver(model, GAIN, 1e-3)
    residuals, _, _ = observe(plant, model, controller, reference, observer, ticks=1000)
    log = simulate(plant, controller, reference, duration=1.0)
    assert np.abs(log.v).max() > 1.5
    dynamic_torque = np.abs(log.tau - np.array([model.gravity(q) for q in log.q])).max()
    assert np.abs(residuals).max() < 0.05 * dynamic_torque
    assert np.abs(residuals).max() < 0.2  # [N·m], against Panda's 87/12 N·m joints


def test_friction_known_to_the_observer_is_not_counted_as_contact():
    description = robot_description("panda")
    model = description.build_model()
    plant = MujocoPlant(description, friction=description.friction)
    controller = PDGravityController(model, PDGains.critically_damped(model))
    reference = QuinticTrajectory(model.home, model.home + 0.3, duration=1.0)
    blind = MomentumObserver(model, GAIN, 1e-3)
    informed = MomentumObserver(model, GAIN, 1e-3, friction=description.friction)
    blind_r, _, _ = observe(plant, model, controller, reference, blind, ticks=800)
    informed_r, _, _ = observe(plant, model, controller, reference, informed, ticks=800)
    assert np.abs(blind_r).max() > 0.2  # Gaz friction is ~0.5 N·m once moving
    assert np.abs(informed_r).max() < 0.2 * np.abs(blind_r).max()


def test_pipeline_fills_the_state_wrench_for_the_controller():
    description = robot_description("panda")
    model = description.build_model()
    pipeline = EstimatorPipeline(observer=MomentumObserver(model, GAIN, 1e-3))
    plant = MujocoPlant(description)
    reading = plant.reset(model.home)
    assert np.array_equal(pipeline.reset(reading).wrench, np.zeros(6))
    plant.set_external_wrench(WRENCH)
    controller = PDGravityController(model, PDGains.critically_damped(model))
    ref = Setpoint(model.home).sample(0.0)
    state = pipeline.reset(reading)
    for _ in range(400):
        state = pipeline.update(plant.step(controller.compute(state, ref).tau))
    np.testing.assert_allclose(state.wrench, WRENCH, rtol=0, atol=0.05 * np.linalg.norm(WRENCH))


def test_observer_gain_must_suit_the_sampling_rate():
    model = robot_description("panda").build_model()
    with pytest.raises(ValueError, match="lower the gain"):
        MomentumObserver(model, 2000.0, 1e-3)
    with pytest.raises(ValueError, match="positive"):
        MomentumObserver(model, -1.0, 1e-3)
