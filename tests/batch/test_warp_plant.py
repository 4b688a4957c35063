"""The MuJoCo Warp batch against N separate MujocoPlants, on Warp's CPU device here (CI has
no GPU) and on CUDA when ``benchmarks/gpu_check.py`` runs this file with
``ROBOCTL_WARP_DEVICE=cuda``."""

from __future__ import annotations

import os

import mujoco_warp as mjw
import numpy as np
import pytest
import torch
import warp as wp

from roboctl.batch.plant import WorldPerturbation
from roboctl.batch.warp_plant import BatchedWarpPlant, DeviceUnavailable
from roboctl.errors import DimensionMismatch, NonFiniteValue
from roboctl.models.builtin import robot_description
from roboctl.models.friction import ViscousCoulombFriction
from roboctl.models.robot_model import Payload
from roboctl.plants.delayed_plant import DelayedPlant, DelayStart
from roboctl.plants.mujoco_plant import MujocoPlant
from roboctl.plants.plant import SimulatedPlant
from roboctl.plants.sensors import JointSensors

#: The device the batch runs on; gpu_check.py sets "cuda".
DEVICE = os.environ.get("ROBOCTL_WARP_DEVICE", "cpu")
#: Worlds in the equivalence test: small on the (slow, serial) CPU device.
WORLDS = int(os.environ.get("ROBOCTL_WARP_WORLDS", "6"))
SUBSTEPS = 4
TICKS = 25
EPS32 = float(np.finfo(np.float32).eps)
#: Tolerance, in float32 epsilons per plant step taken. MuJoCo Warp rounds every number to
#: ε32 = 1.2e-7 relative; MujocoPlant (float64) is exact by comparison. Per plant step the
#: position update q += h·q̇ rounds q (|q| ≤ 3 rad on the Panda): 3 ε32. The velocity update
#: rounds q̇ (|q̇| ≤ 3 rad/s) and adds h·δq̈, where the acceleration's error is the solve's
#: condition number (κ(M) = 18 at home; 1e2 bounds it near there) times ε32 times |q̈|
#: (≤ 2e2 rad/s²: the torque limits over M's smallest eigenvalue): 3 + 1e-3·1e2·2e2 = 23 ε32.
#: Errors add up at most linearly over the k steps:
#: both sides get the same command (the batch's law output), so over this 0.1 s run they
#: separate only as fast as the open-loop arm does, whose gravity mode grows by
#: e^(0.1 s / √(0.5 m / g)) < 2 — the factor 2 below. The frictionloss constraint (Newton,
#: tolerance 1e-6 in MuJoCo Warp) ends on the same active set on both sides and adds no term.
Q_ULPS = 2 * 3.0
V_ULPS = 2 * 23.0


def _worlds(count: int, dof: int) -> list[WorldPerturbation]:
    """Heterogeneous worlds: every perturbation kind the GPU batch supports, cycled (the
    first one nominal, so every per-world field differs from the model put on the device)."""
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
                    if kind in (2, 5)
                    else None
                ),
                delay_ticks=(1 + i % 2) if kind in (3, 4, 5) else 0,
                delay_start=DelayStart.ZERO_TORQUE if i % 2 else DelayStart.FIRST_COMMAND,
            )
        )
    return worlds


def _plant(world: WorldPerturbation) -> MujocoPlant:
    return MujocoPlant(
        robot_description("panda"),
        friction=world.friction,
        mass_scale=world.mass_scale,
        payload=world.payload,
    )


def _single(world: WorldPerturbation) -> SimulatedPlant:
    plant = _plant(world)
    if world.delay_ticks:
        return DelayedPlant(plant, world.delay_ticks, start=world.delay_start)
    return plant


def _law(q: np.ndarray, v: np.ndarray, target: np.ndarray, tick: int) -> np.ndarray:
    """A stiff PD with a pulse that drives the arm into its torque limits (clipping)."""
    pulse = 40.0 * np.sin(0.7 * tick + np.arange(q.shape[-1]))
    return 300.0 * (target - q) - 20.0 * v + pulse


