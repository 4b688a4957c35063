"""H∞ joint control against the claims the theory makes for it.

Every test shares the default design at ωb = 20 rad/s (one synthesis, cached), except the
ones that construct a bad or a monkeypatched design on purpose.
"""

from __future__ import annotations

import logging
import math
from typing import ClassVar

import control
import numpy as np
import pytest

from roboctl.controllers.controller import Capability
from roboctl.controllers.joint.hinf import HInfinityController, HInfinityDesign
from roboctl.errors import DimensionMismatch, InvalidGains, RoboctlError
from roboctl.models import Payload, load_robot
from roboctl.plants import RigidBodyPlant
from roboctl.runtime import simulate
from roboctl.trajectories import QuinticTrajectory
from roboctl.types import JointReference, Reference, RobotState, TorqueCommand

PERIOD = 1e-3  # [s], 1 kHz joint loop

#: Relative slack on ‖T_zw‖∞ ≤ γ: ct.norm is asked for 1e-10 relative accuracy and the
#: central controller's closed loop is strictly below γ (SB10AD's suboptimal formulas), so
#: only round-off in forming the interconnection remains (~1e-12 on these 6-state systems).
NORM_SLACK = 1e-8


@pytest.fixture(scope="module")
def panda_hinf() -> HInfinityController:
    model = load_robot("panda")
    return HInfinityController(model, HInfinityDesign.defaults(model), control_period=PERIOD)


class ComputedTorquePD:
    """The same feedback-linearised structure with PD only: ``τ = RNEA(q, q̇, q̈_ref + u)``,
    ``u = ωn² e + 2 ωn ė`` (critically damped), for the fair comparison."""

    requires: ClassVar[Capability] = Capability.MODEL

    def __init__(self, model, natural_frequency: float) -> None:
        self.model = model
        self.kp = natural_frequency**2
        self.kd = 2.0 * natural_frequency

    @property
    def dof(self) -> int:
        return self.model.dof

    def reset(self, state: RobotState) -> None:
        self.model.check_q(state.q)

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        u = self.kp * (ref.q - state.q) + self.kd * (ref.v - state.v)
        return TorqueCommand(self.model.inverse_dynamics(state.q, state.v, ref.a + u))


# ------------------------------------------------------------------------------ synthesis


def test_closed_loop_norm_is_below_the_reported_gamma(panda_hinf):
    s = panda_hinf.synthesis
    K, P = s.controller, s.augmented_plant
    # 1. The lower LFT of the augmented plant and K (positive feedback u = K e, as hinfsyn).
    lft = P.lft(K)
    assert np.all(np.real(lft.poles()) < 0)
    norm_lft = control.norm(lft, "inf", tol=1e-10)
    # 2. The same loop rebuilt from its blocks, without augw: e = w − G u, u = K e,
    #    z = [W1 e, W2 u, W3 G u].
    W1, W2, W3 = s.weights
    blocks = [
        control.ss(s.joint_plant, inputs="u", outputs="y"),
        control.ss(K, inputs="e", outputs="u"),
        control.ss(W1, inputs="e", outputs="z1"),
        control.ss(W2, inputs="u", outputs="z2"),
        control.ss(W3, inputs="y", outputs="z3"),
        control.summing_junction(inputs=["w", "-y"], output="e"),
    ]
    loop = control.interconnect(blocks, inplist=["w"], outlist=["z1", "z2", "z3"])
    norm_blocks = control.norm(loop, "inf", tol=1e-10)
    assert norm_lft <= s.gamma * (1 + NORM_SLACK)
    assert norm_blocks <= s.gamma * (1 + NORM_SLACK)
    assert norm_blocks == pytest.approx(norm_lft, rel=1e-8)
    # No controller beats the optimum: the norm is at least hinfsyn's γ_opt, which python-control
    # finds by bisection to ~1e-8 relative; the back-off keeps γ within 5 % of it.
    assert s.gamma_optimal * (1 - 1e-6) <= norm_lft
    assert s.gamma == pytest.approx(1.05 * s.gamma_optimal)
    np.testing.assert_array_equal(panda_hinf.gamma, np.full(7, s.gamma))


