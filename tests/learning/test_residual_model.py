"""The learned residual ``τ − τ_model``: exact where the truth lies in its span, a large gain on
held-out data where it does not, and Jacobians correct for MPC's linearisation."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.computed_torque import (
    ComputedTorqueController,
)
from roboctl.errors import DimensionMismatch
from roboctl.learning.identification import JointMotionSamples
from roboctl.learning.residual_model import (
    ResidualDynamicsModel,
    ResidualInputs,
    ResidualSettings,
)
from roboctl.models import load_robot
from roboctl.models.friction import SigmoidFriction, ViscousCoulombFriction
from roboctl.models.robot_model import Payload
from roboctl.plants import RigidBodyPlant
from roboctl.runtime import simulate
from roboctl.trajectories.fourier import FourierTrajectory

from ..conftest import random_configuration

PAYLOAD = Payload(3.0, (0.0, 0.0, 0.05))
#: Smooth friction of the kind Gaz et al. identified on panda (no stiction, so learnable).
FRICTION = SigmoidFriction(phi1=np.full(7, 0.5), phi2=np.full(7, 20.0), phi3=np.full(7, 0.05))


@pytest.fixture(scope="module")
def nominal():
    return load_robot("panda")


def excitation(nominal, truth, friction, seed=1, duration=10.0):
    """Noise-free samples of computed torque tracking a 0.1 Hz Fourier excitation (one
    period in 10 s, so no state repeats)."""
    trajectory = FourierTrajectory.random_within_limits(
        nominal.limits, 5, 0.1, seed, q0=nominal.home
    )
    plant = RigidBodyPlant(truth, friction=friction)
    controller = ComputedTorqueController(nominal, PDGains.from_natural_frequency(20))
    log = simulate(plant, controller, trajectory, duration=duration)
    return JointMotionSamples.from_true_state(log, truth, friction=friction, stride=5)


def split(samples, block=50, every=4):
    """Hold out every ``every``-th block of ``block`` samples (0.25 s): interpolation, not a
    copy of neighbouring training samples."""
    index = np.arange(samples.q.shape[0])
    held = (index // block) % every == every - 1
    train = JointMotionSamples(*(x[~held] for x in samples))
    test = JointMotionSamples(*(x[held] for x in samples))
    return train, test


def test_a_residual_in_the_affine_span_is_recovered_exactly(nominal):
    # Viscous friction is linear in q̇: the affine part represents it exactly, so on
    # consistent data unregularised least squares recovers it and predicts it at states far
    # from the data. 3 s of excitation leave q and q̇ nearly collinear (cond Φ ≈ 3e6), so
    # rounding costs ≈ eps · 3e6 · (distance in standard deviations ≈ 10) ≈ 1e-8 N·m.
    friction = ViscousCoulombFriction(viscous=np.linspace(0.6, 0.1, 7), coulomb=np.zeros(7))
    samples = excitation(nominal, nominal, friction, duration=3.0)
    model = ResidualDynamicsModel.fit(nominal, samples, ResidualSettings(features=0, ridge=0.0))
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, v = random_configuration(nominal, rng), rng.uniform(-2, 2, 7)
        np.testing.assert_allclose(model.predict(q, v), friction.torque(v), atol=1e-7)


def test_residual_predicts_held_out_payload_and_friction_torques(nominal):
    # Payload (a 3 kg error in the last body: wrong M, C and g) and unmodelled smooth
    # friction. The residual of (q, q̇, q̈) must cut the nominal model's RMS torque error on
    # held-out blocks by 5× at least (the payload error is affine in q̈ and smooth in q).
    truth = nominal.perturbed(payload=PAYLOAD)
    train, test = split(excitation(nominal, truth, FRICTION))
    settings = ResidualSettings(features=200, inputs=ResidualInputs.STATE_AND_ACCELERATION)
    model = ResidualDynamicsModel.fit(nominal, train, settings)
    rigid = np.array(
        [nominal.inverse_dynamics(*x) for x in zip(test.q, test.v, test.a, strict=True)]
    )
    before = np.sqrt(np.mean((test.tau - rigid) ** 2))
    after = np.sqrt(np.mean((test.tau - rigid - model.predict_batch(test.q, test.v, test.a)) ** 2))
    assert after < before / 5


def test_jacobians_match_finite_differences(nominal):
    truth = nominal.perturbed(payload=PAYLOAD)
    samples = excitation(nominal, truth, FRICTION, duration=3.0)
    model = ResidualDynamicsModel.fit(nominal, samples)
    rng = np.random.default_rng(8)
    q, v = nominal.home + rng.uniform(-0.2, 0.2, 7), rng.uniform(-0.5, 0.5, 7)
    r, r_q, r_v = model.torque_and_jacobians(q, v)
    np.testing.assert_allclose(r, model.predict(q, v), atol=1e-12 * np.abs(r).max())
    h = 1e-6  # central differences: truncation ~h² ≈ 1e-12, rounding ~eps/h ≈ 1e-10
    for jacobian, offset in ((r_q, 0), (r_v, 7)):
        numeric = np.empty((7, 7))
        for i in range(7):
            step = np.zeros(14)
            step[offset + i] = h
            plus = model.predict(q + step[:7], v + step[7:])
            minus = model.predict(q - step[:7], v - step[7:])
            numeric[:, i] = (plus - minus) / (2 * h)
        np.testing.assert_allclose(jacobian, numeric, atol=1e-6 * np.abs(numeric).max())


def test_bad_input_is_refused_in_one_line(nominal):
    with pytest.raises(ValueError, match="features must be a non-negative integer"):
        ResidualSettings(features=-1)
    with pytest.raises(ValueError, match="length_scale must be positive"):
        ResidualSettings(length_scale=0.0)
    samples = excitation(nominal, nominal, None, duration=0.5)
    with pytest.raises(ValueError, match="samples for 1415 weights"):
        ResidualDynamicsModel.fit(nominal, samples, ResidualSettings(features=1400))
    with pytest.raises(DimensionMismatch, match=r"samples\.v"):
        ResidualDynamicsModel.fit(nominal, samples._replace(v=samples.v[:, :2]))
    accelerating = ResidualDynamicsModel.fit(
        nominal, samples, ResidualSettings(features=5, inputs=ResidualInputs.STATE_AND_ACCELERATION)
    )
    with pytest.raises(ValueError, match="pass the accelerations"):
        accelerating.predict(nominal.home, np.zeros(7))
    with pytest.raises(ValueError, match="MPC model needs a residual of"):
        accelerating.torque_and_jacobians(nominal.home, np.zeros(7))
