"""The device laws (roboctl.batch.warp_laws) against the NumPy batched laws on the same
MuJoCo Warp worlds' own terms, on Warp's CPU device here (CI has no GPU) and on CUDA when
``benchmarks/gpu_check.py`` runs this file with ``ROBOCTL_WARP_DEVICE=cuda``.

Both sides read the same float32 terms (``M``, ``h`` and ``g`` from MuJoCo Warp at the same
float32 state), so they differ only in the law's own arithmetic: float32 on the device,
float64 on the host. Each bound below is that rounding: a float32 operation rounds its result
to within ε32/2 relative, and a sum of k products rounds k times, so a result is within
(k + 1) ε32 of the exact value times the sum of the magnitudes of what it adds up (its terms'
absolute values), doubled for the inputs' own rounding (gains and reference to float32).
"""

from __future__ import annotations

import itertools
import os

import numpy as np
import pytest
import warp as wp

from roboctl.batch.laws import (
    BatchedComputedTorque,
    BatchedJointImpedance,
    BatchedPDGravity,
    BatchJointReference,
    SimulatorDynamics,
)
from roboctl.batch.plant import WorldPerturbation
from roboctl.batch.warp_laws import (
    DeviceComputedTorque,
    DeviceJointImpedance,
    DeviceJointReference,
    DevicePDGravity,
    DevicePolicyLaw,
)
from roboctl.batch.warp_plant import BatchedWarpPlant
from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.joint_impedance import (
    JointImpedanceFeedforward,
    JointImpedanceGains,
)
from roboctl.errors import DimensionMismatch
from roboctl.learning.env_config import ActionMode, EnvConfig
from roboctl.learning.numpy_actor import NumpyActor
from roboctl.learning.policy_interface import PolicyInterface, observation_scales
from roboctl.models.builtin import robot_description
from roboctl.models.robot_model import Payload

DEVICE = os.environ.get("ROBOCTL_WARP_DEVICE", "cpu")
EPS32 = float(np.finfo(np.float32).eps)
DOF = 7


@pytest.fixture(scope="module")
def plant() -> BatchedWarpPlant:
    worlds = [
        WorldPerturbation(),
        WorldPerturbation(mass_scale=1.2),
        WorldPerturbation(payload=Payload(mass=1.5)),
    ]
    return BatchedWarpPlant(robot_description("panda"), worlds, device=DEVICE)


def _state(plant: BatchedWarpPlant, seed: int):
    """A random state and reference of every world, as float32 values (host and device)."""
    rng = np.random.default_rng(seed)
    home = robot_description("panda").home
    N = plant.num_worlds
    q = (home + rng.uniform(-0.6, 0.6, (N, DOF))).astype(np.float32)
    v = rng.uniform(-1.5, 1.5, (N, DOF)).astype(np.float32)
    ref = [
        (home + rng.uniform(-0.6, 0.6, (N, DOF))).astype(np.float32),
        rng.uniform(-1.5, 1.5, (N, DOF)).astype(np.float32),
        rng.uniform(-5.0, 5.0, (N, DOF)).astype(np.float32),
    ]
    host = [x.astype(float) for x in (q, v, *ref)]
    device = DeviceJointReference.from_host(plant, *host[2:])
    on_device = [wp.array(x, device=plant.device) for x in (q, v)]
    return host, on_device, device


def _gains() -> list[PDGains]:
    rng = np.random.default_rng(1)
    return [PDGains(kp=rng.uniform(50, 400, DOF), kd=rng.uniform(5, 40, DOF)) for _ in range(3)]


def test_pd_gravity_is_the_numpy_law_to_float32_round_off(plant):
    (q, v, q_ref, v_ref, a_ref), (qd, vd), ref_d = _state(plant, 0)
    gains = _gains()
    expected = BatchedPDGravity(SimulatorDynamics(plant), gains).compute(
        q, v, BatchJointReference(q_ref, v_ref, a_ref)
    )
    tau = DevicePDGravity(plant, gains).compute(qd, vd, ref_d)
    assert isinstance(tau, wp.array)
    assert tau.device == plant.device
    kp, kd = np.array([g.kp for g in gains]), np.array([g.kd for g in gains])
    terms = np.abs(plant.gravity(q)) + np.abs(kp * (q_ref - q)) + np.abs(kd * (v_ref - v))
    # Three sums and two products: 5 roundings, doubled for the gains' own.
    np.testing.assert_array_less(np.abs(tau.numpy() - expected), 2 * 5 * EPS32 * terms + 1e-30)


