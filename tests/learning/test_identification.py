"""Base parameters and least-squares identification, against what the theory promises:
``Y π = Y_b K π`` at every state; exact data recover ``β`` to rounding; encoder noise moves
``β̂`` by what linear propagation of the noise through the differentiator predicts; and a
model built from ``β̂`` serves computed torque and MPC on a robot carrying an unknown payload.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import pytest

from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.computed_torque import (
    ComputedTorqueController,
)
from roboctl.controllers.joint.mpc import MPCController, MPCSettings
from roboctl.errors import DimensionMismatch
from roboctl.learning.base_parameters import BaseParameters
from roboctl.learning.identification import (
    JointMotionSamples,
    ZeroPhaseDifferentiator,
    identify,
)
from roboctl.models import load_robot
from roboctl.models.friction import ViscousCoulombFriction
from roboctl.models.robot_model import Payload
from roboctl.plants import RigidBodyPlant
from roboctl.plants.sensors import JointSensors
from roboctl.runtime import simulate
from roboctl.trajectories.fourier import FourierTrajectory
from roboctl.trajectories.setpoint import Setpoint

from ..conftest import ROBOTS, random_configuration

LOGGER = logging.getLogger(__name__)
PAYLOAD = Payload(3.0, (0.0, 0.0, 0.05))  # [kg, m in the tool frame]
PERIOD = 1e-3  # [s] control and logging period
#: Encoder: 2^18 counts/rev (quantum Δ ≈ 2.4e-5 rad) plus 1e-5 rad Gaussian noise.
ENCODER = JointSensors(encoder_resolution=2 * np.pi / 2**18, position_noise_std=1e-5, seed=3)
#: Per-sample position error std [rad]: Gaussian noise plus the quantisation's Δ²/12.
POSITION_NOISE = float(np.hypot(1e-5, 2 * np.pi / 2**18 / np.sqrt(12)))
#: Filter 10 Hz: ten times the excitation's highest harmonic (5 × 0.2 Hz).
DIFFERENTIATOR = ZeroPhaseDifferentiator(cutoff=10.0)
STRIDE = 5


@pytest.fixture(scope="module")
def nominal():
    return load_robot("panda")


@pytest.fixture(scope="module")
def truth(nominal):
    """The real robot: panda carrying a payload the nominal model does not know."""
    return nominal.perturbed(payload=PAYLOAD)


@pytest.fixture(scope="module")
def base(nominal):
    return BaseParameters(nominal)


def excitation_log(nominal, truth, sensors=None, friction=None, duration=10.0):
    """Computed torque (nominal model) tracking a 5-harmonic, 0.2 Hz Fourier excitation."""
    trajectory = FourierTrajectory.random_within_limits(nominal.limits, 5, 0.2, 1, q0=nominal.home)
    plant = RigidBodyPlant(truth, sensors=sensors, friction=friction)
    controller = ComputedTorqueController(nominal, PDGains.from_natural_frequency(20))
    return simulate(plant, controller, trajectory, duration=duration, control_period=PERIOD)


@pytest.fixture(scope="module")
def exact_log(nominal, truth):
    return excitation_log(nominal, truth)


@pytest.fixture(scope="module")
def noisy_log(nominal, truth):
    return excitation_log(nominal, truth, sensors=ENCODER)


# ------------------------------------------------------------------------- base parameters


@pytest.mark.parametrize("robot", ROBOTS)
def test_base_regressor_reproduces_every_torque(robot):
    # Y π = Y_b (K π) must hold at every state for every π (the regrouping is structural),
    # so check it at fresh random states, with random π, away from the QR's own samples.
    model = load_robot(robot)
    base = BaseParameters(model)
    rng = np.random.default_rng(11)
    assert base.pivots[base.count - 1] > 1e3 * base.tolerance  # a clear gap, not a close call
    assert base.pivots[base.count] < 1e-3 * base.tolerance
    for _ in range(5):
        q = random_configuration(model, rng)
        Y = model.torque_regressor(q, rng.uniform(-3, 3, model.dof), rng.uniform(-9, 9, model.dof))
        pi = rng.standard_normal(base.full_count)
        np.testing.assert_allclose(
            base.reduce(Y) @ base.of(pi), Y @ pi, atol=1e-10 * np.abs(Y).max()
        )
    # The count is the regressor's rank, found independently by SVD of other samples.
    stacked = np.vstack([
        model.torque_regressor(random_configuration(model, rng), rng.uniform(-2, 2, model.dof),
                               rng.uniform(-5, 5, model.dof))
        for _ in range(20 * model.dof)
    ])  # fmt: skip
    assert np.linalg.matrix_rank(stacked) == base.count


def test_full_parameters_are_the_least_norm_change_of_the_nominal(base, nominal, truth):
    beta = base.of(truth.dynamic_parameters())
    prior = nominal.dynamic_parameters()
    completed = base.full_parameters(beta, prior)
    np.testing.assert_allclose(base.of(completed), beta, atol=1e-10 * np.abs(beta).max())
    # Least norm: the change lies in the row space of K (orthogonal to what K cannot see).
    change = completed - prior
    in_row_space = base.K.T @ np.linalg.lstsq(base.K.T, change, rcond=None)[0]
    np.testing.assert_allclose(change, in_row_space, atol=1e-10 * np.abs(change).max())


# --------------------------------------------------------------------------- identification


def relative_errors(estimate, truth_value):
    return np.abs(estimate - truth_value) / np.abs(truth_value)


def test_noise_free_excitation_recovers_the_base_parameters(nominal, truth, base, exact_log):
    # Exact accelerations (the plant's own ABA at each tick) and exact torques: the system is
    # consistent, so least squares returns β to the rounding of the stacked regressor
    # (cond ≈ 1e2 × eps ≈ 1e-14). 1e-6 relative is the bar, with wide margin.
    samples = JointMotionSamples.from_true_state(exact_log, truth, stride=STRIDE)
    result = identify(nominal, samples, base=base)
    beta = base.of(truth.dynamic_parameters())
    assert relative_errors(result.beta, beta).max() < 1e-6
    assert result.residual_rms.max() < 1e-9  # [N·m]
    # The nominal's β differs: the payload is visible in the base parameters.
    assert relative_errors(base.of(nominal.dynamic_parameters()), beta).max() > 0.1


def test_friction_columns_recover_viscous_and_coulomb_friction(nominal, truth, base):
    friction = ViscousCoulombFriction(viscous=np.linspace(0.5, 0.1, 7), coulomb=np.full(7, 0.3))
    log = excitation_log(nominal, truth, friction=friction, duration=5.0)
    samples = JointMotionSamples.from_true_state(log, truth, friction=friction, stride=STRIDE)
    result = identify(nominal, samples, base=base, friction=True)
    # Consistent data again (sign(q̇) is exact where q̇ ≠ 0): rounding-level recovery.
    np.testing.assert_allclose(result.viscous, friction.viscous, rtol=1e-6)
    np.testing.assert_allclose(result.coulomb, friction.coulomb, rtol=1e-6)
    beta = base.of(truth.dynamic_parameters())
    assert relative_errors(result.beta, beta).max() < 1e-6


def noise_standard_deviations(base, nominal, truth, samples, steps):
    """First-order std of each β̂ᵢ caused by white position noise through the differentiator.

    ``β̂ − β ≈ −W⁺ e`` with ``e = M δq̈`` the equation error (δq and δq̇ enter through
    ∂τ/∂q and ∂τ/∂q̇, ≈ 50 and ≈ 2 N·m per unit, but δq̇ and δq are ≈ 50 and ≈ 1700 times
    smaller than δq̈ after this filter: their share is a few percent). ``δq̈ = G w`` with G
    the (self-adjoint in the interior) filter-and-second-difference operator, so
    ``Var β̂ᵢ = σ² Σₖ ‖G cᵢₖ‖²`` with ``cᵢₖ(t) = Σⱼ W⁺ᵢ,(t,j) M_jk(t)``.
    """
    W = np.concatenate(
        [base.reduce(nominal.torque_regressor(*x)) for x in zip(*samples[:3], strict=True)]
    )
    rows = samples.q.shape[0]
    C = np.linalg.pinv(W).reshape(base.count, rows, nominal.dof)
    M = np.array([truth.mass_matrix(q) for q in samples.q])
    weights = np.einsum("pij,ijk->pik", C, M)
    keep = DIFFERENTIATOR.interior(steps, PERIOD)
    index = np.arange(steps)[keep][::STRIDE]
    signal = np.zeros((steps, nominal.dof))
    variances = np.empty(base.count)
    for p in range(base.count):
        signal[index] = weights[p]
        variances[p] = (DIFFERENTIATOR.differentiate(signal, PERIOD)[2] ** 2).sum()
    return POSITION_NOISE * np.sqrt(variances)


def test_noise_gains_match_the_filtered_noise():
    # The closed-form gains against filtered white noise (50 × 9000 samples: ±1 % sampling).
    rng = np.random.default_rng(5)
    noise = rng.standard_normal((10_000, 50))
    smooth, rate, acceleration = DIFFERENTIATOR.differentiate(noise, PERIOD)
    measured = [x[500:-500].std() for x in (smooth, rate, acceleration)]
    np.testing.assert_allclose(measured, DIFFERENTIATOR.noise_gains(PERIOD), rtol=0.02)


def test_encoder_noise_moves_the_estimate_by_what_the_noise_predicts(
    nominal, truth, base, noisy_log
):
    # Accelerations by filtered double differentiation of the encoder positions, torques
    # re-timed for the hold and filtered alike. Split the error in two:
    # (1) the pipeline itself, on the true positions of the same run: bias of filtering and
    #     differencing, far below the noise's effect;
    # (2) the noise: β̂(q_measured) − β̂(q_true) must lie within 6 first-order standard
    #     deviations per parameter (6σ: the first-order model leaves out the δq, δq̇ terms and
    #     quantisation's dependence on the signal; 43 correlated parameters).
    samples = JointMotionSamples.from_measured_positions(noisy_log, DIFFERENTIATOR, stride=STRIDE)
    noisy = identify(nominal, samples, base=base)
    clean_log = dataclasses.replace(noisy_log, q_measured=noisy_log.q)
    clean = identify(
        nominal,
        JointMotionSamples.from_measured_positions(clean_log, DIFFERENTIATOR, stride=STRIDE),
        base=base,
    )
    beta = base.of(truth.dynamic_parameters())
    sigma = noise_standard_deviations(base, nominal, truth, samples, noisy_log.steps)
    bias = np.abs(clean.beta - beta)
    assert (bias < sigma).all()
    assert (np.abs(noisy.beta - clean.beta) < 6 * sigma).all()
    # What that means overall: β within 1e-3 of its norm (the payload shifted it by ≈ 5 %).
    assert np.linalg.norm(noisy.beta - beta) < 1e-3 * np.linalg.norm(beta)
    assert np.linalg.norm(base.of(nominal.dynamic_parameters()) - beta) > 0.05 * np.linalg.norm(
        beta
    )


def test_without_the_hold_correction_the_error_is_far_above_the_noise(
    nominal, truth, base, noisy_log
):
    # The check above can fail: the torque held over a tick lags the sampled motion by half
    # a tick. Logging each tick's torque one tick early makes the re-timed torque half a tick
    # early instead of right, an error of ½ T τ̇ (what ignoring the hold would cost): many σ.
    early = noisy_log.tau_applied.copy()
    early[:-1] = noisy_log.tau_applied[1:]
    log = dataclasses.replace(noisy_log, tau_applied=early)
    samples = JointMotionSamples.from_measured_positions(log, DIFFERENTIATOR, stride=STRIDE)
    shifted = identify(nominal, samples, base=base)
    beta = base.of(truth.dynamic_parameters())
    sigma = noise_standard_deviations(base, nominal, truth, samples, noisy_log.steps)
    assert (np.abs(shifted.beta - beta) / sigma).max() > 20


def test_identified_model_predicts_like_the_base_regressor(nominal, truth, base, exact_log):
    samples = JointMotionSamples.from_true_state(exact_log, truth, stride=STRIDE)
    result = identify(nominal, samples, base=base)
    model = result.robot_model(nominal)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = random_configuration(nominal, rng)
        v, a = rng.uniform(-1, 1, 7), rng.uniform(-3, 3, 7)
        expected = truth.inverse_dynamics(q, v, a)
        scale = np.abs(expected).max()
        np.testing.assert_allclose(
            result.predict_torque(nominal, q, v, a), expected, atol=1e-8 * scale
        )
        np.testing.assert_allclose(model.inverse_dynamics(q, v, a), expected, atol=1e-8 * scale)


# ------------------------------------------------- the identified model in closed loop


def final_tool_error(controller, nominal, truth):
    goal = nominal.home
    start = goal + 0.1 * np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0])
    log = simulate(RigidBodyPlant(truth), controller, Setpoint(goal), duration=1.5,
                   control_period=PERIOD, q0=start)  # fmt: skip
    target = truth.frame_pose(goal).translation
    return float(np.linalg.norm(truth.frame_pose(log.q[-1]).translation - target))


def test_identified_model_removes_the_payload_error_of_ct_and_mpc(nominal, truth, base, noisy_log):
    # Plant: panda + 3 kg payload. Computed torque and MPC on the nominal model hold the
    # setpoint with the offset M̂⁻¹ Δg / ω² (≈ 2 cm at the tool); on the model identified from
    # the noisy encoder log that offset shrinks with the identification error (β within 1e-3,
    # so ≈ 1e-3 of the payload's effect: tens of µm), under the 1 mm.
    samples = JointMotionSamples.from_measured_positions(noisy_log, DIFFERENTIATOR, stride=STRIDE)
    identified = identify(nominal, samples, base=base).robot_model(nominal)
    gains = PDGains.from_natural_frequency(20.0)
    settings = MPCSettings.defaults(nominal)
    rows = {
        "computed torque, true model": ComputedTorqueController(truth, gains),
        "computed torque, nominal model": ComputedTorqueController(nominal, gains),
        "computed torque, identified model": ComputedTorqueController(identified, gains),
        "MPC, true model": MPCController(truth, settings, control_period=PERIOD),
        "MPC, nominal model": MPCController(nominal, settings, control_period=PERIOD),
        "MPC, identified model": MPCController(identified, settings, control_period=PERIOD),
    }
    errors = {name: final_tool_error(c, nominal, truth) for name, c in rows.items()}
    table = "\n".join(f"  {name:36s} {1e3 * e:9.4f} mm" for name, e in errors.items())
    LOGGER.info("final tool error after 1.5 s, panda + 3 kg payload:\n%s", table)
    assert errors["computed torque, true model"] < 1e-6
    assert errors["MPC, true model"] < 1e-6
    assert errors["computed torque, nominal model"] > 5e-3
    assert errors["MPC, nominal model"] > 5e-3
    assert errors["MPC, identified model"] < 1e-3
    assert errors["computed torque, identified model"] < 1e-3
    assert errors["MPC, identified model"] < 0.05 * errors["computed torque, nominal model"]


# --------------------------------------------------------------------------- bad input


def test_bad_input_is_refused_in_one_line(nominal, exact_log):
    with pytest.raises(ValueError, match="cutoff must be a positive"):
        ZeroPhaseDifferentiator(cutoff=0.0)
    with pytest.raises(ValueError, match="below the Nyquist frequency 500 Hz"):
        ZeroPhaseDifferentiator(cutoff=600.0).filter(np.zeros((100, 7)), PERIOD)
    with pytest.raises(ValueError, match="stride must be a positive integer"):
        JointMotionSamples.from_true_state(exact_log, nominal, stride=0)
    samples = JointMotionSamples.from_true_state(exact_log, nominal, stride=50)
    with pytest.raises(DimensionMismatch, match=r"samples\.tau"):
        identify(nominal, samples._replace(tau=samples.tau[:, :3]))
    few = JointMotionSamples(*(x[:3] for x in samples))
    with pytest.raises(ValueError, match=r"determine only \d+ of 43") as refused:
        identify(nominal, few)
    assert "\n" not in str(refused.value)
