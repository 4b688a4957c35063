"""MujocoPlant: torque actuation, friction, sensors, divergence, and agreement with the exact
rigid-body plant."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.errors import DimensionMismatch, NonFiniteValue, SimulationDiverged
from roboctl.models import Payload, ViscousCoulombFriction, robot_description
from roboctl.models.builtin import PANDA_FRICTION
from roboctl.plants import JointSensors, MujocoIntegrator, MujocoPlant, RigidBodyPlant


def test_mujoco_and_the_exact_plant_follow_the_same_trajectory(robot_name, rng):
    # Both integrate the same dynamics with classical RK4 at the same step, so the states
    # agree to round-off accumulated over 300 steps, far below the 1e-8 rad asked here. The
    # motion must stay clear of the joint limits: MuJoCo enforces them as hard stops, the
    # rigid-body plant has none.
    description = robot_description(robot_name)
    model = description.build_model()
    mujoco_plant = MujocoPlant(description, integrator=MujocoIntegrator.RK4)
    exact = RigidBodyPlant(model)
    q0, v0 = model.home, rng.uniform(-0.3, 0.3, model.dof)
    # Torques scaled by each joint's inertia: accelerations of a few rad/s² on every joint.
    tau = model.gravity(q0) + np.diag(model.mass_matrix(q0)) * rng.uniform(-3, 3, model.dof)
    mujoco_plant.reset(q0, v0)
    exact.reset(q0, v0)
    for _ in range(300):
        a = mujoco_plant.step(tau)
        b = exact.step(tau)
        assert model.limits.contains_position(b.q)
    np.testing.assert_allclose(a.q, b.q, atol=1e-8)
    np.testing.assert_allclose(a.v, b.v, atol=1e-8)
    assert np.abs(a.q - q0).max() > 1e-2  # the arm did move


def test_torque_goes_straight_to_the_joints(panda):
    # One explicit Euler step: (v1 - v0) / h = ABA(q0, v0, τ).
    description = robot_description("panda")
    plant = MujocoPlant(description, integrator=MujocoIntegrator.EULER, timestep=1e-4)
    v0 = np.linspace(-0.5, 0.5, 7)
    plant.reset(panda.home, v0)
    tau = np.array([5.0, -3.0, 2.0, 1.0, 0.5, -0.5, 0.2])
    reading = plant.step(tau)
    expected = panda.forward_dynamics(panda.home, v0, tau)
    np.testing.assert_allclose((reading.v - v0) / 1e-4, expected, rtol=1e-9, atol=1e-9)


def test_gaz_friction_is_applied_as_the_published_law(panda):
    description = robot_description("panda")
    plant = MujocoPlant(
        description, friction=PANDA_FRICTION, integrator=MujocoIntegrator.EULER, timestep=1e-4
    )
    v0 = np.array([0.3, -0.2, 0.5, 0.1, -0.4, 0.6, 1.0])
    plant.reset(panda.home, v0)
    tau = panda.gravity(panda.home)
    reading = plant.step(tau)
    expected = panda.forward_dynamics(panda.home, v0, tau - PANDA_FRICTION.torque(v0))
    np.testing.assert_allclose((reading.v - v0) / 1e-4, expected, rtol=1e-9, atol=1e-9)


def test_viscous_and_coulomb_friction_slow_a_free_joint_and_stick_it():
    description = robot_description("planar2")
    # planar2's inertia is ~1-3 kg·m²: 3 N·m of Coulomb friction stops 2 rad/s in ~2 s.
    friction = ViscousCoulombFriction(viscous=np.array([3.0, 3.0]), coulomb=np.array([3.0, 3.0]))
    plant = MujocoPlant(description, friction=friction)
    plant.reset(np.zeros(2), np.array([2.0, -1.0]))
    speeds = []
    for _ in range(4000):
        speeds.append(np.abs(plant.step(np.zeros(2)).v).max())
    assert speeds[100] < speeds[0]
    # Coulomb friction stops the arm in finite time (pure viscous decay would not).
    assert speeds[-1] < 1e-3
    # A torque below the Coulomb level barely moves it from rest: MuJoCo's frictionloss is a
    # soft constraint and creeps, but by under 5% of what the frictionless arm travels.
    frictionless = MujocoPlant(description)
    for p in (plant, frictionless):
        p.reset(np.zeros(2))
        for _ in range(500):
            p.step(np.array([1.0, 1.0]))
    free_travel = np.abs(frictionless.ground_truth().q).max()
    assert np.abs(plant.ground_truth().q).max() < 0.05 * free_travel


def test_torques_are_clipped_and_reported():
    description = robot_description("panda")
    plant = MujocoPlant(description)
    plant.reset(description.build_model().home)
    reading = plant.step(np.array([200.0, -200.0, 10.0, 0.0, 20.0, -20.0, 1.0]))
    np.testing.assert_array_equal(reading.tau_applied, [87, -87, 10, 0, 12, -12, 1])


def test_encoders_quantise_and_add_seeded_noise():
    description = robot_description("panda")
    home = description.build_model().home
    resolution = 2 * np.pi / 2**14
    sensors = JointSensors(encoder_resolution=resolution, velocity_noise_std=0.01, seed=7)
    plant = MujocoPlant(description, sensors=sensors)
    first = plant.reset(home)
    np.testing.assert_allclose(first.q / resolution, np.round(first.q / resolution), atol=1e-9)
    assert np.abs(first.q - home).max() <= resolution / 2 + 1e-12
    readings = [plant.step(np.zeros(7)).v - plant.ground_truth().v for _ in range(2000)]
    assert np.std(readings) == pytest.approx(0.01, rel=0.05)
    # Same seed, same noise.
    again = MujocoPlant(description, sensors=sensors)
    again.reset(home)
    plant.reset(home)
    np.testing.assert_array_equal(again.step(np.zeros(7)).v, plant.step(np.zeros(7)).v)


def test_ground_truth_is_exact_while_readings_are_noisy():
    description = robot_description("planar2")
    plant = MujocoPlant(description, sensors=JointSensors(position_noise_std=1e-3, seed=1))
    reading = plant.reset(np.array([0.2, 0.3]))
    np.testing.assert_array_equal(plant.ground_truth().q, [0.2, 0.3])
    assert np.abs(reading.q - [0.2, 0.3]).max() > 0


def test_non_finite_torque_is_refused_and_nothing_is_applied():
    description = robot_description("panda")
    plant = MujocoPlant(description)
    home = description.build_model().home
    plant.reset(home)
    tau = np.zeros(7)
    tau[4] = np.nan
    with pytest.raises(NonFiniteValue, match=r"tau has non-finite entries at indices \[4\]"):
        plant.step(tau)
    assert plant.time == 0.0
    np.testing.assert_array_equal(plant.ground_truth().q, home)


def test_wrong_length_torque_is_a_dimension_mismatch():
    plant = MujocoPlant(robot_description("ur5"))
    plant.reset(np.zeros(6))
    with pytest.raises(DimensionMismatch, match=r"tau has shape \(7,\), expected \(6,\)"):
        plant.step(np.zeros(7))


def test_mujoco_bad_acceleration_raises_instead_of_resetting(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to ./MUJOCO_LOG.TXT
    description = robot_description("planar2")
    plant = MujocoPlant(description, apply_torque_limits=False)
    plant.reset(np.array([0.1, 0.2]))
    plant.step(np.zeros(2))
    with pytest.raises(SimulationDiverged, match="bad qacc") as info:
        plant.step(np.array([1e12, -1e12]))
    # The state reported is the last good one, not MuJoCo's reset state.
    np.testing.assert_allclose(info.value.q, [0.1, 0.2], atol=1e-9)


def test_control_timestep_is_configurable():
    plant = MujocoPlant(robot_description("planar2"), timestep=5e-4)
    plant.reset(np.zeros(2))
    plant.step(np.zeros(2), substeps=4)
    assert plant.timestep == 5e-4
    assert plant.time == pytest.approx(2e-3)
    with pytest.raises(ValueError, match="timestep"):
        MujocoPlant(robot_description("planar2"), timestep=0.0)


@pytest.mark.parametrize("robot", ["panda", "ur5", "iiwa14"])
def test_plant_side_model_error_matches_the_perturbed_model(robot, rng):
    # The plant's payload and mass scaling must be exactly what RobotModel.perturbed describes:
    # the two engines then agree on the perturbed M and h as they do on the nominal ones.
    description = robot_description(robot)
    model = description.build_model()
    payload = Payload(
        mass=2.0, com=np.array([0.01, -0.02, 0.05]), inertia=np.diag([1e-3, 2e-3, 3e-3])
    )
    plant = MujocoPlant(description, mass_scale=1.3, payload=payload)
    truth = model.perturbed(mass_scale=1.3, inertia_scale=1.3, payload=payload)
    for _ in range(20):
        q = model.home + rng.uniform(-0.5, 0.5, model.dof)
        v = rng.uniform(-1, 1, model.dof)
        plant.set_state(q, v)
        M = truth.mass_matrix(q)
        h = truth.nonlinear_effects(q, v)
        assert np.abs(plant.mass_matrix() - M).max() < 1e-8 * np.abs(M).max()
        assert np.abs(plant.bias_forces() - h).max() < 1e-8 * np.abs(h).max()
    # And the nominal controller model is now wrong by the payload's weight.
    assert np.abs(model.gravity(model.home) - truth.gravity(model.home)).max() > 1.0


@pytest.mark.parametrize("friction", [None, PANDA_FRICTION], ids=["direct", "explicit friction"])
def test_a_non_finite_torque_never_reaches_mujoco(friction):
    # Both paths into MuJoCo (straight into qfrc_applied, and the per-substep one of an
    # explicit friction law) check every entry before anything is written.
    description = robot_description("panda")
    plant = MujocoPlant(description, friction=friction)
    home = description.build_model().home
    plant.reset(home)
    plant.step(np.full(7, 0.5))
    applied_before = plant._data.qfrc_applied.copy()
    for bad in (np.inf, -np.inf, np.nan):
        tau = np.zeros(7)
        tau[2] = bad
        with pytest.raises(NonFiniteValue, match=r"indices \[2\]"):
            plant.step(tau)
        np.testing.assert_array_equal(plant._data.qfrc_applied, applied_before)
    assert plant.time == pytest.approx(1e-3)


def test_huge_finite_torques_are_clipped_exactly_to_the_limits():
    # A finite command, however large, is clipped (not refused): the reading reports exactly
    # np.clip of it, which is what MuJoCo was given.
    description = robot_description("panda")
    plant = MujocoPlant(description)
    plant.reset(description.build_model().home)
    tau = np.array([1e300, -1e300, 3.0, -2.5, 1e5, -1e5, 0.25])
    reading = plant.step(tau)
    limit = description.limits.torque_max
    np.testing.assert_array_equal(reading.tau_applied, np.clip(tau, -limit, limit))
    assert reading.tau_applied is not plant._data.qfrc_applied  # the reading's own copy


def test_a_runaway_velocity_is_divergence():
    # 2000 rad/s on one joint is past MAX_PLAUSIBLE_SPEED (1000 rad/s) but far below MuJoCo's
    # own bad-velocity threshold (1e10): the plant's check, not MuJoCo's, must catch it.
    plant = MujocoPlant(robot_description("planar2"), apply_torque_limits=False)
    plant.reset(np.zeros(2), np.array([2000.0, 0.0]))
    with pytest.raises(SimulationDiverged, match="runaway velocity"):
        plant.step(np.zeros(2))
