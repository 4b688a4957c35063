"""Batched laws against the single-robot laws, row by row, and the two dynamics sources against
each other."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.batch.laws import (
    BatchedComputedTorque,
    BatchedJointImpedance,
    BatchedPDGravity,
    BatchedPolicyLaw,
    BatchJointReference,
    ModelDynamics,
    SimulatorDynamics,
)
from roboctl.batch.plant import BatchedMujocoPlant, WorldPerturbation
from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.computed_torque import ComputedTorqueController
from roboctl.controllers.joint.joint_impedance import (
    JointImpedanceController,
    JointImpedanceFeedforward,
    JointImpedanceGains,
)
from roboctl.controllers.joint.pd_gravity import FrictionVelocity, PDGravityController
from roboctl.learning.action_mode import ActionMode
from roboctl.learning.env_config import EnvConfig
from roboctl.learning.numpy_actor import NumpyActor
from roboctl.learning.policy_controller import PolicyController
from roboctl.learning.policy_interface import PolicyInterface
from roboctl.models.builtin import load_robot, robot_description
from roboctl.models.robot_model import Payload, RobotModel
from roboctl.types import FloatArray, JointReference, RobotState

#: Same formulas in the same order on the same numbers; what is left is the summation order of
#: the batched matrix–vector products (a few ulps of torques of order 100 N·m, ~1e-13).
TOLERANCE = 1e-12
N = 9


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return load_robot("panda")


def _batch(
    model: RobotModel, rng: np.random.Generator
) -> tuple[FloatArray, FloatArray, BatchJointReference]:
    n = model.dof
    q = model.home + rng.uniform(-0.4, 0.4, (N, n))
    v = rng.uniform(-1.0, 1.0, (N, n))
    ref = BatchJointReference(
        q=q + rng.uniform(-0.1, 0.1, (N, n)),
        v=rng.uniform(-1.0, 1.0, (N, n)),
        a=rng.uniform(-3.0, 3.0, (N, n)),
    )
    return q, v, ref


def _single(law: object, q: FloatArray, v: FloatArray, ref: BatchJointReference) -> FloatArray:
    rows = []
    for i in range(N):
        state = RobotState(t=0.0, q=q[i], v=v[i])
        rows.append(law.compute(state, JointReference(0.0, ref.q[i], ref.v[i], ref.a[i])).tau)  # type: ignore[attr-defined]
    return np.array(rows)


def _perturbed_models(model: RobotModel) -> list[RobotModel]:
    return [
        model.perturbed(mass_scale=1.0 + 0.05 * i, inertia_scale=1.0 + 0.05 * i) if i % 2 else model
        for i in range(N)
    ]


@pytest.mark.parametrize("per_world_models", [False, True])
def test_batched_laws_equal_single_laws(panda: RobotModel, per_world_models: bool) -> None:
    rng = np.random.default_rng(3)
    q, v, ref = _batch(panda, rng)
    models = _perturbed_models(panda) if per_world_models else [panda] * N
    dynamics = ModelDynamics(models if per_world_models else panda, N)
    friction = robot_description("panda").friction
    pd = PDGains.critically_damped(panda)
    ct = PDGains.from_natural_frequency(15.0)
    imp = JointImpedanceGains.defaults(panda)
    # One gain set per world for one law: a gain sweep runs as one batch.
    pd_each = [PDGains(kp=pd.kp * (1 + 0.1 * i), kd=pd.kd) for i in range(N)]
    cases = [
        (
            BatchedPDGravity(dynamics, pd_each),
            [PDGravityController(m, g) for m, g in zip(models, pd_each, strict=True)],
        ),
        (
            BatchedPDGravity(
                dynamics, pd, friction=friction, friction_velocity=FrictionVelocity.MEASURED
            ),
            [
                PDGravityController(
                    m, pd, friction=friction, friction_velocity=FrictionVelocity.MEASURED
                )
                for m in models
            ],
        ),
        (
            BatchedComputedTorque(dynamics, ct, friction=friction),
            [ComputedTorqueController(m, ct, friction=friction) for m in models],
        ),
        (BatchedJointImpedance(dynamics, imp), [JointImpedanceController(m, imp) for m in models]),
        (
            BatchedJointImpedance(dynamics, imp, feedforward=JointImpedanceFeedforward.GRAVITY),
            [
                JointImpedanceController(m, imp, feedforward=JointImpedanceFeedforward.GRAVITY)
                for m in models
            ],
        ),
    ]
    for batched, singles in cases:
        expected = np.array(
            [
                singles[i]
                .compute(
                    RobotState(t=0.0, q=q[i], v=v[i]),
                    JointReference(0.0, ref.q[i], ref.v[i], ref.a[i]),
                )
                .tau
                for i in range(N)
            ]
        )
        np.testing.assert_allclose(batched.compute(q, v, ref), expected, rtol=0, atol=TOLERANCE)
    # The worlds differ where their models do (the test would see a shared model).
    tau = cases[3][0].compute(q, v, ref)
    same_state = BatchedJointImpedance(dynamics, imp).compute(
        np.tile(q[0], (N, 1)),
        np.tile(v[0], (N, 1)),
        BatchJointReference(*(np.tile(x[0], (N, 1)) for x in ref)),
    )
    assert (np.ptp(same_state, axis=0).max() > 1e-3) == per_world_models
    assert np.isfinite(tau).all()


@pytest.mark.parametrize(
    "mode", [ActionMode.TORQUE, ActionMode.RESIDUAL_PD_GRAVITY, ActionMode.RESIDUAL_COMPUTED_TORQUE]
)
def test_batched_policy_equals_policy_controller(panda: RobotModel, mode: ActionMode) -> None:
    rng = np.random.default_rng(5)
    q, v, ref = _batch(panda, rng)
    interface = PolicyInterface(EnvConfig(robot="panda", action_mode=mode), panda)
    n, obs = panda.dof, interface.observation_size
    actor = NumpyActor(
        [rng.normal(0, 0.3, (16, obs)), rng.normal(0, 0.5, (n, 16))],
        [rng.normal(0, 0.1, 16), rng.normal(0, 0.1, n)],
        ["Tanh"],
        squash=False,
    )
    law = BatchedPolicyLaw(
        lambda o: np.array([actor(row) for row in o]), interface, ModelDynamics(panda, N)
    )
    expected = _single(PolicyController(actor, interface), q, v, ref)
    np.testing.assert_allclose(law.compute(q, v, ref), expected, rtol=0, atol=TOLERANCE)
    observations = law.action_map.observe(q, v, ref)
    for i in range(N):
        np.testing.assert_array_equal(
            observations[i],
            interface.observe(
                RobotState(t=0.0, q=q[i], v=v[i]), JointReference(0.0, ref.q[i], ref.v[i], ref.a[i])
            ),
        )


def test_simulator_terms_match_the_perturbed_models(panda: RobotModel) -> None:
    """Each world's MuJoCo terms are its own perturbed robot's: Pinocchio on the same
    perturbation agrees to the plant–model agreement bound (1e-8, relative), and the PD+
    feedforward by polarisation equals Pinocchio's Christoffel ``C q̇_d``."""
    description = robot_description("panda")
    scales = [1.0 + 0.1 * i for i in range(N)]
    payloads = [Payload(mass=0.5) if i % 3 == 0 else None for i in range(N)]
    plant = BatchedMujocoPlant(
        description,
        [WorldPerturbation(mass_scale=s, payload=p) for s, p in zip(scales, payloads, strict=True)],
        nthread=0,
    )
    models = [
        panda.perturbed(mass_scale=s, inertia_scale=s, payload=p)
        for s, p in zip(scales, payloads, strict=True)
    ]
    rng = np.random.default_rng(11)
    q, v, ref = _batch(panda, rng)
    simulator, pinocchio = SimulatorDynamics(plant), ModelDynamics(models)
    for name, sim, pin_ in [
        ("g", simulator.gravity(q), pinocchio.gravity(q)),
        ("ID", simulator.inverse_dynamics(q, v, ref.a), pinocchio.inverse_dynamics(q, v, ref.a)),
        ("PD+", simulator.pd_plus(q, v, ref.v, ref.a), pinocchio.pd_plus(q, v, ref.v, ref.a)),
    ]:
        scale = np.abs(pin_).max()
        assert np.abs(sim - pin_).max() <= 1e-8 * scale, name
    # Heavier worlds need more gravity torque: the terms are not the nominal robot's.
    g = simulator.gravity(np.tile(panda.home, (N, 1)))
    assert np.abs(g[-1]).max() > 1.5 * np.abs(g[1]).max()