def test_computed_torque_is_the_numpy_law_to_float32_round_off(plant):
    (q, v, q_ref, v_ref, a_ref), (qd, vd), ref_d = _state(plant, 1)
    gains = _gains()
    expected = BatchedComputedTorque(SimulatorDynamics(plant), gains).compute(
        q, v, BatchJointReference(q_ref, v_ref, a_ref)
    )
    tau = DeviceComputedTorque(plant, gains).compute(qd, vd, ref_d)
    kp, kd = np.array([g.kp for g in gains]), np.array([g.kd for g in gains])
    M, bias = plant.dynamics_terms(q, v)
    a_terms = np.abs(a_ref) + np.abs(kp * (q_ref - q)) + np.abs(kd * (v_ref - v))
    terms = np.einsum("nij,nj->ni", np.abs(M), a_terms) + np.abs(bias)
    # The outer loop's 5 roundings, then M a's 2n and the bias sum's 1, doubled.
    np.testing.assert_array_less(
        np.abs(tau.numpy() - expected), 2 * (5 + 2 * DOF + 1) * EPS32 * terms
    )


@pytest.mark.parametrize("feedforward", list(JointImpedanceFeedforward))
def test_joint_impedance_is_the_numpy_law_to_float32_round_off(plant, feedforward):
    (q, v, q_ref, v_ref, a_ref), (qd, vd), ref_d = _state(plant, 2)
    gains = JointImpedanceGains(stiffness=np.full(DOF, 200.0), damping=np.full(DOF, 25.0))
    expected = BatchedJointImpedance(SimulatorDynamics(plant), gains, feedforward=feedforward)
    expected_tau = expected.compute(q, v, BatchJointReference(q_ref, v_ref, a_ref))
    tau = DeviceJointImpedance(plant, gains, feedforward=feedforward).compute(qd, vd, ref_d)
    terms = np.abs(200.0 * (q_ref - q)) + np.abs(25.0 * (v_ref - v)) + np.abs(plant.gravity(q))
    if feedforward is JointImpedanceFeedforward.PD_PLUS:
        M, h_plus = plant.dynamics_terms(q, v + v_ref)
        _, h_minus = plant.dynamics_terms(q, v - v_ref)
        terms = terms + np.einsum("nij,nj->ni", np.abs(M), np.abs(a_ref))
        terms = terms + np.abs(h_plus) + np.abs(h_minus)
    # M a_d's 2n roundings, the feedforward's 3 sums and the PD part's 5, doubled.
    np.testing.assert_array_less(
        np.abs(tau.numpy() - expected_tau), 2 * (2 * DOF + 8) * EPS32 * terms + 1e-30
    )


def _actor(interface: PolicyInterface, seed: int) -> NumpyActor:
    rng = np.random.default_rng(seed)
    sizes = (interface.observation_size, 32, 32, DOF)
    weights = [rng.normal(0, 1 / np.sqrt(a), (b, a)) for a, b in itertools.pairwise(sizes)]
    biases = [rng.normal(0, 0.1, b) for b in sizes[1:]]
    return NumpyActor(weights, biases, ["Tanh", "ReLU"], squash=False)


def _bound_through(actor: NumpyActor, x: np.ndarray, x_error: np.ndarray) -> np.ndarray:
    """An upper bound on the float32 network's output error: each layer adds the rounding of
    its sums, (fan-in + 2) ε32 of Σ|W||x| + |b| (the +2 the weights' and biases' own), to
    |W| times the error it was given; ReLU, tanh and the clip are 1-Lipschitz."""
    arrays = actor.to_arrays()
    layers = len(actor.activation_names) + 1
    error = x_error
    for i in range(layers):
        w, b = arrays[f"layers.{i}.weight"], arrays[f"layers.{i}.bias"]
        rounding = (w.shape[1] + 2) * EPS32 * (np.abs(x) @ np.abs(w).T + np.abs(b))
        error = error @ np.abs(w).T + rounding
        x = x @ w.T + b
        if i < layers - 1:
            x = np.tanh(x) if actor.activation_names[i] == "Tanh" else np.maximum(x, 0.0)
    return error


