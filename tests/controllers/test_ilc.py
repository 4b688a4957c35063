"""Iterative learning control: the feedforward wrapper and the update law.

The update law is checked against lifted-system theory on a 1-DOF loop, where one trial is
``q = q_free + Pq u`` exactly (the torque is held over each tick, so the zero-order-hold
discretisation is exact): the law must be the lifted law, contract when theory says it does,
and diverge when the gain breaks the low-frequency condition. Convergence on a 7-DOF arm is
in tests/runtime/test_trials.py.
"""

from __future__ import annotations

import itertools
from typing import NamedTuple

import numpy as np
import pytest
from scipy import linalg

from roboctl.controllers import Capability, PDGains, PDGravityController
from roboctl.controllers.joint.ilc import LearnedFeedforwardController
from roboctl.controllers.joint.ilc_update import IterativeLearningUpdate, LearningLaw
from roboctl.errors import DimensionMismatch, InvalidGains, NonFiniteValue, RoboctlError
from roboctl.models import load_robot, robot_description
from roboctl.plants import MujocoPlant
from roboctl.runtime import control_loop, simulate
from roboctl.trajectories import QuinticTrajectory
from roboctl.types import JointReference, Reference, RobotState, TorqueCommand

from ..conftest import random_configuration
from ..test_bad_input import one_line
from .test_conformance import check_controller

# --------------------------------------------------------------------- a lifted 1-DOF loop

H = 1e-3  # control period = plant step [s]
TICKS = 600  # 0.6 s trials: a 0.4 s quintic, then a hold
MASS = 1.0  # nominal joint inertia [kg·m²], what the gains were designed for
PLANT_MASS = 1.2 * MASS  # the real one: a 20 % inertia error
OMEGA = 20.0  # [rad/s]
KP, KD = OMEGA**2 * MASS, 2.0 * OMEGA * MASS  # critically damped on the nominal inertia
LOAD = 0.5  # unmodelled constant torque [N·m] (an uncompensated weight)


class SisoTrial(NamedTuple):
    """One logged trial of the 1-DOF loop, in the shape the update reads."""

    t: np.ndarray
    q_ref: np.ndarray
    v_ref: np.ndarray
    q_measured: np.ndarray
    v_measured: np.ndarray


