"""RigidBodyPlant: energy conservation, convergence order, divergence detection."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from roboctl.errors import SimulationDiverged
from roboctl.models import load_robot
from roboctl.plants import RigidBodyIntegrator, RigidBodyPlant

from ..conftest import random_configuration


def total_energy(model, q: np.ndarray, v: np.ndarray) -> float:
    """½ q̇ᵀ M q̇ (armature included) + potential energy [J]."""
    pm = model.pinocchio_model
    potential = pin.computePotentialEnergy(pm, pm.createData(), q)
    return float(0.5 * v @ model.mass_matrix(q) @ v + potential)


def test_unactuated_plant_conserves_energy(robot_name, rng):
    # RK4's local error is O(h⁵); over 2000 steps at 1 kHz the energy drift of an arm moving
    # at ~1 rad/s is ~1e-9 relative, well inside the 1e-6 the foundation promises.
    model = load_robot(robot_name)
    plant = RigidBodyPlant(model, timestep=1e-3, apply_torque_limits=False)
    q0 = random_configuration(model, rng)
    v0 = rng.uniform(-1.0, 1.0, model.dof)
    plant.reset(q0, v0)
    E0 = total_energy(model, q0, v0)
    # The potential's zero is arbitrary; measure drift against the energy that moves around.
    scale = max(abs(E0), 0.5 * v0 @ model.mass_matrix(q0) @ v0)
    worst = 0.0
    zero = np.zeros(model.dof)
    for _ in range(2000):
        plant.step(zero)
        state = plant.ground_truth()
        worst = max(worst, abs(total_energy(model, state.q, state.v) - E0) / scale)
    assert plant.time == pytest.approx(2.0)
    assert worst < 1e-6


def test_rk4_converges_at_fourth_order(rng):
    model = load_robot("panda")
    q0, v0 = model.home, rng.uniform(-1, 1, 7)
    tau = rng.uniform(-5, 5, 7)

    def final_q(h: float) -> np.ndarray:
        plant = RigidBodyPlant(model, timestep=h)
        plant.reset(q0, v0)
        plant.step(tau, substeps=round(0.2 / h))
        return plant.ground_truth().q

    reference = final_q(1e-4)
    e1 = np.abs(final_q(4e-3) - reference).max()
    e2 = np.abs(final_q(2e-3) - reference).max()
    assert e1 / e2 == pytest.approx(16.0, rel=0.25)


def test_semi_implicit_euler_keeps_energy_bounded(rng):
    model = load_robot("planar2")
    plant = RigidBodyPlant(model, integrator=RigidBodyIntegrator.SEMI_IMPLICIT_EULER)
    q0, v0 = np.array([0.1, 0.5]), np.array([1.0, -1.0])
    plant.reset(q0, v0)
    E0 = total_energy(model, q0, v0)
    energies = []
    for _ in range(5000):
        state = plant.step(np.zeros(2))
        energies.append(total_energy(model, state.q, state.v))
    # Symplectic: O(h) oscillation, no secular drift.
    assert np.abs(np.array(energies) - E0).max() / E0 < 1e-2
    assert abs(np.mean(energies[-1000:]) - np.mean(energies[:1000])) / E0 < 1e-3


def test_runaway_state_raises_simulation_diverged_with_time_and_state():
    model = load_robot("planar2")
    plant = RigidBodyPlant(model, apply_torque_limits=False)
    plant.reset(np.zeros(2))
    with pytest.raises(SimulationDiverged, match=r"t=0\.0+ s") as info:
        plant.step(np.array([1e300, 1e300]))
    assert info.value.q.shape == (2,)
    assert np.isfinite(info.value.v).all()


def test_torques_are_clipped_to_the_published_limits():
    model = load_robot("panda")
    plant = RigidBodyPlant(model)
    plant.reset(model.home)
    reading = plant.step(np.full(7, 500.0))
    np.testing.assert_array_equal(reading.tau_applied, model.limits.torque_max)