def test_batch_follows_separate_plants_to_float32_tolerance() -> None:
    description = robot_description("panda")
    assert description.home is not None
    dof = description.dof
    worlds = _worlds(WORLDS, dof)
    batch = BatchedWarpPlant(description, worlds, device=DEVICE)
    singles = [_single(w) for w in worlds]
    rng = np.random.default_rng(WORLDS)
    q0 = description.home + rng.uniform(-0.2, 0.2, (WORLDS, dof))
    target = description.home + 0.3
    reading = batch.reset(q0)
    single_readings = [p.reset(q0[i]) for i, p in enumerate(singles)]
    error = {"q": 0.0, "v": 0.0}
    for tick in range(TICKS):
        if tick == TICKS // 2 and WORLDS > 1:
            # A partial reset (a vector env's autoreset) leaves the others running.
            again = np.arange(0, WORLDS, 2)
            reading = batch.reset(q0[again] + 0.05, worlds=again)
            for i in again:
                single_readings[i] = singles[i].reset(q0[i] + 0.05)
        steps = max(tick * SUBSTEPS, 1)  # plant steps since the start (an upper bound)
        for i, r in enumerate(single_readings):
            for name, tolerance in (("q", Q_ULPS), ("v", V_ULPS)):
                mine, theirs = getattr(reading, name)[i], getattr(r, name)
                np.testing.assert_allclose(mine, theirs, rtol=0, atol=tolerance * EPS32 * steps)
                error[name] = max(error[name], float(np.abs(mine - theirs).max()) / steps)
            # Both sides receive the same command: float32 rounds it, then both clip it.
            np.testing.assert_allclose(reading.tau_applied[i], r.tau_applied, rtol=EPS32)
            assert reading.t[i] == pytest.approx(r.t, abs=EPS32 * steps * r.t)
        tau = _law(reading.q, reading.v, target, tick)
        reading = batch.step(tau, SUBSTEPS)
        single_readings = [p.step(tau[i], SUBSTEPS) for i, p in enumerate(singles)]
        assert not reading.diverged.any()
    # What the run reached, in units of the bound (gpu_check.py prints it with -s).
    q_error, v_error = error["q"] / EPS32, error["v"] / EPS32
    print(f"float32 error per plant step: q {q_error:.2f} ε32, v {v_error:.2f} ε32")
    q_true, _ = batch.ground_truth()
    # The run is not trivial: limits clipped some commands, and the arms moved.
    assert np.any(np.abs(reading.tau_applied) >= batch.torque_max - 1e-3)
    assert np.abs(q_true - q0).max() > 0.05


def test_each_worlds_model_rows_are_its_own_model_on_the_device() -> None:
    """Field mapping: the rows the batch writes per world equal what MuJoCo Warp makes of
    that world's own MjModel, and exactly the fields the perturbations touch vary."""
    description = robot_description("panda")
    dof = description.dof
    worlds = _worlds(6, dof)
    batch = BatchedWarpPlant(description, worlds, device=DEVICE)
    assert set(batch.batched_fields) == {
        "body_mass", "body_inertia", "body_ipos", "body_iquat", "body_subtreemass",
        "body_invweight0", "dof_invweight0", "dof_damping", "dof_frictionloss",
    }  # fmt: skip
    for i in (1, 2, 4):  # payload + mass, friction + mass, payload + delay + mass
        with wp.ScopedDevice(DEVICE):
            own = mjw.put_model(_plant(worlds[i]).mj_model)
        for name in batch.batched_fields:
            row = getattr(batch._model, name).numpy()[i]
            np.testing.assert_array_equal(row, getattr(own, name).numpy()[0], err_msg=name)


def test_dynamics_terms_are_each_worlds_own_to_float32_round_off() -> None:
    """M, bias and g per world against the world's own MujocoPlant. Tolerance: the terms come
    from one forward pass down the 7-joint chain and one back (composite inertias, Newton–
    Euler), each composition rounding once in float32: ≤ 2·7 roundings plus the float32
    inputs, 16 ε32 of the largest entry."""
    description = robot_description("panda")
    assert description.home is not None
    worlds = [WorldPerturbation(), WorldPerturbation(mass_scale=1.5, payload=Payload(mass=2.0))]
    batch = BatchedWarpPlant(description, worlds, device=DEVICE)
    rng = np.random.default_rng(3)
    q = description.home + rng.uniform(-1.0, 1.0, (2, description.dof))
    v = rng.uniform(-2.0, 2.0, (2, description.dof))
    M, bias = batch.dynamics_terms(q, v)
    g = batch.gravity(q)
    for i, world in enumerate(worlds):
        plant = _plant(world)
        plant.set_state(q[i], v[i])
        expected_M, expected_bias = plant.mass_matrix(), plant.bias_forces()
        plant.set_state(q[i], np.zeros(description.dof))
        expected_g = plant.bias_forces()
        for mine, theirs in ((M[i], expected_M), (bias[i], expected_bias), (g[i], expected_g)):
            np.testing.assert_allclose(mine, theirs, atol=16 * EPS32 * np.abs(theirs).max())
    assert M[1, 0, 0] > M[0, 0, 0]


def test_the_default_device_is_cuda_or_a_one_line_error() -> None:
    description = robot_description("panda")
    if wp.is_cuda_available():
        assert BatchedWarpPlant(description, [WorldPerturbation()]).device.is_cuda
    else:
        with pytest.raises(DeviceUnavailable, match="no CUDA device found") as error:
            BatchedWarpPlant(description, [WorldPerturbation()])
        assert "\n" not in str(error.value)
        assert "device='cpu'" in str(error.value)