def test_sensitivity_obeys_the_loop_shape_the_weights_ask_for(panda_hinf):
    # ‖W1 S‖∞ < γ means |S(jω)| < γ / |W1(jω)| at every frequency: 1e-3 γ at low frequency.
    s = panda_hinf.synthesis
    w = np.logspace(-3, 4, 2000) * s.kp**0.5
    L = s.joint_plant(1j * w) * s.controller(1j * w)
    S = 1.0 / (1.0 + L)
    assert np.all(np.abs(S) < s.gamma / np.abs(s.weights[0](1j * w)) * (1 + 1e-9))
    assert np.abs(S[0]) < 2e-3


def test_tustin_discretisation_matches_the_continuous_controller_below_nyquist_over_10(
    panda_hinf,
):
    K, Kd, T = panda_hinf.synthesis.controller, panda_hinf.discrete_controller, PERIOD
    assert Kd.dt == T
    w = np.logspace(-3, math.log10(math.pi / T / 10), 300)
    discrete = Kd(np.exp(1j * w * T))
    # Tustin maps s = (2/T)(z − 1)/(z + 1) exactly: K_d(e^{jωT}) = K(j ω_a), ω_a = (2/T) tan(ωT/2).
    warped = 2.0 / T * np.tan(w * T / 2)
    np.testing.assert_allclose(discrete, K(1j * warped), rtol=1e-9)
    # Against K(jω) itself the only error is that warping: with δ = ω_a/ω − 1 (≤ 0.83 % at
    # Nyquist/10), each stable pole or zero p changes by |jω_a − p| / |jω − p| − 1 ≤ δ, since
    # |jω − p| ≥ ω; hence |K_d/K − 1| ≤ (1 + δ/(1 − δ))^N − 1 for N poles plus zeros.
    assert np.all(np.real(K.zeros()) < 0)
    assert np.all(np.real(K.poles()) < 0)
    N = len(K.poles()) + len(K.zeros())
    delta = warped / w - 1
    bound = (1 + delta / (1 - delta)) ** N - 1
    continuous = K(1j * w)
    # Round-off floor: evaluating K_d near its pole at z ≈ 1 − 2e-5 (W1's −0.02 rad/s) costs
    # eps / (1 − |z_p|) ≈ 1e-11 relative; 1e-9 leaves room.
    assert np.all(np.abs(discrete / continuous - 1) <= bound * (1 + 1e-6) + 1e-9)
    # And the bound is not vacuous: at Nyquist/10 the error is of its order, not zero.
    assert np.abs(discrete[-1] / continuous[-1] - 1) > 0.05 * bound[-1]


def test_vectorised_state_update_is_the_discrete_controller_on_every_joint(panda_hinf, rng):
    # Drive each joint with its own random error sequence; recover u from τ = M (q̈_ref + u) + h
    # and compare with python-control's simulation of K_d plus the PD inner loop.
    model, c = panda_hinf.model, panda_hinf
    steps = 40
    q = model.home
    v = np.zeros(7)
    M, h = model.mass_matrix(q), model.nonlinear_effects(q, v)
    e = rng.normal(scale=1e-2, size=(steps, 7))
    e_dot = rng.normal(scale=1e-1, size=(steps, 7))
    c.reset(RobotState(t=0.0, q=q, v=v))
    u = np.empty((steps, 7))
    for k in range(steps):
        ref = JointReference(t=k * PERIOD, q=q + e[k], v=v + e_dot[k], a=np.zeros(7))
        tau = c.compute(RobotState(t=k * PERIOD, q=q, v=v), ref).tau
        u[k] = np.linalg.solve(M, tau - h)
    s = c.synthesis
    for joint in range(7):
        response = control.forced_response(c.discrete_controller, U=e[:, joint])
        expected = response.outputs + s.kp * e[:, joint] + s.kd * e_dot[:, joint]
        # Solving with M (cond ~1e3) and subtracting h (~10 N·m) costs ~1e-12 relative.
        np.testing.assert_allclose(u[:, joint], expected, rtol=1e-8, atol=1e-9)


