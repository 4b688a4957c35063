"""The batched plant against N separate MujocoPlants (the single plant is the reference)."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.batch.plant import BatchedMujocoPlant, WorldPerturbation
from roboctl.errors import DimensionMismatch, NonFiniteValue, SimulationDiverged
from roboctl.models.builtin import robot_description
from roboctl.models.friction import ViscousCoulombFriction
from roboctl.models.robot_model import Payload
from roboctl.plants.delayed_plant import DelayedPlant, DelayStart
from roboctl.plants.mujoco_plant import MujocoPlant
from roboctl.plants.plant import SimulatedPlant
from roboctl.plants.sensors import JointSensors

#: Both sides run the same C code on the same numbers; what is left is summation order in
#: the constraint solver (rollout starts it cold, the plant warm: Newton's method ends on the
#: same active-set solution) — a few ulps of a state of order 1, grown over the run.
TOLERANCE = 1e-12
SUBSTEPS = 4
TICKS = 40


def _worlds(count: int, dof: int) -> list[WorldPerturbation]:
    """Heterogeneous worlds: every perturbation kind, cycled, with different values."""
    sigmoid = robot_description("panda").friction
    worlds = []
    for i in range(count):
        kind = i % 6
        worlds.append(
            WorldPerturbation(
                mass_scale=1.0 + 0.03 * (i % 5),
                payload=Payload(mass=0.2 * (1 + i % 3)) if kind in (1, 4) else None,
                friction=(
                    ViscousCoulombFriction(
                        viscous=np.full(dof, 0.2 + 0.01 * i), coulomb=np.full(dof, 0.3)
                    )
                    if kind == 2
                    else sigmoid
                    if kind == 3
                    else None
                ),
                delay_ticks=(i % 3) if kind in (4, 5) else 0,
                delay_start=DelayStart.ZERO_TORQUE if i % 2 else DelayStart.FIRST_COMMAND,
                sensors=(
                    JointSensors(position_noise_std=1e-4, velocity_noise_std=1e-3, seed=i)
                    if kind in (0, 5)
                    else JointSensors()
                ),
            )
        )
    return worlds


def _single(world: WorldPerturbation) -> SimulatedPlant:
    plant = MujocoPlant(
        robot_description("panda"),
        friction=world.friction,
        sensors=world.sensors,
        mass_scale=world.mass_scale,
        payload=world.payload,
    )
    if world.delay_ticks:
        return DelayedPlant(plant, world.delay_ticks, start=world.delay_start)
    return plant


def _law(q: np.ndarray, v: np.ndarray, target: np.ndarray, tick: int) -> np.ndarray:
    """A stiff PD with a pulse that drives the arm into its torque limits (clipping) and
    through zero velocity (Coulomb stick–slip)."""
    pulse = 40.0 * np.sin(0.7 * tick + np.arange(q.shape[-1]))
    return 300.0 * (target - q) - 20.0 * v + pulse


@pytest.mark.parametrize("count", [1, 7, 64])
def test_batch_equals_separate_plants(count: int) -> None:
    description = robot_description("panda")
    assert description.home is not None
    dof = description.dof
    worlds = _worlds(count, dof)
    batch = BatchedMujocoPlant(description, worlds, nthread=2)
    singles = [_single(w) for w in worlds]
    rng = np.random.default_rng(count)
    q0 = description.home + rng.uniform(-0.2, 0.2, (count, dof))
    target = description.home + 0.3
    reading = batch.reset(q0)
    single_readings = [p.reset(q0[i]) for i, p in enumerate(singles)]
    for tick in range(TICKS):
        if tick == TICKS // 2 and count > 1:
            # A partial reset (what a vector env's autoreset does) leaves the others running.
            again = np.arange(0, count, 2)
            reading = batch.reset(q0[again] + 0.05, worlds=again)
            for i in again:
                single_readings[i] = singles[i].reset(q0[i] + 0.05)
        for i, r in enumerate(single_readings):
            np.testing.assert_allclose(reading.q[i], r.q, rtol=0, atol=TOLERANCE)
            np.testing.assert_allclose(reading.v[i], r.v, rtol=0, atol=TOLERANCE)
            np.testing.assert_allclose(reading.tau_applied[i], r.tau_applied, atol=TOLERANCE)
            assert reading.t[i] == pytest.approx(r.t, abs=1e-12)
        tau = _law(reading.q, reading.v, target, tick)
        reading = batch.step(tau, SUBSTEPS)
        single_readings = [p.step(tau[i], SUBSTEPS) for i, p in enumerate(singles)]
        assert not reading.diverged.any()
    q_true, v_true = batch.ground_truth()
    for i, p in enumerate(singles):
        truth = p.ground_truth()
        np.testing.assert_allclose(q_true[i], truth.q, rtol=0, atol=TOLERANCE)
        np.testing.assert_allclose(v_true[i], truth.v, rtol=0, atol=TOLERANCE)
    # The run is not trivial: limits clipped some commands, and the arms moved.
    assert np.any(np.abs(reading.tau_applied) >= batch.torque_max - 1e-9)
    assert np.abs(q_true - q0).max() > 0.05
    batch.close()


def test_dynamics_terms_are_each_worlds_own() -> None:
    """M and bias come from each world's perturbed model: a heavier world has a larger M,
    exactly its single plant's."""
    description = robot_description("panda")
    assert description.home is not None
    worlds = [WorldPerturbation(), WorldPerturbation(mass_scale=1.5, payload=Payload(mass=2.0))]
    batch = BatchedMujocoPlant(description, worlds, nthread=0)
    q = np.tile(description.home, (2, 1))
    v = np.full((2, description.dof), 0.3)
    M, bias = batch.dynamics_terms(q, v)
    g = batch.gravity(q)
    for i, w in enumerate(worlds):
        plant = MujocoPlant(description, mass_scale=w.mass_scale, payload=w.payload)
        plant.set_state(q[i], v[i])
        np.testing.assert_array_equal(M[i], plant.mass_matrix())
        np.testing.assert_array_equal(bias[i], plant.bias_forces())
        plant.set_state(q[i], np.zeros(description.dof))
        np.testing.assert_array_equal(g[i], plant.bias_forces())
    assert M[1, 0, 0] > M[0, 0, 0]


