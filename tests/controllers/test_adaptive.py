"""Slotine–Li adaptive control against the claims theory makes for it."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.capability import Capability
from roboctl.controllers.controller import ReportsDiagnostics
from roboctl.controllers.joint.adaptive import (
    AdaptedParameters,
    AdaptiveController,
    AdaptiveGains,
    ParameterMap,
    slotine_li_regressor,
)
from roboctl.errors import DimensionMismatch, InvalidGains
from roboctl.models import Payload, RobotModel, load_robot
from roboctl.plants import JointSensors, RigidBodyPlant
from roboctl.runtime import RunLog, simulate
from roboctl.trajectories import Setpoint
from roboctl.types import JointReference, RobotState

from ..conftest import ROBOTS, random_configuration
from .test_conformance import check_controller

PERIOD = 1e-3  # [s] control period of every run here
PAYLOAD = Payload(mass=2.0, com=(0.0, 0.0, 0.05), inertia=np.diag([4e-3, 4e-3, 2e-3]))


class SumOfSines:
    """``q(t) = centre + Σ_k A_k sin(2π f_k t)`` per joint: a persistently exciting reference
    (local, so these tests do not depend on the Fourier trajectory module)."""

    provides = Capability.JOINT_REFERENCE

    def __init__(self, centre: np.ndarray, amplitudes: np.ndarray, frequencies: np.ndarray):
        self.centre = centre
        self.amplitudes = amplitudes  # [rad], (k, n)
        self.omega = 2 * np.pi * frequencies[:, None]  # [rad/s], (k, 1)

    @property
    def dof(self) -> int:
        return self.centre.size

    @property
    def duration(self) -> float:
        return np.inf

    def sample(self, t: float) -> JointReference:
        sin, cos, A, w = np.sin(self.omega * t), np.cos(self.omega * t), self.amplitudes, self.omega
        return JointReference(
            t=t,
            q=self.centre + (A * sin).sum(0),
            v=(A * w * cos).sum(0),
            a=-(A * w**2 * sin).sum(0),
        )


class SlotineLiReference:
    """Slotine & Li's ``q_d = (30°, 45°)(1 − cos 2πt)``."""

    provides = Capability.JOINT_REFERENCE
    amplitude = np.deg2rad([30.0, 45.0])  # [rad]
    dof = 2
    duration = np.inf

    def sample(self, t: float) -> JointReference:
        w = 2 * np.pi
        A = self.amplitude
        c, s = np.cos(w * t), np.sin(w * t)
        return JointReference(t=t, q=A * (1 - c), v=A * w * s, a=A * w * w * c)


def panda_excitation(model: RobotModel) -> SumOfSines:
    # Three incommensurate frequencies per joint around home; ±0.2 rad/s² peak per harmonic
    # keeps the arm within its limits and makes the payload's parameters observable.
    frequencies = np.array([0.2, 0.5, 0.9])  # [Hz]
    rng = np.random.default_rng(1)
    amplitudes = rng.uniform(-0.06, 0.06, (3, model.dof)) / frequencies[:, None]
    return SumOfSines(model.home, amplitudes, frequencies)


def sliding_variable(log: RunLog, bandwidth: np.ndarray) -> np.ndarray:
    """``s = ė + Λ e`` on the true state, (N, n)."""
    result: np.ndarray = (log.v_ref - log.v) + bandwidth * (log.q_ref - log.q)
    return result


# ------------------------------------------------------------------------------ the regressor