# ------------------------------------------------------------------------------ closed loop


def _crossover(kp: float, kd: float, K) -> float:
    """Gain crossover of L(jω) = (kp + kd jω + K(jω)) / (jω)², from a dense grid."""
    w = np.logspace(0, 4, 20001)
    gain = np.abs(kp + 1j * kd * w + K(1j * w)) / w**2
    k = int(np.flatnonzero(gain < 1.0)[0])
    # Log-linear interpolation between the grid points either side of |L| = 1.
    x = np.log(w[k - 1 : k + 1])
    y = np.log(gain[k - 1 : k + 1])
    return float(np.exp(x[0] - y[0] * (x[1] - x[0]) / (y[1] - y[0])))


def test_beats_computed_torque_pd_at_the_same_crossover_under_mass_error(panda_hinf):
    # Fairness: both laws are computed torque on the same nominal model and both loops
    # L = C(s)/s² cross 0 dB at the same frequency ωc. A critically damped PD has
    # |ωn² + 2jωn ω| = ω² at ω = ωn √(2 + √5), so the PD gets ωn = ωc / √(2 + √5).
    # Plant: 20 % heavier links and a 3 kg payload the controllers do not know about.
    # Metric: RMS joint error [rad] over a 1 s quintic and 1.5 s of holding, and the error
    # left at the end.
    model, s = panda_hinf.model, panda_hinf.synthesis
    wc = _crossover(s.kp, s.kd, s.controller)
    assert wc == pytest.approx(s.crossover_frequency, rel=1e-4)
    wn = wc / math.sqrt(2 + math.sqrt(5))
    pd = ComputedTorquePD(model, wn)
    assert _crossover(pd.kp, pd.kd, lambda _: 0.0) == pytest.approx(wc, rel=1e-4)

    plant = RigidBodyPlant(model.perturbed(mass_scale=1.2, payload=Payload(mass=3.0)))
    reference = QuinticTrajectory(model.home, model.home + 0.4, duration=1.0)
    errors = {}
    for name, controller in (("hinf", panda_hinf), ("pd", pd)):
        log = simulate(plant, controller, reference, duration=2.5, control_period=PERIOD)
        errors[name] = log.q_ref - log.q
    rms = {name: float(np.sqrt(np.mean(e**2))) for name, e in errors.items()}
    assert rms["hinf"] < 0.5 * rms["pd"]
    # At rest the model error is a static acceleration d on each joint; the PD holds it with
    # e = d / kp_pd, the H∞ loop with e = d / (kp + K(0)). The two arms rest within ~0.03 rad
    # of each other, so d differs by a few percent: allow 25 %.
    static_ratio = pd.kp / (s.kp + float(np.real(s.controller(0.0))))
    final = {name: float(np.linalg.norm(e[-1])) for name, e in errors.items()}
    assert final["hinf"] / final["pd"] == pytest.approx(static_ratio, rel=0.25)


def test_tracks_a_quintic_stably_on_the_exact_model(panda_hinf):
    # On the exact model ë = −u + d with d only the zero-order hold's: the torque is held for
    # T while the needed torque moves with the jerk, d ~ j_max T = 24 rad/s³ · 1 ms. The PD
    # inner loop alone would hold that to d / kp = 6e-5 rad; the H∞ part only shrinks it.
    model = panda_hinf.model
    reference = QuinticTrajectory(model.home, model.home + 0.4, duration=1.0)
    log = simulate(RigidBodyPlant(model), panda_hinf, reference, duration=1.5)
    error = log.q_ref - log.q
    assert np.abs(error).max() < 6e-5
    assert np.abs(error[-1]).max() < 1e-6  # settled: no drift, no oscillation left
    assert np.abs(log.v[-1]).max() < 1e-5
    assert np.isfinite(panda_hinf.controller_state).all()


# ------------------------------------------------------------------------ interface & errors