def test_bad_commands_are_refused_before_stepping() -> None:
    description = robot_description("panda")
    assert description.home is not None
    batch = BatchedMujocoPlant(description, [WorldPerturbation()] * 2, nthread=0)
    batch.reset(description.home)
    with pytest.raises(DimensionMismatch):
        batch.step(np.zeros((3, description.dof)))
    tau = np.zeros((2, description.dof))
    tau[1, 2] = np.nan
    with pytest.raises(NonFiniteValue):
        batch.step(tau)
    assert (batch.time == 0.0).all()  # nothing was applied
    with pytest.raises(ValueError, match="at least one world"):
        BatchedMujocoPlant(description, [])


def test_set_world_refuses_a_delay_beyond_the_capacity() -> None:
    description = robot_description("panda")
    batch = BatchedMujocoPlant(description, [WorldPerturbation()] * 2, nthread=0, delay_capacity=2)
    batch.set_world(1, WorldPerturbation(delay_ticks=2, mass_scale=1.3))
    assert batch.worlds[1].mass_scale == 1.3
    with pytest.raises(ValueError, match="delay_capacity=3"):
        batch.set_world(0, WorldPerturbation(delay_ticks=3))


def test_a_blown_up_world_is_flagged_and_the_others_step_on() -> None:
    """A torque far past any limit (limits off) makes MuJoCo reset that world (bad qacc): the
    single plant raises, the batch flags the world and keeps the other equal to its plant."""
    description = robot_description("panda")
    assert description.home is not None
    batch = BatchedMujocoPlant(
        description, [WorldPerturbation()] * 2, nthread=0, apply_torque_limits=False
    )
    single = MujocoPlant(description, apply_torque_limits=False)
    batch.reset(description.home)
    single.reset(description.home)
    tau = np.zeros((2, description.dof))
    tau[0] = 1e14
    tau[1] = 5.0
    reading = batch.step(tau, SUBSTEPS)
    expected = single.step(tau[1], SUBSTEPS)
    np.testing.assert_array_equal(reading.diverged, [True, False])
    np.testing.assert_allclose(reading.q[1], expected.q, rtol=0, atol=TOLERANCE)
    with pytest.raises(SimulationDiverged):
        MujocoPlant(description, apply_torque_limits=False).step(tau[0], SUBSTEPS)