def test_what_the_device_cannot_simulate_per_world_is_refused() -> None:
    description = robot_description("panda")
    sigmoid = description.friction  # Gaz's law: a host-side torque every plant step
    assert sigmoid is not None
    assert not isinstance(sigmoid, ViscousCoulombFriction)
    with pytest.raises(ValueError, match="only ViscousCoulombFriction"):
        BatchedWarpPlant(description, [WorldPerturbation(friction=sigmoid)], device=DEVICE)
    noisy = WorldPerturbation(sensors=JointSensors(position_noise_std=1e-4, seed=1))
    with pytest.raises(ValueError, match="ideal sensors only"):
        BatchedWarpPlant(description, [WorldPerturbation(), noisy], device=DEVICE)
    with pytest.raises(ValueError, match="at least one world"):
        BatchedWarpPlant(description, [], device=DEVICE)


def test_set_world_writes_its_rows_and_refuses_a_field_held_once() -> None:
    description = robot_description("panda")
    batch = BatchedWarpPlant(
        description,
        [WorldPerturbation(), WorldPerturbation(mass_scale=1.1)],
        device=DEVICE,
        delay_capacity=2,
    )
    batch.set_world(0, WorldPerturbation(mass_scale=1.3, delay_ticks=2))
    heavier = MujocoPlant(description, mass_scale=1.3).mj_model
    np.testing.assert_array_equal(
        batch._model.body_mass.numpy()[0], heavier.body_mass.astype(np.float32)
    )
    friction = ViscousCoulombFriction(viscous=np.full(7, 0.2), coulomb=np.zeros(7))
    with pytest.raises(ValueError, match="dof_damping"):
        batch.set_world(1, WorldPerturbation(friction=friction))
    with pytest.raises(ValueError, match="delay_capacity=3"):
        batch.set_world(1, WorldPerturbation(delay_ticks=3))


def test_bad_commands_are_refused_before_stepping() -> None:
    description = robot_description("panda")
    assert description.home is not None
    batch = BatchedWarpPlant(description, [WorldPerturbation()] * 2, device=DEVICE)
    batch.reset(description.home)
    with pytest.raises(DimensionMismatch):
        batch.step(np.zeros((3, description.dof)))
    tau = np.zeros((2, description.dof))
    tau[1, 2] = np.nan
    with pytest.raises(NonFiniteValue):
        batch.step(tau)
    with pytest.raises(NonFiniteValue):
        batch.step(torch.from_numpy(tau))
    assert (batch.time == 0.0).all()  # nothing was applied
    with pytest.raises(ValueError, match="float32"):
        batch.step(wp.zeros((2, description.dof), dtype=wp.float64, device=DEVICE))


def test_torch_commands_and_readings_stay_on_the_device() -> None:
    """A torch command on the device is used in place, the device readings are torch views
    (same memory), and the result equals the NumPy path's; a torch tensor elsewhere is host
    data. (Zero-copy on CUDA needs a CUDA build of torch; the rl extra pins the CPU one.)"""
    description = robot_description("panda")
    assert description.home is not None
    worlds = [WorldPerturbation(), WorldPerturbation(mass_scale=1.2)]
    via_torch = BatchedWarpPlant(description, worlds, device=DEVICE)
    via_host_torch = BatchedWarpPlant(description, worlds, device=DEVICE)
    via_numpy = BatchedWarpPlant(description, worlds, device=DEVICE)
    tau = np.linspace(-5.0, 5.0, 2 * description.dof).reshape(2, -1)
    for plant in (via_torch, via_host_torch, via_numpy):
        plant.reset(description.home)
    expected = via_numpy.step(tau, 3)
    from_host = via_host_torch.step(torch.from_numpy(tau), 3)
    np.testing.assert_array_equal(from_host.q, expected.q)
    if via_torch.device.is_cuda and not torch.cuda.is_available():
        with pytest.raises(DeviceUnavailable, match="torch build has no CUDA"):
            via_torch.step_device(tau, 3).torch()
        return
    on_device = torch.tensor(tau, dtype=torch.float32, device=wp.device_to_torch(DEVICE))
    reading = via_torch.step_device(on_device, 3)
    _, q, _, applied, diverged = reading.torch()
    assert q.data_ptr() == reading.q.ptr  # a view, not a copy
    assert q.shape == (2, description.dof)
    np.testing.assert_array_equal(q.cpu().numpy(), expected.q.astype(np.float32))
    np.testing.assert_array_equal(applied.cpu().numpy(), tau.astype(np.float32))
    assert not diverged.any()
    assert q[1, 1] != q[0, 1]  # the heavier arm sags differently


def test_a_blown_up_world_is_flagged_and_the_other_steps_on() -> None:
    description = robot_description("panda")
    assert description.home is not None
    batch = BatchedWarpPlant(
        description, [WorldPerturbation()] * 2, device=DEVICE, apply_torque_limits=False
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
    np.testing.assert_allclose(reading.q[1], expected.q, rtol=0, atol=Q_ULPS * EPS32 * SUBSTEPS)