def test_reset_clears_the_controller_states(panda_hinf, rng):
    c, model = panda_hinf, panda_hinf.model
    state = RobotState(t=0.0, q=model.home, v=np.zeros(7))
    refs = [
        JointReference(t=0.0, q=model.home + rng.normal(scale=0.05, size=7), v=np.zeros(7),
                  a=np.zeros(7))
        for _ in range(5)
    ]  # fmt: skip
    c.reset(state)
    first = [c.compute(state, r).tau.copy() for r in refs]
    assert np.abs(c.controller_state).max() > 0
    c.reset(state)
    c.reset(state)  # idempotent
    np.testing.assert_array_equal(c.controller_state, 0.0)
    second = [c.compute(state, r).tau.copy() for r in refs]
    np.testing.assert_array_equal(first, second)
    with pytest.raises(DimensionMismatch):
        c.reset(RobotState(t=0.0, q=np.zeros(6), v=np.zeros(6)))


def test_synthesis_is_shared_and_logged_once_per_controller(panda_hinf, caplog):
    model = panda_hinf.model
    with caplog.at_level(logging.INFO, logger="roboctl.controllers.joint.hinf"):
        other = HInfinityController(model, HInfinityDesign.defaults(model), control_period=PERIOD)
    assert other.synthesis is panda_hinf.synthesis  # equal designs: one synthesis
    (record,) = [r for r in caplog.records if r.name == "roboctl.controllers.joint.hinf"]
    assert "\n" not in record.getMessage()
    assert f"γ={panda_hinf.synthesis.gamma:.4g}" in record.getMessage()


BAD_DESIGNS = [
    ("bandwidth", {"bandwidth": -1.0}),
    ("bandwidth", {"bandwidth": math.nan}),
    ("sensitivity_peak", {"sensitivity_peak": 0.5}),
    ("low_frequency_sensitivity", {"low_frequency_sensitivity": 0.0}),
    ("low_frequency_sensitivity", {"low_frequency_sensitivity": 1.5}),
    ("effort_bound", {"effort_bound": 0.0}),
    ("effort_bound", {"effort_bound": "big"}),
    ("rolloff_frequency", {"rolloff_frequency": 10.0}),  # below the 20 rad/s bandwidth
    ("complementary_peak", {"complementary_peak": 1.0}),
    ("rolloff_floor", {"rolloff_floor": math.inf}),
]


@pytest.mark.parametrize(("field", "change"), BAD_DESIGNS)
def test_bad_design_parameters_name_the_field_in_one_line(field, change):
    values = {"bandwidth": 20.0, "effort_bound": 4000.0, "rolloff_frequency": 100.0} | change
    with pytest.raises(InvalidGains, match=f"'{field}'") as info:
        HInfinityDesign(**values)
    assert info.value.field == field
    assert "\n" not in str(info.value)


def test_bandwidth_too_fast_for_the_control_period_is_rejected():
    model = load_robot("panda")
    with pytest.raises(InvalidGains, match=r"'bandwidth'.*shorter period"):
        HInfinityController(model, HInfinityDesign.defaults(model), control_period=0.01)
    with pytest.raises(InvalidGains, match="'control_period'"):
        HInfinityController(model, HInfinityDesign.defaults(model), control_period=0.0)
    with pytest.raises(InvalidGains, match="'bandwidth'"):
        HInfinityDesign.defaults(model, bandwidth=0.0)


def test_synthesis_failure_is_one_line_roboctl_error(monkeypatch):
    def failing_hinfsyn(*_args):
        raise ValueError("The Hamiltonian matrix has eigenvalues on the imaginary axis\nmore")

    monkeypatch.setattr(control, "hinfsyn", failing_hinfsyn)
    model = load_robot("planar2")
    design = HInfinityDesign.defaults(model, bandwidth=13.7)  # not cached by another test
    with pytest.raises(RoboctlError, match=r"H∞ synthesis failed.*relax the weights") as info:
        HInfinityController(model, design, control_period=PERIOD)
    assert "\n" not in str(info.value)
    assert isinstance(info.value.__cause__, ValueError)