@pytest.mark.parametrize(
    "mode", [ActionMode.RESIDUAL_PD_GRAVITY, ActionMode.RESIDUAL_COMPUTED_TORQUE, ActionMode.TORQUE]
)
def test_the_policy_law_is_the_numpy_policy_law_to_float32_round_off(plant, mode):
    model = robot_description("panda").build_model()
    interface = PolicyInterface(EnvConfig(action_mode=mode), model)
    actor = _actor(interface, 4)
    law = DevicePolicyLaw(actor, interface, plant)
    (q, v, q_ref, v_ref, a_ref), (qd, vd), ref_d = _state(plant, 3)
    # The observation: two roundings of each block's difference and scale, and the home
    # position's own (its error is absolute, not relative to a difference that may cancel).
    observations = law.observe(qd, vd, ref_d).numpy()
    expected = interface.observe_batch(q, v, q_ref, v_ref, a_ref).astype(float)
    home = np.abs(np.tile(model.home, (plant.num_worlds, 1)))
    operands = np.concatenate(
        [np.abs(q) + home, np.abs(v), np.abs(q_ref) + np.abs(q), np.abs(v_ref) + np.abs(v),
         np.abs(v_ref), np.abs(a_ref)], axis=1,
    )  # fmt: skip
    inverse_scale = np.repeat(1.0 / np.asarray(observation_scales(interface.config)), DOF)
    bound = 2 * EPS32 * (operands * inverse_scale + np.abs(expected))
    np.testing.assert_array_less(np.abs(observations - expected), bound)
    # The actor on that same observation: the network's own rounding.
    actions = law.actions(law.observe(qd, vd, ref_d)).numpy()
    bound = _bound_through(actor, observations.astype(float), np.zeros_like(observations))
    np.testing.assert_array_less(np.abs(actions - actor(observations)), bound)
    # The torque: the action map on the device's actions, with the base law on the host.
    tau = law.compute(qd, vd, ref_d).numpy()
    expected_tau = np.clip(actions.astype(float), -1, 1) * interface.action_torque_scale
    terms = np.abs(expected_tau)
    base = interface.base
    if base is not None:
        dynamics = SimulatorDynamics(plant)
        reference = BatchJointReference(q_ref, v_ref, a_ref)
        kp, kd = base.gains.for_dof(DOF).kp, base.gains.for_dof(DOF).kd
        pd = np.abs(kp * (q_ref - q)) + np.abs(kd * (v_ref - v))
        if mode is ActionMode.RESIDUAL_PD_GRAVITY:
            expected_tau += BatchedPDGravity(dynamics, base.gains).compute(q, v, reference)
            terms = terms + np.abs(plant.gravity(q)) + pd
        else:
            expected_tau += BatchedComputedTorque(dynamics, base.gains).compute(q, v, reference)
            M, bias = plant.dynamics_terms(q, v)
            terms = terms + np.einsum("nij,nj->ni", np.abs(M), np.abs(a_ref) + pd) + np.abs(bias)
    # The base law's bound (computed torque's, the larger) and the action map's 2 roundings.
    np.testing.assert_array_less(
        np.abs(tau - expected_tau), 2 * (5 + 2 * DOF + 3) * EPS32 * terms + 1e-30
    )


def test_a_device_loop_tracks_with_nothing_leaving_the_device(plant):
    # PD + gravity from rest towards a held target: every array the loop passes on is a Warp
    # array on the plant's device, and the error falls as the closed loop says it must. The
    # gains are critically damped at ω = 10 rad/s on the inertia's diagonal, so a decoupled
    # joint's error after 0.3 s is (1 + ωt) e^(−ωt) = 0.20 of the start; the coupled arm and
    # the heavier worlds lag that, so the test asks for half.
    model = robot_description("panda").build_model()
    target = model.home + 0.1
    plant.reset(np.tile(model.home, (plant.num_worlds, 1)))
    law = DevicePDGravity(plant, PDGains.critically_damped(model, natural_frequency=10.0))
    zero = np.zeros(DOF)
    ref = DeviceJointReference.from_host(plant, target, zero, zero)
    state = plant.step_device(np.zeros((plant.num_worlds, DOF)))
    start = np.abs(target - state.q.numpy()).max()
    for _ in range(300):
        tau = law.compute(state.q, state.v, ref)
        assert isinstance(tau, wp.array)
        assert tau.device == plant.device
        state = plant.step_device(tau)
    assert np.abs(target - state.q.numpy()).max() < 0.5 * start


def test_device_arrays_of_the_wrong_shape_or_place_are_refused(plant):
    law = DevicePDGravity(plant, _gains()[0])
    (_, _, *_), (qd, vd), ref_d = _state(plant, 5)
    short = wp.zeros((plant.num_worlds, DOF - 1), dtype=wp.float32, device=plant.device)
    with pytest.raises(DimensionMismatch, match="q has shape"):
        law.compute(short, vd, ref_d)
    doubles = wp.zeros((plant.num_worlds, DOF), dtype=wp.float64, device=plant.device)
    with pytest.raises(ValueError, match="v must be float32"):
        law.compute(qd, doubles, ref_d)
    with pytest.raises(DimensionMismatch, match="kp"):
        DevicePDGravity(plant, _gains()[:2])
