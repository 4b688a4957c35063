"""Sliding mode against the claims theory makes for it, on a panda that is 30 % heavier than
the controller believes and carries an unknown 2 kg payload."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from roboctl.controllers.joint.model_error_bound import model_error_bound
from roboctl.controllers.joint.sliding_mode import (
    SlidingModeController,
    SlidingModeGains,
    SwitchingFunction,
)
from roboctl.errors import InvalidGains
from roboctl.models import Payload, load_robot
from roboctl.plants import RigidBodyPlant
from roboctl.runtime import simulate
from roboctl.trajectories import QuinticTrajectory
from roboctl.types import JointReference, RobotState

from ..conftest import ROBOTS
from .test_conformance import check_controller

LAMBDA = 20.0  # [1/s]
# Switching gains [N·m], chosen over the model error along the reference (see
# test_switching_gain_exceeds_the_model_error): Δ peaks near 16 N·m on joint 4 and 8 N·m on
# joints 2 and 3; K leaves a margin of about 1.5 everywhere.
K = np.array([3.0, 15.0, 12.0, 25.0, 2.0, 5.0, 1.0])
# Boundary layer [rad/s]: inside it the law is τ ≈ (K/φ) s with K/φ = 400 Mii, a surface
# bandwidth of 400 rad/s, so K dt / (φ Mii) = 0.4 per 1 ms tick: stable, not oscillating.
LAYER_BANDWIDTH = 400.0
DURATION = 2.0  # [s]: a 1.5 s motion, then 0.5 s at rest
SIGNS = np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0])
E0 = 0.05 * np.array([1.0, 1.0, -1.0, 1.0, -1.0, -1.0, 1.0])  # [rad] initial error


def nominal():
    return load_robot("panda")


@cache
def true_model():
    # What MujocoPlant(description, mass_scale=1.3, payload=Payload(2.0)) simulates: every
    # mass and rotational inertia ×1.3, 2 kg at the tool.
    return nominal().perturbed(mass_scale=1.3, inertia_scale=1.3, payload=Payload(mass=2.0))


def gains() -> SlidingModeGains:
    inertia = np.diag(nominal().mass_matrix(nominal().home))
    return SlidingModeGains(bandwidth=LAMBDA, switching_gain=K,
                            boundary_layer=K / (LAYER_BANDWIDTH * inertia))  # fmt: skip


def reference(model) -> QuinticTrajectory:
    return QuinticTrajectory(model.home, model.home + 0.4 * SIGNS, duration=1.5)


@cache
def run(switching: SwitchingFunction, switching_gain_scale: float = 1.0):
    model = nominal()
    g = gains()
    if switching_gain_scale != 1.0:
        g = SlidingModeGains(bandwidth=g.bandwidth, switching_gain=g.switching_gain
                             * switching_gain_scale, boundary_layer=g.boundary_layer)  # fmt: skip
    controller = SlidingModeController(model, g, switching=switching)
    plant = RigidBodyPlant(true_model())  # the controller keeps the nominal model
    log = simulate(plant, controller, reference(model), duration=DURATION,
                   q0=model.home - E0)  # fmt: skip
    s = (log.v_ref - log.v) + LAMBDA * log.joint_error  # s = ė + λ e on the true state
    return log, s, g.boundary_layer


def model_error(log, stride: int = 1) -> np.ndarray:
    """``Δ = (M − M̂)(q̈_ref + λ ė) + (C − Ĉ) q̇ + (g − ĝ)`` [N·m] along the run, every
    ``stride``-th tick."""
    model, true = nominal(), true_model()
    rows = []
    series = (log.q, log.v, log.v_ref, log.a_ref)
    for q, v, v_ref, a_ref in zip(*(x[::stride] for x in series), strict=True):
        a = a_ref + LAMBDA * (v_ref - v)
        rows.append(true.inverse_dynamics(q, v, a) - model.inverse_dynamics(q, v, a))
    return np.array(rows)


def reaching_time(s: np.ndarray, layer: np.ndarray, t: np.ndarray) -> float:
    """The first time after which every |s_i| stays within φ_i."""
    outside = np.flatnonzero((np.abs(s) > layer).any(axis=1))
    return float(t[outside[-1] + 1]) if outside.size else 0.0


def test_switching_gain_exceeds_the_model_error():
    # The model part is wrong by Δ; K > |Δ| per joint is what makes the surface attractive.
    # Δ is evaluated on the closed-loop run itself (true states, the law's own q̈_ref + λ ė).
    log, _, _ = run(SwitchingFunction.SATURATION)
    delta = np.abs(model_error(log, stride=5)).max(axis=0)
    assert (1.1 * delta < K).all(), (K, delta)
    assert delta[3] > 10.0  # the error is real: more than 10 N·m on joint 4


def test_boundary_layer_holds_the_surface_and_bounds_the_error():
    log, s, layer = run(SwitchingFunction.SATURATION)
    assert np.abs(s[0]).max() > 2.0 * layer.max()  # it starts well outside the layer
    t_reach = reaching_time(s, layer, log.t)
    # Reaching: |ṡ| ≳ (K − |Δ|)/M ≥ 3 rad/s² from |s(0)| ≤ 1 rad/s: well under 0.5 s.
    assert t_reach < 0.5
    after = log.t >= t_reach
    assert (np.abs(s[after]) <= layer).all()
    # ė + λ e = s with |s| ≤ φ: |e(t)| ≤ φ/λ + (|e(t_r)| − φ/λ)⁺ exp(−λ (t − t_r)).
    bound = layer / LAMBDA
    e = np.abs(log.joint_error)
    e_reach = e[np.argmax(after)]
    envelope = bound + np.maximum(e_reach - bound, 0.0) * np.exp(
        -LAMBDA * (log.t[after, None] - t_reach)
    )
    assert (e[after] <= envelope + 1e-12).all()
    # And once the transient is gone (5/λ), plainly |e| ≤ φ/λ.
    assert (e[log.t >= t_reach + 5.0 / LAMBDA] <= bound).all()


def test_without_the_robust_term_the_bound_is_lost():
    # The same run with K 100× smaller (the model part alone, nearly): the uncompensated Δ
    # drives e out of φ/λ (where φ/λ is computed for the real K). This shows the bounds above
    # are the switching term's doing, with the sign that pushes a lagging joint forward.
    log, _, layer = run(SwitchingFunction.SATURATION, 0.01)
    late = log.t >= 0.5
    assert (np.abs(log.joint_error[late]) > layer / LAMBDA).any()


def test_sign_of_the_switching_term_pushes_a_lagging_joint_forward():
    # e = q_ref − q > 0 with ė = 0 gives s > 0: the joint lags, and K sign(s) adds +K.
    model = nominal()
    controller = SlidingModeController(model, gains(), switching=SwitchingFunction.SIGN)
    state = RobotState(0.0, model.home, np.zeros(7))
    lag = 0.01 * SIGNS
    ref = JointReference(0.0, model.home + lag, np.zeros(7), np.zeros(7))
    model_part = model.inverse_dynamics(state.q, state.v, np.zeros(7))
    tau = controller.compute(state, ref).tau
    np.testing.assert_allclose(tau - model_part, K * SIGNS, rtol=1e-12)


def total_variation_per_second(tau: np.ndarray, duration: float) -> float:
    """Chattering measure Σ_k |τ_{k+1} − τ_k| / T [N·m/s], summed over the joints."""
    return float(np.abs(np.diff(tau, axis=0)).sum() / duration)


def test_boundary_layer_removes_the_chattering_of_the_sign_function():
    sign_log, _, layer = run(SwitchingFunction.SIGN)
    smooth_log, _, _ = run(SwitchingFunction.SATURATION)
    # Both track: after 0.5 s both errors are inside φ/λ; RMS errors within a factor 3
    # (ideal sliding is tighter, by about 2 here).
    late = sign_log.t >= 0.5
    rms_sign = np.sqrt(np.mean(sign_log.joint_error[late] ** 2))
    rms_smooth = np.sqrt(np.mean(smooth_log.joint_error[late] ** 2))
    assert rms_smooth < 3.0 * rms_sign
    assert (np.abs(sign_log.joint_error[late]) <= layer / LAMBDA).all()
    # The sign function flips ±K every few ticks (≈ 7e4 N·m/s here); the boundary layer
    # moves the torque only as fast as the motion needs (≈ 1e2 N·m/s).
    chatter_sign = total_variation_per_second(sign_log.tau, DURATION)
    chatter_smooth = total_variation_per_second(smooth_log.tau, DURATION)
    assert chatter_sign > 10.0 * chatter_smooth
    assert chatter_sign > 100.0 * chatter_smooth  # by a wide margin in fact


def test_defaults_scale_with_the_robot():
    for robot in ROBOTS:
        model = load_robot(robot)
        g = SlidingModeGains.defaults(model)
        inertia = np.diag(model.mass_matrix(model.home))
        # Inside the layer the law is a PD on s of K/φ = 100 Mii, whatever the robot.
        np.testing.assert_allclose(g.switching_gain / g.boundary_layer, 100.0 * inertia)
        assert (g.switching_gain > 0).all()
        # Within the torque limits (a K above them could not be delivered).
        assert (g.switching_gain < model.limits.torque_max).all()


def test_default_switching_gain_is_the_bound_at_its_own_layer():
    # K = (1 + η) F(envelope widened by the layer K itself sets): a fixed point, so feeding
    # the returned φ back into the bound gives K again.
    model = nominal()
    g = SlidingModeGains.defaults(model)
    phi, lam = g.boundary_layer, g.bandwidth
    bound = model_error_bound(model, mass_uncertainty=0.2, speed=1.0 + 2.0 * phi,
                              acceleration=2.0 + 2.0 * lam * phi)  # fmt: skip
    np.testing.assert_allclose(g.switching_gain, 1.1 * bound, rtol=1e-8)
    # A known unmodelled torque is added to the bound before the margin.
    with_friction = SlidingModeGains.defaults(model, unmodelled_torque=0.5)
    assert (with_friction.switching_gain > g.switching_gain + 1.1 * 0.5).all()


def test_defaults_grow_with_the_declared_uncertainty_and_envelope():
    model = nominal()
    base = SlidingModeGains.defaults(model).switching_gain
    for wider in (
        {"mass_uncertainty": 0.25},
        {"reference_speed": 1.5},
        {"reference_acceleration": model.limits.acceleration_max},
    ):
        assert (SlidingModeGains.defaults(model, **wider).switching_gain > base).all(), wider


def test_defaults_refuse_an_uncertainty_no_constant_gain_covers():
    # On the Panda at the default envelope the fixed point exists up to δ ≈ 0.28: beyond it the
    # layer that K sets lets in more error than K covers.
    with pytest.raises(InvalidGains, match=r"'mass_uncertainty'.*no finite switching gain"):
        SlidingModeGains.defaults(nominal(), mass_uncertainty=0.5)
    with pytest.raises(InvalidGains, match=r"'mass_uncertainty'.*in \(0, 1\)"):
        SlidingModeGains.defaults(nominal(), mass_uncertainty=1.0)
    with pytest.raises(InvalidGains, match=r"'reference_speed'.*non-negative"):
        SlidingModeGains.defaults(nominal(), reference_speed=-1.0)
    with pytest.raises(InvalidGains, match="'reference_acceleration': has 2 entries for"):
        SlidingModeGains.defaults(nominal(), reference_acceleration=[1.0, 2.0])
    with pytest.raises(InvalidGains, match=r"'margin'.*positive"):
        SlidingModeGains.defaults(nominal(), margin=0.0)


def test_gains_are_validated_with_the_offending_field_named():
    with pytest.raises(InvalidGains, match=r"'bandwidth'.*positive"):
        SlidingModeGains(bandwidth=0.0, switching_gain=1.0, boundary_layer=0.1)
    with pytest.raises(InvalidGains, match=r"'switching_gain'.*positive"):
        SlidingModeGains(bandwidth=10.0, switching_gain=[1.0, -1.0], boundary_layer=0.1)
    with pytest.raises(InvalidGains, match=r"'boundary_layer'.*finite"):
        SlidingModeGains(bandwidth=10.0, switching_gain=1.0, boundary_layer=np.nan)
    with pytest.raises(InvalidGains, match="'boundary_layer': has 3 entries but"):
        SlidingModeGains(bandwidth=[1.0, 2.0], switching_gain=1.0, boundary_layer=[1, 2, 3])
    with pytest.raises(InvalidGains, match="'switching_gain': has 2 entries for a robot with 7"):
        SlidingModeController(nominal(), SlidingModeGains(bandwidth=1.0, switching_gain=[1, 2],
                                                          boundary_layer=1.0))  # fmt: skip
    with pytest.raises(TypeError, match=r"SwitchingFunction member.*SATURATION"):
        SlidingModeController(nominal(), gains(), switching="sign")  # type: ignore[arg-type]


@pytest.mark.parametrize("switching", list(SwitchingFunction))
@pytest.mark.parametrize("robot", ROBOTS)
def test_conforms_on_every_robot(robot, switching, rng):
    model = load_robot(robot)
    controller = SlidingModeController(model, SlidingModeGains.defaults(model),
                                       switching=switching)  # fmt: skip
    check_controller(controller, model, rng)
