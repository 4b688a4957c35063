"""Contact surfaces in physical units, the F/T sensor, and who gets to see the wrench."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pytest

from roboctl.controllers import Capability, PDGains, PDGravityController
from roboctl.errors import RoboctlError
from roboctl.models import robot_description
from roboctl.plants import (
    ContactSurface,
    ForceTorqueSensor,
    MujocoPlant,
    RigidBodyPlant,
    incline,
    table,
    wall,
)
from roboctl.runtime import simulate
from roboctl.trajectories import Setpoint
from roboctl.types import RobotState, TorqueCommand


def test_surface_force_law_in_physical_units():
    surface = table(height=0.1, stiffness=2e4, damping=100.0, friction=0.5)
    above = surface.force(np.array([0.0, 0.0, 0.11]), np.zeros(3))
    np.testing.assert_array_equal(above, 0.0)
    pressed = surface.force(np.array([0.0, 0.0, 0.099]), np.zeros(3))
    np.testing.assert_allclose(pressed, [0, 0, 2e4 * 1e-3])  # K·d [N]
    # Sliding fast: friction is μ f_n against the slip; pressing in adds damping.
    sliding = surface.force(np.array([0.0, 0.0, 0.099]), np.array([1.0, 0.0, -0.01]))
    f_n = 2e4 * 1e-3 + 100.0 * 0.01
    np.testing.assert_allclose(sliding, [-0.5 * f_n, 0, f_n], rtol=1e-5)
    # Leaving fast: damping would pull, but a surface never pulls.
    leaving = surface.force(np.array([0.0, 0.0, 0.099]), np.array([0.0, 0.0, 1.0]))
    np.testing.assert_array_equal(leaving, 0.0)


def test_wall_and_incline_geometry():
    w = wall(point=(0.6, 0, 0), normal=(-1, 0, 0))
    assert w.penetration(np.array([0.61, 0.0, 0.3])) == pytest.approx(0.01)
    slope = incline(angle=np.radians(30.0))
    assert slope.normal @ np.array([0, 0, 1.0]) == pytest.approx(np.cos(np.radians(30.0)))
    with pytest.raises(ValueError, match="horizontal"):
        wall(normal=(0, 0, 1))
    with pytest.raises(ValueError, match="stiffness"):
        ContactSurface("bad", np.zeros(3), np.array([0, 0, 1.0]), stiffness=-1.0)


def hold_against_table(stiffness: float, sensor: ForceTorqueSensor | None = None):
    description = robot_description("panda")
    model = description.build_model()
    z = model.frame_pose(model.home).translation[2]
    surface = table(height=z + 0.01, stiffness=stiffness, damping=500.0)
    plant = MujocoPlant(description, timestep=5e-4, environment=[surface], force_sensor=sensor)
    controller = PDGravityController(model, PDGains.critically_damped(model))
    log = simulate(plant, controller, Setpoint(model.home), duration=1.0, control_period=1e-3)
    return model, plant, surface, log


def test_pressed_table_pushes_back_with_stiffness_times_penetration():
    model, plant, surface, log = hold_against_table(5e4)
    tip = model.frame_pose(log.q[-1]).translation
    wrench = plant.tool_wrench()
    assert wrench[2] == pytest.approx(5e4 * surface.penetration(tip), rel=1e-3)
    assert wrench[2] > 1.0
    # Statics: the joint stiffness balances the contact, Kp (q_ref - q) = -Jᵀ F.
    J = model.frame_jacobian_world(log.q[-1])
    np.testing.assert_allclose(
        log.tau[-1] - model.gravity(log.q[-1]), -J.T @ wrench, atol=0.05 * abs(wrench).max()
    )


def test_force_sensor_reads_truth_plus_bias_plus_seeded_noise():
    bias = np.array([1.0, -1.0, 0.5, 0.01, 0.0, -0.02])
    sensor = ForceTorqueSensor(force_noise_std=0.2, torque_noise_std=0.01, bias=bias, seed=4)
    # In contact, a noiseless sensor reads the true contact wrench.
    _, plant, _, _ = hold_against_table(5e4, ForceTorqueSensor())
    reading = plant.step(np.zeros(7)).wrench
    np.testing.assert_array_equal(reading, plant.tool_wrench())
    assert np.abs(reading).max() > 1.0
    # Out of contact, a noisy one averages to its bias with the configured spread.
    samples = []
    description = robot_description("panda")
    still = MujocoPlant(description, force_sensor=sensor)
    model = description.build_model()
    still.reset(model.home)
    for _ in range(3000):
        samples.append(still.step(model.gravity(still.ground_truth().q)).wrench)
    samples = np.array(samples)
    np.testing.assert_allclose(samples.mean(axis=0), bias, atol=0.02)
    np.testing.assert_allclose(samples.std(axis=0), [0.2] * 3 + [0.01] * 3, rtol=0.1)


class _Recorder:
    """A controller that records the wrench it is handed."""

    requires: ClassVar[Capability] = Capability.NONE
    dof = 7

    def __init__(self) -> None:
        self.seen: list[object] = []

    def reset(self, state: RobotState) -> None:
        self.seen.clear()

    def compute(self, state: RobotState, ref) -> TorqueCommand:
        self.seen.append(state.wrench)
        return TorqueCommand(np.zeros(7))


class _ForceRecorder(_Recorder):
    requires: ClassVar[Capability] = Capability.FT_SENSOR


def test_the_wrench_reaches_only_controllers_that_declare_a_force_sensor():
    description = robot_description("panda")
    home = description.build_model().home
    plant = MujocoPlant(description, force_sensor=ForceTorqueSensor())
    blind, informed = _Recorder(), _ForceRecorder()
    simulate(plant, blind, Setpoint(home), duration=0.01)
    simulate(plant, informed, Setpoint(home), duration=0.01)
    assert all(w is None for w in blind.seen)
    assert all(w is not None and w.shape == (6,) for w in informed.seen)


def test_a_force_controller_without_a_sensor_is_refused_before_running():
    model = robot_description("panda").build_model()
    with pytest.raises(RoboctlError, match=r"requires .*FT_SENSOR"):
        simulate(RigidBodyPlant(model), _ForceRecorder(), Setpoint(model.home), duration=0.1)