@pytest.mark.parametrize("robot", ROBOTS)
def test_regressor_gives_M_ar_plus_christoffel_C_vr_plus_g(robot, rng):
    model = load_robot(robot)
    pi = model.dynamic_parameters()
    for _ in range(20):
        q = random_configuration(model, rng)
        v, v_r, a_r = (rng.uniform(-2.0, 2.0, model.dof) for _ in range(3))
        Y = slotine_li_regressor(model, q, v, v_r, a_r)
        expected = model.mass_matrix(q) @ a_r + model.coriolis_matrix(q, v) @ v_r + model.gravity(q)
        # Torques are O(10–100) N·m; the three regressor calls and the sums lose ~1e-14.
        np.testing.assert_allclose(Y @ pi + model.armature * a_r, expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("robot", ROBOTS)
def test_christoffel_coriolis_is_a_symmetric_bilinear_form(robot, rng):
    # The premise of the polarisation: C(q, a) b = C(q, b) a, and C(q, w) w = h(q, w) − g(q).
    model = load_robot(robot)
    q = random_configuration(model, rng)
    a, b = rng.uniform(-2.0, 2.0, (2, model.dof))
    np.testing.assert_allclose(
        model.coriolis_matrix(q, a) @ b, model.coriolis_matrix(q, b) @ a, rtol=0, atol=1e-10
    )
    np.testing.assert_allclose(
        model.coriolis_matrix(q, a) @ a,
        model.nonlinear_effects(q, a) - model.gravity(q),
        rtol=0,
        atol=1e-10,
    )


def test_with_exact_parameters_the_law_is_feedforward_plus_damping_on_s(rng):
    model = load_robot("panda")
    gains = AdaptiveGains.defaults(model)
    controller = AdaptiveController(model, gains, control_period=PERIOD)  # θ̂(0) = π
    q, q_d = random_configuration(model, rng), random_configuration(model, rng)
    v, v_d, a_d = rng.uniform(-1.0, 1.0, (3, model.dof))
    state, ref = RobotState(0.0, q, v), JointReference(0.0, q_d, v_d, a_d)
    controller.reset(state)
    lam = gains.bandwidth
    v_r, a_r, s = v_d + lam * (q_d - q), a_d + lam * (v_d - v), (v_d - v) + lam * (q_d - q)
    expected = (
        model.mass_matrix(q) @ a_r
        + model.coriolis_matrix(q, v) @ v_r
        + model.gravity(q)
        + gains.damping * s
    )
    np.testing.assert_allclose(controller.compute(state, ref).tau, expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(controller.sliding_variable(state, ref), s, rtol=0, atol=1e-15)


# ----------------------------------------------------------------- Slotine & Li's two-link arm

L1 = 1.0  # [m] planar2's first link


def slotine_li_map(model: RobotModel) -> ParameterMap:
    """π(a) for Slotine & Li's a₁..a₄, the rest known.

    In planar2's joint frames the horizontal dynamics depend on π only through
    Izz₁ + m₂ l₁² (about joint 1), Izz₂ (about joint 2) and m₂ c₂ₓ, m₂ c₂ᵧ, with
    a₁ = Izz₁ + m₂ l₁² + Izz₂, a₂ = Izz₂, a₃ = l₁ m₂ c₂ₓ, a₄ = −l₁ m₂ c₂ᵧ (CoM 30° below the
    link). So Izz₁ = a₁ − a₂ − m₂ l₁² with m₂ known, and every other entry is known: at a = 0
    the offset alone exerts no torque.
    """
    offset = model.dynamic_parameters().copy()
    m2 = offset[10]
    offset[9] = -m2 * L1**2  # Izz₁ about joint 1
    offset[[11, 12, 19]] = 0.0  # m₂ c₂ₓ, m₂ c₂ᵧ, Izz₂
    basis = np.zeros((20, 4))
    basis[9, 0], basis[9, 1] = 1.0, -1.0
    basis[19, 1] = 1.0
    basis[11, 2] = 1.0 / L1
    basis[12, 3] = -1.0 / L1
    return ParameterMap(offset=offset, basis=basis)


def slotine_li_closed_form(q, v, v_r, a_r) -> np.ndarray:
    """Their 2×4 regressor (Applied Nonlinear Control, Example 9.2)."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    coriolis = v[1] * v_r[0] + v[0] * v_r[1] + v[1] * v_r[1]
    return np.array([
        [a_r[0], a_r[1], (2 * a_r[0] + a_r[1]) * c2 - coriolis * s2,
         (2 * a_r[0] + a_r[1]) * s2 + coriolis * c2],
        [0.0, a_r[0] + a_r[1], a_r[0] * c2 + v[0] * v_r[0] * s2,
         a_r[0] * s2 - v[0] * v_r[0] * c2],
    ])  # fmt: skip


def test_the_four_parameter_map_reproduces_slotine_and_li(rng):
    model = load_robot("planar2")
    mapping = slotine_li_map(model)
    a_true = np.array([3.34, 0.97, 1.04, 0.60])  # their values, to their two decimals
    a_fit = np.linalg.lstsq(mapping.basis, model.dynamic_parameters() - mapping.offset)[0]
    np.testing.assert_allclose(a_fit, a_true, atol=5e-3)
    for _ in range(20):
        q, v, v_r, a_r = rng.uniform(-3.0, 3.0, (4, 2))
        Y = slotine_li_regressor(model, q, v, v_r, a_r)
        np.testing.assert_allclose(Y @ mapping.basis, slotine_li_closed_form(q, v, v_r, a_r),
                                   rtol=0, atol=1e-12)  # fmt: skip
        np.testing.assert_allclose(Y @ mapping.offset, 0.0, rtol=0, atol=1e-12)


def run_slotine_li(gamma: np.ndarray) -> tuple[RunLog, AdaptiveController, RobotModel]:
    model = load_robot("planar2")
    gains = AdaptiveGains(bandwidth=20.0, damping=100.0, adaptation_gain=gamma)
    controller = AdaptiveController(
        model,
        gains,
        control_period=PERIOD,
        adapted=slotine_li_map(model),
        initial_estimate=np.zeros(4),
    )
    log = simulate(RigidBodyPlant(model), controller, SlotineLiReference(), duration=3.0)
    return log, controller, model


SLOTINE_LI_GAMMA = np.array([0.03, 0.05, 0.1, 0.3])


def test_adaptation_shrinks_the_tracking_error_of_slotine_and_lis_example():
    adaptive, _, _ = run_slotine_li(SLOTINE_LI_GAMMA)
    fixed, controller, _ = run_slotine_li(np.zeros(4))
    np.testing.assert_array_equal(controller.estimate_history, 0.0)  # Γ = 0: no adaptation
    last_second = slice(-1000, None)
    adaptive_error = np.abs(adaptive.joint_error[last_second]).max()
    fixed_error = np.abs(fixed.joint_error[last_second]).max()
    # Their Fig. 9.3 shows the error shrinking several-fold within 3 s; here ~12× (7.9e-3 vs
    # 9.8e-2 rad). Without adaptation the periodic error does not shrink at all.
    assert adaptive_error < fixed_error / 8
    assert np.abs(fixed.joint_error[last_second]).max() > 0.9 * np.abs(fixed.joint_error).max()


def test_lyapunov_function_decreases_by_the_dissipation_integral():
    # V = ½ sᵀMs + ½ ãᵀΓ⁻¹ã has V̇ = −sᵀ K_D s exactly in continuous time; the zero-order hold
    # and the Euler step of â add O(h) per unit time. Measured mismatch: 0.7% of the decrease.
    log, controller, model = run_slotine_li(SLOTINE_LI_GAMMA)
    mapping = slotine_li_map(model)
    a_true = np.linalg.lstsq(mapping.basis, model.dynamic_parameters() - mapping.offset)[0]
    s = sliding_variable(log, controller.gains.bandwidth)
    M = np.array([model.mass_matrix(q) for q in log.q])
    error = controller.estimate_history - a_true
    V = 0.5 * np.einsum("ki,kij,kj->k", s, M, s) + 0.5 * (error**2 / SLOTINE_LI_GAMMA).sum(1)
    dissipated = PERIOD * (controller.gains.damping * s[:-1] ** 2).sum()
    assert V[-1] < V[0]
    assert abs((V[0] - V[-1]) - dissipated) < 0.02 * dissipated
    # A wrong sign in the update law would make V grow: check the tick-by-tick picture too.
    assert np.diff(V).max() < 1e-4 * V[0]


# ------------------------------------------------------------------------ panda with a payload


def run_panda(adapted, gamma, *, duration=4.0, **options):
    model = load_robot("panda")
    plant = RigidBodyPlant(model.perturbed(payload=PAYLOAD))
    gains = AdaptiveGains.defaults(model, adaptation_gain=gamma)
    controller = AdaptiveController(model, gains, control_period=PERIOD, adapted=adapted,
                                    **options)  # fmt: skip
    log = simulate(plant, controller, panda_excitation(model), duration=duration)
    return log, controller, model


def test_payload_mass_is_identified_along_an_exciting_trajectory():
    log, controller, _ = run_panda(AdaptedParameters.PAYLOAD, 2.0)
    fixed, _, _ = run_panda(AdaptedParameters.PAYLOAD, 0.0)
    mass = controller.parameter_estimate[0]
    assert abs(mass - PAYLOAD.mass) < 0.1 * PAYLOAD.mass  # measured: 2.000 kg after 4 s
    assert controller.estimate_history[0, 0] == 0.0  # starts from no payload
    last_second = slice(-1000, None)
    error = np.abs(log.joint_error[last_second]).max()
    # Tracking converges: the last second's error is a fraction of the first's and of the
    # error the same law leaves without adaptation (measured 1.2e-3 vs 5.6e-2 rad).
    assert error < np.abs(log.joint_error[:1000]).max() / 10
    assert error < np.abs(fixed.joint_error[last_second]).max() / 10


def test_adapting_all_parameters_keeps_the_lyapunov_bound():
    # With θ̃ = π̂ − π, ½ θ̃ᵀΓ⁻¹θ̃ ≤ V(t) ≤ V(0): every estimate stays within
    # |π̂ − π| ≤ √(2 γ V(0)) of the truth. 2% covers the O(h) sampling terms.
    gamma = 2.0
    log, controller, model = run_panda(AdaptedParameters.ALL, gamma)
    truth = model.perturbed(payload=PAYLOAD)
    s = sliding_variable(log, controller.gains.bandwidth)
    M = np.array([truth.mass_matrix(q) for q in log.q])
    error = controller.estimate_history - truth.dynamic_parameters()
    V = 0.5 * np.einsum("ki,kij,kj->k", s, M, s) + 0.5 * (error**2).sum(1) / gamma
    assert V.max() <= 1.02 * V[0]
    assert np.linalg.norm(error, axis=1).max() <= np.sqrt(2 * gamma * 1.02 * V[0])
    assert np.abs(log.joint_error[-1000:]).max() < np.abs(log.joint_error[:1000]).max() / 5


def test_box_projection_keeps_the_estimate_inside_the_set():
    # The true payload is 2 kg: an upper bound of 1.5 kg must be reached and never crossed.
    lower = np.array([0.0, -0.5, -0.5, -0.5, -0.1, -0.1, -0.1, -0.1, -0.1, -0.1])
    upper = np.array([1.5, 0.5, 0.5, 0.5, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1])
    _, controller, _ = run_panda(AdaptedParameters.PAYLOAD, 2.0, duration=3.0,
                                 lower_bound=lower, upper_bound=upper)  # fmt: skip
    history = controller.estimate_history
    assert (history >= lower).all()
    assert (history <= upper).all()
    assert history[:, 0].max() == 1.5


def test_sigma_modification_bounds_the_drift_that_velocity_noise_causes():
    model = load_robot("panda")
    gamma, sigma = 2.0, 1.0
    drift = {}
    for leakage in (0.0, sigma):
        plant = RigidBodyPlant(model.perturbed(payload=PAYLOAD),
                               sensors=JointSensors(velocity_noise_std=0.2, seed=5))  # fmt: skip
        controller = AdaptiveController(model, AdaptiveGains.defaults(model, adaptation_gain=gamma),
                                        control_period=PERIOD, leakage=leakage)  # fmt: skip
        log = simulate(plant, controller, Setpoint(model.home), duration=3.0)
        history = controller.estimate_history - controller.initial_estimate
        drift[leakage] = np.linalg.norm(history, axis=1)
    # Without leakage, noise in s keeps pushing the estimate (measured: ~8/s, steadily).
    free = drift[0.0]
    assert free[-1] > 1.5 * free[len(free) // 2]
    # With it, x = θ̂ − θ̂(0) obeys x⁺ = (1 − hγσ) x + hγ Yᵀs: a leaky integrator, so
    # |xᵢ| ≤ max |(Yᵀs)ᵢ| / σ for every component, whatever the noise (hγσ = 0.002 ≤ 1).
    s = (log.v_ref - log.v_measured) + controller.gains.bandwidth * (log.q_ref - log.q_measured)
    forcing = np.array([
        slotine_li_regressor(model, q, v, v_r, a_r).T @ s_k
        for q, v, v_r, a_r, s_k in zip(
            log.q_measured, log.v_measured,
            log.v_ref + controller.gains.bandwidth * (log.q_ref - log.q_measured),
            log.a_ref + controller.gains.bandwidth * (log.v_ref - log.v_measured), s, strict=True,
        )
    ])  # fmt: skip
    history = controller.estimate_history - controller.initial_estimate
    assert (np.abs(history) <= np.abs(forcing).max(0) / sigma + 1e-12).all()
    leaky = drift[sigma]
    assert leaky[-1] < free[-1] / 3
    assert leaky[-1] < 1.2 * leaky[len(leaky) // 2]  # levelled off


# ---------------------------------------------------------------------- contract and options


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("adapted", list(AdaptedParameters))
def test_conforms_to_the_controller_contract(robot, adapted, rng):
    model = load_robot(robot)
    controller = AdaptiveController(model, AdaptiveGains.defaults(model), control_period=PERIOD,
                                    adapted=adapted)  # fmt: skip
    check_controller(controller, model, rng)


def test_reset_restores_the_initial_estimate_and_clears_the_history(rng):
    model = load_robot("ur5")
    controller = AdaptiveController(model, AdaptiveGains.defaults(model), control_period=PERIOD,
                                    adapted=AdaptedParameters.PAYLOAD)  # fmt: skip
    state = RobotState(0.0, model.home, np.zeros(6))
    ref = JointReference(0.0, model.home + 0.3, np.ones(6), np.ones(6))
    controller.reset(state)
    for _ in range(2000):  # past the first history buffer: it must grow, not overflow
        controller.compute(state, ref)
    assert controller.estimate_history.shape == (2000, 10)
    assert not np.array_equal(controller.parameter_estimate, np.zeros(10))
    # The engine logs the history through the declared diagnostics interface.
    assert isinstance(controller, ReportsDiagnostics)
    np.testing.assert_array_equal(
        controller.diagnostics()["parameter_estimate"], controller.estimate_history
    )
    for _ in range(2):
        controller.reset(state)
        np.testing.assert_array_equal(controller.parameter_estimate, np.zeros(10))
        assert controller.estimate_history.shape == (0, 10)
    with pytest.raises(DimensionMismatch):
        controller.reset(RobotState(0.0, np.zeros(5), np.zeros(5)))


def test_default_initial_estimate_is_the_nominal_model():
    model = load_robot("iiwa14")
    gains = AdaptiveGains.defaults(model)
    controller = AdaptiveController(model, gains, control_period=PERIOD)
    np.testing.assert_allclose(controller.parameter_estimate, model.dynamic_parameters(),
                               rtol=0, atol=1e-12)  # fmt: skip
    payload = AdaptiveController(model, gains, control_period=PERIOD,
                                 adapted=AdaptedParameters.PAYLOAD)  # fmt: skip
    np.testing.assert_allclose(payload.parameter_estimate, 0.0, atol=1e-12)
    np.testing.assert_allclose(payload.dynamic_parameter_estimate, model.dynamic_parameters(),
                               rtol=0, atol=1e-12)  # fmt: skip


def test_a_diagonal_gamma_matrix_equals_the_vector(rng):
    model = load_robot("panda")
    gamma = rng.uniform(0.5, 2.0, 10)
    runs = []
    for adaptation_gain in (gamma, np.diag(gamma)):
        gains = AdaptiveGains.defaults(model, adaptation_gain=1.0)
        gains = AdaptiveGains(bandwidth=gains.bandwidth, damping=gains.damping,
                              adaptation_gain=adaptation_gain)  # fmt: skip
        controller = AdaptiveController(model, gains, control_period=PERIOD,
                                        adapted=AdaptedParameters.PAYLOAD)  # fmt: skip
        state = RobotState(0.0, model.home, np.zeros(7))
        controller.reset(state)
        ref = JointReference(0.0, model.home + 0.1, np.ones(7), np.ones(7))
        runs.append([controller.compute(state, ref).tau for _ in range(5)])
    np.testing.assert_allclose(runs[0], runs[1], rtol=1e-13, atol=1e-12)
    assert not np.array_equal(runs[0][0], runs[0][-1])  # the estimate did move


def test_bad_gains_name_the_field():
    with pytest.raises(InvalidGains, match=r"'bandwidth'.*positive"):
        AdaptiveGains(bandwidth=-1.0, damping=1.0, adaptation_gain=1.0)
    with pytest.raises(InvalidGains, match=r"'damping'.*finite"):
        AdaptiveGains(bandwidth=1.0, damping=np.nan, adaptation_gain=1.0)
    with pytest.raises(InvalidGains, match=r"'adaptation_gain'.*non-negative"):
        AdaptiveGains(bandwidth=1.0, damping=1.0, adaptation_gain=[1.0, -1.0])
    with pytest.raises(InvalidGains, match=r"'adaptation_gain'.*symmetric"):
        AdaptiveGains(bandwidth=1.0, damping=1.0, adaptation_gain=[[1.0, 0.5], [0.0, 1.0]])
    with pytest.raises(InvalidGains, match=r"'adaptation_gain'.*semi-definite"):
        AdaptiveGains(bandwidth=1.0, damping=1.0, adaptation_gain=[[1.0, 2.0], [2.0, 1.0]])
    model = load_robot("panda")
    with pytest.raises(InvalidGains, match="'damping': has 3 entries for a robot with 7 joints"):
        AdaptiveController(model, AdaptiveGains(bandwidth=1.0, damping=np.ones(3),
                           adaptation_gain=1.0), control_period=PERIOD)  # fmt: skip
    with pytest.raises(InvalidGains, match="'adaptation_gain': has 4 entries for 70 adapted"):
        AdaptiveController(model, AdaptiveGains(bandwidth=1.0, damping=1.0,
                           adaptation_gain=np.ones(4)), control_period=PERIOD)  # fmt: skip
    with pytest.raises(InvalidGains, match="'bandwidth'"):
        AdaptiveGains.defaults(model, bandwidth=0.0)


def test_bad_options_are_refused_with_one_line_errors():
    model = load_robot("panda")
    gains = AdaptiveGains.defaults(model)
    payload = AdaptedParameters.PAYLOAD
    cases = [
        (dict(control_period=0.0), "control_period"),
        (dict(control_period=PERIOD, leakage=-1.0), "leakage"),
        (dict(control_period=PERIOD, adapted=payload, lower_bound=1.0), "outside"),
        (dict(control_period=PERIOD, adapted=payload, lower_bound=1.0, upper_bound=0.0),
         "exceeds"),
        (dict(control_period=PERIOD, adapted=payload, lower_bound=np.zeros(3)), "lower_bound"),
        (dict(control_period=PERIOD, adapted=slotine_li_map(load_robot("planar2"))),
         "2 bodies"),
    ]  # fmt: skip
    for options, message in cases:
        with pytest.raises(ValueError, match=message) as info:
            AdaptiveController(model, gains, **options)
        assert "\n" not in str(info.value)
    full = AdaptiveGains(bandwidth=1.0, damping=1.0, adaptation_gain=np.eye(10))
    with pytest.raises(ValueError, match="diagonal adaptation_gain"):
        AdaptiveController(model, full, control_period=PERIOD, adapted=payload, lower_bound=-1.0)
    with pytest.raises(ValueError, match="basis"):
        ParameterMap(offset=np.zeros(10), basis=np.zeros((9, 2)))
