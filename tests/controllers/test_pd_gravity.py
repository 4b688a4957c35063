"""PD + gravity compensation against the claims theory makes for it."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.controllers import PDGains, PDGravityController
from roboctl.errors import InvalidGains
from roboctl.models import load_robot, robot_description
from roboctl.plants import JointSensors, MujocoPlant, RigidBodyPlant
from roboctl.runtime import simulate
from roboctl.trajectories import Setpoint
from roboctl.types import RobotState

OFFSET = np.array([0.3, -0.3, 0.3, 0.3, -0.3, -0.3, 0.3])  # [rad], start away from home


def regulate(controller_model, plant, duration: float):
    model = load_robot("panda")
    controller = PDGravityController(controller_model, PDGains.critically_damped(model))
    log = simulate(plant, controller, Setpoint(model.home), duration=duration,
                   q0=model.home + OFFSET)  # fmt: skip
    return model, controller, log


def lyapunov_violations(model, controller, log) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """V at each tick, its increments, and the largest increase the zero-order hold allows.

    In continuous time V̇ = −q̇ᵀ Kd q̇ ≤ 0. The torque is held over each period h, so
    ΔV_k ≤ ∫ q̇ᵀ (τ_k − τ*(t)) dt ≤ h · max|q̇| · |τ_{k+1} − τ_k|, where τ* is the continuous law
    (Cauchy–Schwarz; the torque drift over one tick is bounded by its change between ticks).
    A factor 2 covers the curvature within a tick.
    """
    q_set = model.home
    V = np.array([
        controller.lyapunov(RobotState(t, q, v), q_set)
        for t, q, v in zip(log.t, log.q, log.v, strict=True)
    ])  # fmt: skip
    h = log.metadata["control_period"]
    speed = np.linalg.norm(log.v, axis=1)
    torque_change = np.linalg.norm(np.diff(log.tau, axis=0), axis=1)
    allowance = 2.0 * h * np.maximum(speed[:-1], speed[1:]) * torque_change
    return V, np.diff(V), allowance


def test_lyapunov_function_never_increases_on_the_exact_model():
    model = load_robot("panda")
    plant = RigidBodyPlant(model, timestep=1e-3)
    model, controller, log = regulate(model, plant, duration=3.0)
    V, dV, allowance = lyapunov_violations(model, controller, log)
    assert (dV <= allowance + 1e-12 * V[0]).all()
    assert V[-1] < 1e-6 * V[0]
    # And the arm holds the setpoint against gravity with no steady-state error.
    assert np.abs(log.joint_error[-1]).max() < 1e-3


def test_the_lyapunov_check_catches_a_wrong_gravity_model():
    # Same run with the controller believing the links are 20% lighter: V̇ gains a term
    # q̇ᵀ Δg of order h, not h², and the check above must flag it.
    model = load_robot("panda")
    plant = RigidBodyPlant(model, timestep=1e-3)
    wrong = model.perturbed(mass_scale=0.8)
    _, controller, log = regulate(wrong, plant, duration=3.0)
    V, dV, allowance = lyapunov_violations(model, controller, log)
    assert not (dV <= allowance + 1e-12 * V[0]).all()
    # It also sags under the unmodelled weight: steady-state error ≈ Kp⁻¹ Δg.
    assert np.abs(log.joint_error[-1]).max() > 1e-3


def test_holds_a_setpoint_against_gravity_on_the_realistic_plant():
    # MuJoCo with Gaz friction (zero at rest, so no stiction offset), joint stops and 20-bit
    # encoders with velocity noise: the error left is the encoder quantum, ~6e-6 rad.
    description = robot_description("panda")
    sensors = JointSensors.from_counts(2**20, velocity_noise_std=1e-3, seed=3)
    plant = MujocoPlant(description, friction=description.friction, sensors=sensors)
    _, _, log = regulate(description.build_model(), plant, duration=4.0)
    assert np.abs(log.joint_error[-1]).max() < 1e-3
    assert np.abs(log.joint_error[-500:]).max() < 1e-3


def test_gains_are_validated_with_the_offending_field_named():
    with pytest.raises(InvalidGains, match=r"'kp'.*positive"):
        PDGains(kp=np.array([1.0, -1.0]), kd=np.array([1.0, 1.0]))
    with pytest.raises(InvalidGains, match=r"'kd'.*finite"):
        PDGains(kp=np.array([1.0]), kd=np.array([np.nan]))
    with pytest.raises(InvalidGains, match="'kp': has 3 entries for a robot with 7 joints"):
        PDGravityController(load_robot("panda"), PDGains(kp=np.ones(3), kd=np.ones(3)))
    with pytest.raises(InvalidGains, match="natural_frequency"):
        PDGains.critically_damped(load_robot("panda"), natural_frequency=-1.0)


def test_scalar_gains_apply_to_every_joint():
    controller = PDGravityController(load_robot("ur5"), PDGains(kp=100.0, kd=10.0))
    np.testing.assert_array_equal(controller.gains.kp, np.full(6, 100.0))
