"""PD + gravity with friction compensation, on the MuJoCo panda with Gaz et al.'s friction."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from roboctl.controllers import PDGains, PDGravityController
from roboctl.controllers.joint.pd_gravity import FrictionVelocity
from roboctl.errors import DimensionMismatch
from roboctl.models import load_robot, robot_description
from roboctl.plants import MujocoPlant
from roboctl.runtime import simulate
from roboctl.trajectories import QuinticTrajectory
from roboctl.types import JointReference, RobotState

SIGNS = np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0])


@cache
def rms_tracking_error(velocity: FrictionVelocity | None) -> np.ndarray:
    """Per-joint RMS error [rad] tracking a 0.4 rad, 1.5 s quintic move with PD + gravity at
    ω = 20 rad/s, friction compensated at ``velocity`` (``None``: not compensated)."""
    description = robot_description("panda")
    model = description.build_model()
    plant = MujocoPlant(description, friction=description.friction)
    controller = PDGravityController(
        model,
        PDGains.critically_damped(model),
        friction=None if velocity is None else description.friction,
        friction_velocity=velocity or FrictionVelocity.REFERENCE,
    )
    reference = QuinticTrajectory(model.home, model.home + 0.4 * SIGNS, duration=1.5)
    log = simulate(plant, controller, reference, duration=2.0)
    result: np.ndarray = np.sqrt(np.mean(log.joint_error**2, axis=0))
    return result


@pytest.mark.parametrize("velocity", list(FrictionVelocity))
def test_friction_compensation_lowers_the_tracking_error(velocity):
    without = rms_tracking_error(None)
    with_compensation = rms_tracking_error(velocity)
    # Uncompensated, Gaz friction (up to φ1 ≈ 0.3–1.3 N·m once moving) costs ≈ τ_f / Kp of
    # error: several mrad on the light wrist joints, whose Kp = ω² Mii is only 40–60 N·m/rad.
    # The compensation removes it; what stays is the lag of a law without inertial
    # feedforward, the same with or without.
    assert np.sqrt(np.mean(with_compensation**2)) < 0.8 * np.sqrt(np.mean(without**2))
    assert with_compensation[4] < 0.2 * without[4]  # joint 5: 5.7 → 0.6 mrad
    assert with_compensation[6] < 0.5 * without[6]  # joint 7: 4.8 → 1.7 mrad


@pytest.mark.parametrize("velocity", list(FrictionVelocity))
def test_compensation_adds_the_friction_law_at_the_chosen_velocity(velocity):
    description = robot_description("panda")
    model = description.build_model()
    gains = PDGains.critically_damped(model)
    plain = PDGravityController(model, gains)
    compensated = PDGravityController(
        model, gains, friction=description.friction, friction_velocity=velocity
    )
    state = RobotState(0.0, model.home, np.full(7, 0.3))
    ref = JointReference(0.0, model.home + 0.01, np.full(7, -0.2), np.zeros(7))
    v = ref.v if velocity is FrictionVelocity.REFERENCE else state.v
    difference = compensated.compute(state, ref).tau - plain.compute(state, ref).tau
    np.testing.assert_allclose(difference, description.friction.torque(v), rtol=1e-12)
    # The reference variant is zero at a setpoint: pure feedforward, no feedback path.
    at_rest = JointReference(0.0, model.home, np.zeros(7), np.zeros(7))
    if velocity is FrictionVelocity.REFERENCE:
        np.testing.assert_array_equal(
            compensated.compute(state, at_rest).tau, plain.compute(state, at_rest).tau
        )


def test_friction_for_another_robot_is_rejected():
    ur5 = load_robot("ur5")
    with pytest.raises(DimensionMismatch, match=r"friction has shape \(7,\), expected \(6,\)"):
        PDGravityController(ur5, PDGains.critically_damped(ur5),
                            friction=robot_description("panda").friction)  # fmt: skip
    with pytest.raises(TypeError, match=r"FrictionVelocity member.*REFERENCE"):
        PDGravityController(ur5, PDGains.critically_damped(ur5),
                            friction_velocity="measured")  # type: ignore[arg-type]  # fmt: skip