def lifted_loop() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Reference ``(r, ṙ)`` and the lifted loop ``q = q_free + Pq u``, ``v = v_free + Pv u``.

    Plant ``PLANT_MASS q̈ = τ − LOAD`` with ``τ = KP (r − q) + KD (ṙ − v) + u`` held over
    each tick, discretised exactly (a double integrator under a zero-order hold).
    """
    t = np.arange(TICKS) * H
    s = np.clip(t / 0.4, 0.0, 1.0)
    r = s**3 * (10 - 15 * s + 6 * s**2)
    r_dot = s**2 * (30 - 60 * s + 30 * s**2) / 0.4
    A = np.array([[1.0, H], [0.0, 1.0]])
    B = np.array([H**2 / 2, H]) / PLANT_MASS
    K = np.array([KP, KD])
    x, free = np.zeros(2), np.empty((TICKS, 2))
    for j in range(TICKS):
        free[j] = x
        x = A @ x + B * (K @ (np.array([r[j], r_dot[j]]) - x) - LOAD)
    # Markov parameters of u → (q, v): zero at lag 0 (a torque moves the state a tick later).
    closed = A - np.outer(B, K)
    markov, column = np.zeros((TICKS, 2)), B.copy()
    for lag in range(1, TICKS):
        markov[lag] = column
        column = closed @ column
    Pq = linalg.toeplitz(markov[:, 0], np.zeros(TICKS))
    Pv = linalg.toeplitz(markov[:, 1], np.zeros(TICKS))
    return r, r_dot, free, Pq, Pv


R, R_DOT, FREE, PQ, PV = lifted_loop()


def trial(u: np.ndarray) -> SisoTrial:
    """Run the 1-DOF loop with feedforward ``u`` [N·m], (TICKS, 1)."""
    q = FREE[:, 0] + PQ @ u[:, 0]
    v = FREE[:, 1] + PV @ u[:, 0]
    column = lambda x: x.reshape(-1, 1)  # noqa: E731
    return SisoTrial(np.arange(TICKS) * H, column(R), column(R_DOT), column(q), column(v))


def advance(ticks: int) -> np.ndarray:
    """The lifted advance ``(S e)[j] = e[min(j + Δ, N − 1)]``, built independently."""
    S = np.zeros((TICKS, TICKS))
    for j in range(TICKS):
        S[j, min(j + ticks, TICKS - 1)] = 1.0
    return S


def q_filter_matrix(update: IterativeLearningUpdate) -> np.ndarray:
    """The update's Q-filter as an N×N matrix: the update of an identity table (N "joints")
    after an error-free trial is ``Q I``."""
    zeros = np.zeros((TICKS, TICKS))
    silent = SisoTrial(np.arange(TICKS) * H, zeros, zeros, zeros, zeros)
    return update.next_feedforward(np.eye(TICKS), silent)


def rms(log: SisoTrial) -> float:
    return float(np.sqrt(np.mean((log.q_ref - log.q_measured) ** 2)))


def learn(update: IterativeLearningUpdate, trials: int) -> tuple[list[np.ndarray], list[float]]:
    u, tables, errors = np.zeros((TICKS, 1)), [], []
    for _ in range(trials):
        log = trial(u)
        tables.append(u)
        errors.append(rms(log))
        u = update.next_feedforward(u, log)
    return tables, errors


# ---------------------------------------------------------------------------- update law


@pytest.mark.parametrize("law", list(LearningLaw))
def test_update_is_the_lifted_law(law):
    # With Q = I: u₁ = u₀ + Γp S e₀ (+ Γd S ė₀), so e₁ = (I − Pq Γp S) e₀ − Pq Γd S ė₀.
    gamma_d = KD if law is LearningLaw.PD else 0.0
    update = IterativeLearningUpdate(
        law=law, gamma_p=KP, gamma_d=gamma_d, advance_ticks=7, cutoff_hz=None
    )
    u0 = np.sin(np.arange(TICKS) * H * 5.0).reshape(-1, 1)
    log = trial(u0)
    S = advance(7)
    e, e_dot = R - log.q_measured[:, 0], R_DOT - log.v_measured[:, 0]
    u1 = update.next_feedforward(u0, log)
    np.testing.assert_allclose(u1[:, 0], u0[:, 0] + KP * S @ e + gamma_d * S @ e_dot, rtol=1e-12)
    e1 = R - trial(u1).q_measured[:, 0]
    predicted = (np.eye(TICKS) - KP * PQ @ S) @ e - gamma_d * PQ @ S @ e_dot
    np.testing.assert_allclose(e1, predicted, atol=1e-12)


def test_q_filter_is_zero_phase_low_pass_and_not_expansive():
    update = IterativeLearningUpdate(
        law=LearningLaw.P, gamma_p=KP, advance_ticks=0, cutoff_hz=10.0, filter_order=2
    )
    Q = q_filter_matrix(update)
    t = np.arange(TICKS) * H
    slow, fast = np.sin(2 * np.pi * 2.0 * t), np.sin(2 * np.pi * 100.0 * t)
    # Forward-backward Butterworth: |Q| = 1 / (1 + (f/fc)^(2·order)) and no phase shift.
    # At 2 Hz that is 1 − 1.6e-3; away from the ends (where the start-up transient lives).
    # Compared 200 ticks (9 time constants of the filter's poles) from the ends, where the
    # start-up transient has died out.
    interior = slice(200, TICKS - 200)
    np.testing.assert_allclose((Q @ slow)[interior], slow[interior] / (1 + 0.2**4), atol=1e-3)
    assert np.abs((Q @ fast)[interior]).max() < 2e-4  # 1 / (1 + 10⁴)
    # As a map on the whole trial it must not amplify: filtfilt's default odd-reflection
    # padding gives 3.1 here, which breaks the contraction argument below.
    assert np.linalg.norm(Q, 2) < 1.01


def fixed_point(update: IterativeLearningUpdate, learning: np.ndarray) -> tuple[np.ndarray, ...]:
    """Trial map ``u ↦ M u + c`` with ``M = Q (I − L P)``, its 2-norm, and its fixed point
    ``u∞`` with the error ``e∞`` it leaves (``learning`` is ``L P``)."""
    Q = q_filter_matrix(update)
    S = advance(update.advance_ticks)
    M = Q @ (np.eye(TICKS) - learning)
    signal = KP * S @ (R - FREE[:, 0])
    if update.law is LearningLaw.PD:
        signal = signal + KD * S @ (R_DOT - FREE[:, 1])
    u_inf = np.linalg.solve(np.eye(TICKS) - M, Q @ signal)
    return M, np.linalg.norm(M, 2), u_inf, R - FREE[:, 0] - PQ @ u_inf


@pytest.mark.parametrize("law", list(LearningLaw))
def test_q_filtered_law_is_a_contraction_and_converges_monotonically(law):
    # u_{k+1} − u∞ = Q (I − L P)(u_k − u∞): if ρ = ‖Q (I − L P)‖₂ < 1 the table converges
    # monotonically to u∞, at least by ρ per trial. The defaults are built to make it so:
    # P reads the error Δ h = 1/ω ahead, PD one tick ahead.
    update = IterativeLearningUpdate.matched_to_pd(
        PDGains(kp=KP, kd=KD), natural_frequency=OMEGA, control_period=H, law=law
    )
    S = advance(update.advance_ticks)
    learning = KP * S @ PQ + (KD * S @ PV if law is LearningLaw.PD else 0.0)
    _, rho, u_inf, e_inf = fixed_point(update, learning)
    assert update.advance_ticks == (50 if law is LearningLaw.P else 1)
    assert rho < 0.9
    tables, errors = learn(update, 10)
    distance = [np.linalg.norm(u[:, 0] - u_inf) for u in tables]
    for before, after in itertools.pairwise(distance):
        assert after <= rho * before * (1 + 1e-9)  # the bound, up to round-off
    # The error converges to e∞ monotonically too (not implied by the bound, but true here),
    # and e∞ — what the Q-filter does not let the law learn — is small.
    error_gap = [np.linalg.norm(R - trial(u).q_measured[:, 0] - e_inf) for u in tables]
    assert all(np.diff(error_gap) < 0)
    assert np.sqrt(np.mean(e_inf**2)) < 0.05 * errors[0]
    assert errors[-1] < 0.1 * errors[0]


def test_without_the_advance_the_p_law_is_not_a_contraction():
    # Δ = 0 pairs each torque with an error it has not yet caused: the loop's phase lag puts
    # |1 − L P| above one inside the Q-filter's band, and the lifted norm exceeds one.
    update = IterativeLearningUpdate(law=LearningLaw.P, gamma_p=KP, advance_ticks=0, cutoff_hz=10.0)
    assert np.linalg.norm(q_filter_matrix(update) @ (np.eye(TICKS) - KP * PQ), 2) > 1.0


def test_too_large_a_gain_without_q_filter_diverges():
    # At low frequency the loop is the static compliance 1/Kp, so each trial multiplies the
    # slow part of the error by 1 − Γ/Kp: Γ = 3 Kp doubles it, and no filter stops it.
    update = IterativeLearningUpdate(
        law=LearningLaw.P, gamma_p=3 * KP, advance_ticks=50, cutoff_hz=None
    )
    _, errors = learn(update, 10)
    assert all(np.diff(errors) > 0)
    # ×2 per trial only for the slowest components; over a 0.6 s trial the growth is
    # ×1.2-1.8 per trial, ×37 by trial 10.
    assert errors[-1] > 10 * errors[0]


@pytest.mark.parametrize(
    ("fields", "field", "match"),
    [
        ({"law": "p"}, "law", "LearningLaw.P, LearningLaw.PD"),
        ({"gamma_p": -1.0}, "gamma_p", "positive"),
        ({"gamma_p": [1.0, np.nan]}, "gamma_p", "finite"),
        ({"gamma_d": 1.0}, "gamma_d", "zero for a P-type law"),
        ({"law": LearningLaw.PD}, "gamma_d", "positive for a PD-type law"),
        ({"advance_ticks": -1}, "advance_ticks", "integer >= 0"),
        ({"advance_ticks": 2.5}, "advance_ticks", "integer >= 0"),
        ({"advance_ticks": True}, "advance_ticks", "integer >= 0"),
        ({"cutoff_hz": 0.0}, "cutoff_hz", "positive frequency"),
        ({"cutoff_hz": float("nan")}, "cutoff_hz", "positive frequency"),
        ({"filter_order": 0}, "filter_order", "integer >= 1"),
    ],
)
def test_bad_learning_gains_are_named(fields, field, match):
    arguments = {"law": LearningLaw.P, "gamma_p": 1.0, "advance_ticks": 1, "cutoff_hz": 5.0}
    with pytest.raises(InvalidGains, match=match) as info:
        IterativeLearningUpdate(**{**arguments, **fields})
    assert info.value.field == field
    one_line(info.value)


def test_update_rejects_mismatched_tables_and_filters():
    log = trial(np.zeros((TICKS, 1)))
    update = IterativeLearningUpdate(law=LearningLaw.P, gamma_p=KP, advance_ticks=1, cutoff_hz=5.0)
    with pytest.raises(DimensionMismatch, match=r"feedforward row has shape \(2,\)") as info:
        update.next_feedforward(np.zeros((TICKS, 2)), log)
    one_line(info.value)
    with pytest.raises(ValueError, match=r"shape \(599, 1\), expected \(600, 1\)") as info:
        update.next_feedforward(np.zeros((TICKS - 1, 1)), log)
    one_line(info.value)
    too_many = IterativeLearningUpdate(
        law=LearningLaw.P, gamma_p=[KP, KP], advance_ticks=1, cutoff_hz=5.0
    )
    with pytest.raises(InvalidGains, match="2 entries for a robot with 1 joints"):
        too_many.next_feedforward(np.zeros((TICKS, 1)), log)
    above_nyquist = IterativeLearningUpdate(
        law=LearningLaw.P, gamma_p=KP, advance_ticks=1, cutoff_hz=600.0
    )
    with pytest.raises(ValueError, match="not below the Nyquist frequency 500 Hz") as info:
        above_nyquist.next_feedforward(np.zeros((TICKS, 1)), log)
    one_line(info.value)
    short = SisoTrial(*(np.asarray(field)[:5] for field in log))
    with pytest.raises(ValueError, match="too short") as info:
        update.next_feedforward(np.zeros((5, 1)), short)
    one_line(info.value)


def test_matched_gains_rejects_bad_timing():
    with pytest.raises(InvalidGains, match="control_period"):
        IterativeLearningUpdate.matched_to_pd(PDGains(kp=KP, kd=KD), control_period=0.0)


# ------------------------------------------------------------------------------ wrapper


@pytest.fixture
def panda_pd():
    model = load_robot("panda")
    return model, PDGravityController(model, PDGains.critically_damped(model))


def random_ticks(model, rng, ticks: int):
    for k in range(ticks):
        state = RobotState(
            t=k * H, q=random_configuration(model, rng), v=rng.uniform(-1, 1, model.dof)
        )
        ref = JointReference(
            t=k * H,
            q=random_configuration(model, rng),
            v=rng.uniform(-1, 1, model.dof),
            a=rng.uniform(-1, 1, model.dof),
        )
        yield state, ref


def test_zero_feedforward_is_transparent(panda_pd, rng):
    model, feedback = panda_pd
    wrapped = LearnedFeedforwardController(feedback, np.zeros((20, model.dof)), H)
    for state, ref in random_ticks(model, rng, 30):  # past the table's end too
        np.testing.assert_array_equal(
            wrapped.compute(state, ref).tau, feedback.compute(state, ref).tau
        )
    # And over a whole closed-loop run: the same torques, tick for tick.
    description = robot_description("panda")
    motion = QuinticTrajectory(model.home, model.home + 0.2, duration=0.2)
    plain = simulate(MujocoPlant(description), feedback, motion, duration=0.3)
    wrapped = LearnedFeedforwardController(feedback, np.zeros((300, model.dof)), H)
    learned = simulate(MujocoPlant(description), wrapped, motion, duration=0.3)
    np.testing.assert_array_equal(learned.tau, plain.tau)


def test_adds_the_row_of_the_current_tick_and_holds_the_last(panda_pd, rng):
    model, feedback = panda_pd
    table = np.arange(10.0)[:, None] * np.linspace(1.0, 2.0, model.dof)  # row k = k·(1..2)
    wrapped = LearnedFeedforwardController(feedback, table, H)
    (state, ref), *_ = random_ticks(model, rng, 1)
    inner = feedback.compute(state, ref).tau

    def added(t: float) -> np.ndarray:
        return wrapped.compute(RobotState(t=t, q=state.q, v=state.v), ref).tau - inner

    for k in range(10):
        for jitter in (-0.4, 0.0, 0.4):  # rounding to the nearest tick
            np.testing.assert_allclose(added((k + jitter) * H), table[k], atol=1e-12)
    np.testing.assert_allclose(added(1.0), table[-1], atol=1e-12)  # held past the end
    np.testing.assert_allclose(added(-0.5), table[0], atol=1e-12)  # first row before t = 0


class NeedsForceSensing:
    """A stand-in feedback law that needs a force/torque sensor."""

    requires = Capability.MODEL | Capability.FT_SENSOR
    dof = 7

    def reset(self, state: RobotState) -> None:
        """Nothing to clear."""

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """No torque."""
        return TorqueCommand(np.zeros(7))


def test_requirements_are_the_feedback_laws(panda_pd):
    model, feedback = panda_pd
    assert LearnedFeedforwardController(feedback, np.zeros((1, 7)), H).requires == (
        feedback.requires
    )  # the wrapper alone needs nothing
    wrapped = LearnedFeedforwardController(NeedsForceSensing(), np.zeros((1, 7)), H)
    assert wrapped.requires == Capability.MODEL | Capability.FT_SENSOR
    plant = MujocoPlant(robot_description("panda"))
    with pytest.raises(RoboctlError, match=r"requires FT_SENSOR"):
        control_loop(plant, wrapped, QuinticTrajectory(model.home, model.home, duration=1.0))


def test_wrapper_conforms(panda_pd, rng):
    model, feedback = panda_pd
    table = rng.uniform(-1.0, 1.0, (3, model.dof))
    check_controller(LearnedFeedforwardController(feedback, table, H), model, rng)


@pytest.mark.parametrize(
    ("table", "error", "match"),
    [
        (
            np.zeros((10, 6)),
            DimensionMismatch,
            r"feedforward row has shape \(6,\), expected \(7,\)",
        ),
        (np.zeros(7), ValueError, r"shape \(ticks, 7\) .* got shape \(7,\)"),
        (np.zeros((0, 7)), ValueError, r"at least one row, got shape \(0, 7\)"),
        (np.array([[0.0] * 7, [0.0] * 6 + [np.inf]]), NonFiniteValue, "feedforward row 1"),
    ],
)
def test_bad_tables_are_rejected(panda_pd, table, error, match):
    _, feedback = panda_pd
    with pytest.raises(error, match=match) as info:
        LearnedFeedforwardController(feedback, table, H)
    one_line(info.value)


def test_bad_control_period_is_rejected(panda_pd):
    _, feedback = panda_pd
    with pytest.raises(ValueError, match="control_period must be a positive") as info:
        LearnedFeedforwardController(feedback, np.zeros((1, 7)), 0.0)
    one_line(info.value)
