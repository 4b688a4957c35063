"""Independent-joint PID against the claims theory makes for it: the integral removes a
constant unmodelled load that PD leaves, anti-windup tames saturation, the derivative acts on
the measurement only."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from roboctl.controllers import Capability
from roboctl.controllers.joint.pid import AntiWindup, PIDController, PIDGains
from roboctl.errors import InvalidGains
from roboctl.models import load_robot
from roboctl.plants import RigidBodyPlant
from roboctl.runtime import simulate
from roboctl.trajectories import Setpoint
from roboctl.types import JointReference, RobotState

from ..conftest import ROBOTS
from .test_conformance import check_controller

SIGNS = np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0])


def regulate(gains: PIDGains, step: float, anti_windup: AntiWindup, duration: float = 2.0):
    """Panda on the exact rigid-body plant, model-free PID from home to ``home + step``:
    gravity is the load the law knows nothing about."""
    model = load_robot("panda")
    controller = PIDController(model, gains, control_period=1e-3, anti_windup=anti_windup)
    plant = RigidBodyPlant(model)
    log = simulate(plant, controller, Setpoint(model.home + step * SIGNS),
                   duration=duration, q0=model.home)  # fmt: skip
    return model, log


def test_integral_removes_the_steady_state_error_that_pd_leaves():
    model = load_robot("panda")
    pid = PIDGains.defaults(model)
    assert (pid.ki > 0).all()
    pd = replace(pid, ki=np.zeros(7))
    _, pd_log = regulate(pd, 0.1, AntiWindup.BACK_CALCULATION)
    _, pid_log = regulate(pid, 0.1, AntiWindup.BACK_CALCULATION)
    # PD at rest balances gravity with its spring alone: Kp e = g(q), exactly.
    q_end = pd_log.q[-1]
    assert np.abs(pd_log.v[-1]).max() < 1e-9  # at rest
    np.testing.assert_allclose(pd_log.joint_error[-1], model.gravity(q_end) / pd.kp, atol=1e-9)
    assert np.abs(pd_log.joint_error[-1]).max() > 1e-2  # 16 mrad on joint 4
    # PID: the integral takes over the load, the error goes to zero (poles at −20 rad/s, so
    # after 2 s only round-off is left of the transient).
    assert np.abs(pid_log.joint_error[-1]).max() < 1e-8


def overshoot(model, log, step: float) -> np.ndarray:
    """Per joint, the largest excursion past the setpoint, as a fraction of the step."""
    past = -(log.joint_error * SIGNS)  # positive once past the setpoint
    return past.max(axis=0) / step


def test_anti_windup_cuts_the_overshoot_of_a_saturated_step():
    # A 0.25 rad step asks for Kp · 0.25 ≈ 460 N·m on joint 2, far over its 87 N·m limit, so
    # the output saturates for a few hundred ticks. Without anti-windup the integral keeps
    # charging meanwhile and must be discharged by an overshoot.
    model = load_robot("panda")
    gains = PIDGains.defaults(model)
    step = 0.25
    results = {aw: regulate(gains, step, aw, duration=2.5)[1] for aw in AntiWindup}
    limits = model.limits.torque_max
    for log in results.values():
        assert (np.abs(log.tau) <= limits).all()  # the controller saturates its own output
    saturated = np.abs(results[AntiWindup.NONE].tau) >= limits
    assert saturated[:, 1].sum() > 100  # saturation is really active
    windup = overshoot(model, results[AntiWindup.NONE], step)
    assert windup.max() > 1.0  # more than the whole step past the setpoint
    for aw in (AntiWindup.CLAMPING, AntiWindup.BACK_CALCULATION):
        cut = overshoot(model, results[aw], step)
        # Well under half the windup overshoot; what is left (≈ 0.3 of the step) is the
        # linear PID's own overshoot from its zeros (P and I act on the error).
        assert cut.max() < 0.5 * windup.max(), aw
        assert cut[1] < 0.3 * windup[1], aw  # the joint that saturated longest
        assert np.abs(results[aw].joint_error[-1]).max() < 1e-6, aw  # and it still settles


def test_derivative_acts_on_the_measurement_so_a_setpoint_step_does_not_kick():
    model = load_robot("planar2")
    gains = PIDGains(kp=100.0, ki=0.0, kd=10.0, derivative_time_constant=0.0, tracking_gain=1.0)
    controller = PIDController(model, gains, control_period=1e-3)
    state = RobotState(0.0, np.zeros(2), np.zeros(2))
    controller.reset(state)
    # The reference jumps by 0.1 rad with a huge reference velocity: only Kp e responds.
    ref = JointReference(0.0, np.full(2, 0.1), np.full(2, 50.0), np.zeros(2))
    np.testing.assert_allclose(controller.compute(state, ref).tau, 100.0 * 0.1)
    # A measured velocity does damp: −Kd q̇.
    moving = RobotState(1e-3, np.zeros(2), np.array([1.0, -2.0]))
    np.testing.assert_allclose(controller.compute(moving, ref).tau, 10.0 + np.array([-10, 20]))


def test_velocity_filter_is_the_exact_first_order_lag():
    # A unit velocity step through Tf q̇_f' = q̇ − q̇_f sampled at dt: q̇_f(k) = 1 − exp(−k dt/Tf),
    # seen through −Kd q̇_f with Kp e = 0.
    model = load_robot("planar2")
    tf, dt, kd = 0.01, 1e-3, 2.0
    gains = PIDGains(kp=1.0, ki=0.0, kd=kd, derivative_time_constant=tf, tracking_gain=1.0)
    controller = PIDController(model, gains, control_period=dt)
    controller.reset(RobotState(0.0, np.zeros(2), np.zeros(2)))
    ref = JointReference(0.0, np.zeros(2), np.zeros(2), np.zeros(2))
    moving = RobotState(0.0, np.zeros(2), np.ones(2))
    tau = np.array([controller.compute(moving, ref).tau[0] for _ in range(50)])
    k = np.arange(1, 51)
    np.testing.assert_allclose(tau, -kd * (1.0 - np.exp(-k * dt / tf)), rtol=1e-12)


def test_reset_clears_the_integral_and_the_filter():
    model = load_robot("panda")
    controller = PIDController(model, PIDGains.defaults(model), control_period=1e-3)
    state = RobotState(0.0, model.home, np.full(7, 0.5))
    ref = JointReference(0.0, model.home + 0.01, np.zeros(7), np.zeros(7))
    controller.reset(state)
    first = controller.compute(state, ref).tau
    for _ in range(20):
        controller.compute(state, ref)
    assert np.abs(controller.integral).max() > 0
    controller.reset(state)
    np.testing.assert_array_equal(controller.integral, np.zeros(7))
    np.testing.assert_array_equal(controller.compute(state, ref).tau, first)


def test_is_model_free():
    # It needs a joint reference, nothing else: no dynamics model, no F/T sensor.
    assert PIDController.requires is Capability.JOINT_REFERENCE


def test_gains_are_validated_with_the_offending_field_named():
    good = {"kp": 1.0, "ki": 1.0, "kd": 1.0, "derivative_time_constant": 0.0,
            "tracking_gain": 1.0}  # fmt: skip
    with pytest.raises(InvalidGains, match=r"'kp'.*positive"):
        PIDGains(**{**good, "kp": 0.0})
    with pytest.raises(InvalidGains, match=r"'ki'.*non-negative"):
        PIDGains(**{**good, "ki": -1.0})
    with pytest.raises(InvalidGains, match=r"'derivative_time_constant'.*finite"):
        PIDGains(**{**good, "derivative_time_constant": np.nan})
    with pytest.raises(InvalidGains, match="'kd': has 3 entries but kp has 2"):
        PIDGains(**{**good, "kp": [1.0, 2.0], "kd": [1.0, 2.0, 3.0]})
    panda = load_robot("panda")
    with pytest.raises(InvalidGains, match="'ki': has 2 entries for a robot with 7 joints"):
        PIDController(panda, PIDGains(**{**good, "ki": [1.0, 2.0]}), control_period=1e-3)
    with pytest.raises(InvalidGains, match="'tracking_gain': must be positive for back-calc"):
        PIDController(panda, PIDGains(**{**good, "tracking_gain": 0.0}), control_period=1e-3)
    # Clamping needs no tracking gain.
    PIDController(panda, PIDGains(**{**good, "tracking_gain": 0.0}), control_period=1e-3,
                  anti_windup=AntiWindup.CLAMPING)  # fmt: skip
    with pytest.raises(InvalidGains, match="'natural_frequency'"):
        PIDGains.defaults(panda, natural_frequency=-5.0)
    with pytest.raises(ValueError, match="control_period must be a positive number"):
        PIDController(panda, PIDGains.defaults(panda), control_period=0.0)
    with pytest.raises(TypeError, match=r"AntiWindup member.*CLAMPING"):
        PIDController(panda, PIDGains.defaults(panda), control_period=1e-3,
                      anti_windup="clamping")  # type: ignore[arg-type]  # fmt: skip


@pytest.mark.parametrize("anti_windup", list(AntiWindup))
@pytest.mark.parametrize("robot", ROBOTS)
def test_conforms_on_every_robot(robot, anti_windup, rng):
    model = load_robot(robot)
    controller = PIDController(model, PIDGains.defaults(model), control_period=1e-3,
                               anti_windup=anti_windup)  # fmt: skip
    check_controller(controller, model, rng)
