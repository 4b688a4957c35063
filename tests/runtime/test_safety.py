"""SafetyController: fault injection ends in the documented safe state, trips are recorded."""

from __future__ import annotations

import dataclasses
import logging
import math
from typing import ClassVar

import numpy as np
import pytest

from roboctl.capability import Capability
from roboctl.controllers import PDGains, PDGravityController
from roboctl.errors import DimensionMismatch, NonFiniteValue
from roboctl.experiments.realtime import real_time_setup
from roboctl.experiments.registry import CONTROLLERS, build_controller
from roboctl.experiments.scenario import Scenario
from roboctl.experiments.setup import build_setup, saturation_warning
from roboctl.models import load_robot, robot_description
from roboctl.plants import ForceTorqueSensor, MujocoPlant
from roboctl.plants.force_sensor import RATED_FORCE, RATED_MOMENT
from roboctl.runtime import simulate
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.safety_events import SafetyState, TripSource
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.trajectories import QuinticTrajectory
from roboctl.types import JointReference, Reference, RobotState, TorqueCommand

from ..controllers.test_conformance import check_controller


class Scripted:
    """An inner controller whose output each tick is set by the test (or a fault)."""

    requires: ClassVar[Capability] = Capability.MODEL

    def __init__(self, dof: int, tau: np.ndarray | None = None) -> None:
        self._dof = dof
        self.tau = np.zeros(dof) if tau is None else tau
        self.fault: BaseException | None = None
        self.returns_none = False
        self.resets = 0

    @property
    def dof(self) -> int:
        return self._dof

    def reset(self, state: RobotState) -> None:
        if state.q.shape != (self._dof,):
            raise DimensionMismatch("q", (self._dof,), state.q.shape)
        self.resets += 1

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        if self.fault is not None:
            raise self.fault
        if self.returns_none:
            return None  # type: ignore[return-value]
        return TorqueCommand(self.tau.copy())


class ForceScripted(Scripted):
    """The same, declaring it needs a force/torque sensor."""

    requires: ClassVar[Capability] = Capability.MODEL | Capability.FT_SENSOR


@pytest.fixture
def setup(panda):
    """(model, inner, guarded, state at home, reference at home)."""
    inner = Scripted(panda.dof)
    limits = SafetyLimits.from_model(panda, hold_ticks=20, stale_sensor_ticks=3)
    guarded = SafetyController(inner, panda, limits)
    state = RobotState(t=0.0, q=panda.home.copy(), v=np.zeros(panda.dof))
    ref = JointReference(t=0.0, q=panda.home.copy(), v=np.zeros(7), a=np.zeros(7))
    guarded.reset(state)
    return panda, inner, guarded, state, ref


def at(state: RobotState, k: int, **changes) -> RobotState:
    """``state`` at tick ``k`` (1 ms apart), with fields replaced."""
    return state._replace(t=k * 1e-3, **changes)


def hold_torque(guarded: SafetyController, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The safe hold's target ``g(q) − D q̇`` (before the limiter)."""
    return guarded.model.gravity(q) - guarded.limits.hold_damping * v


def assert_single_trip(guarded, source):
    assert guarded.mode is SafetyState.HOLDING
    assert [trip.source for trip in guarded.trips] == [source]


# ------------------------------------------------------------------------------- faults


@pytest.mark.parametrize("where", ["command", "q", "v", "ref"])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_input_or_command_trips_to_a_finite_hold(setup, where, bad):
    _model, inner, guarded, state, ref = setup
    guarded.compute(at(state, 1), ref)
    poisoned = np.zeros(7)
    poisoned[3] = bad
    s, r = at(state, 2), ref
    if where == "command":
        inner.tau = poisoned
    elif where == "q":
        s = at(state, 2, q=state.q + poisoned)
    elif where == "v":
        s = at(state, 2, v=poisoned)
    else:
        r = ref._replace(a=poisoned)
    tau = guarded.compute(s, r).tau
    assert [trip.source for trip in guarded.trips] == [TripSource.NON_FINITE]
    # A bad reading is not trusted: blind, and predicted at rest, the layer stops at once
    # (no brakes bound here, so the hold goes on); a bad command or reference holds.
    blind = where in ("q", "v")
    assert guarded.mode is (SafetyState.STOPPED if blind else SafetyState.HOLDING)
    assert np.isfinite(tau).all()
    # Either way it holds the last good reading: home, at rest.
    target = hold_torque(guarded, state.q, np.zeros(7))
    step = guarded.limits.torque_rate_max * guarded.control_period
    assert np.all(np.abs(tau - target) <= np.maximum(step, 0.0) + 1e-9)


def test_trip_is_logged_with_time_source_and_reason(setup, caplog):
    _, inner, guarded, state, ref = setup
    inner.tau = np.full(7, math.nan)
    with caplog.at_level(logging.WARNING, logger="roboctl.runtime.safety"):
        guarded.compute(at(state, 4), ref)
    (trip,) = guarded.trips
    assert trip.t == pytest.approx(4e-3)
    assert trip.tick == 0
    assert "command is not finite" in trip.reason
    assert "safety trip at t=0.004000 s [non-finite]" in caplog.text


@pytest.mark.parametrize("fault", ["raises", "none", "wrong shape"])
def test_a_failing_controller_is_caught_and_held(setup, fault):
    _, inner, guarded, state, ref = setup
    if fault == "raises":
        inner.fault = RuntimeError("solver failed")
    elif fault == "none":
        inner.returns_none = True
    else:
        inner.tau = np.zeros(6)
    tau = guarded.compute(at(state, 1), ref).tau
    assert_single_trip(guarded, TripSource.CONTROLLER)
    assert np.isfinite(tau).all()
    if fault == "raises":
        assert "RuntimeError: solver failed" in guarded.trips[0].reason


def test_keyboard_interrupt_is_not_swallowed(setup):
    _, inner, guarded, state, ref = setup
    inner.fault = KeyboardInterrupt()
    with pytest.raises(KeyboardInterrupt):
        guarded.compute(at(state, 1), ref)


def test_force_torque_spike_trips_for_a_force_controller(panda):
    inner = ForceScripted(panda.dof)
    guarded = SafetyController(inner, panda, SafetyLimits.from_model(panda, force_max=50.0))
    assert guarded.requires == Capability.MODEL | Capability.FT_SENSOR
    state = RobotState(t=0.0, q=panda.home, v=np.zeros(7), wrench=np.zeros(6))
    ref = JointReference(t=0.0, q=panda.home, v=np.zeros(7), a=np.zeros(7))
    guarded.reset(state)
    calm = np.array([30.0, 0, 0, 0, 0, 1.0])  # 30 N: inside the 50 N bound
    guarded.compute(state._replace(t=1e-3, wrench=calm), ref)
    assert guarded.mode is SafetyState.ARMED
    spike = np.array([0.0, 0.0, -2000.0, 0.0, 0.0, 0.0])
    tau = guarded.compute(state._replace(t=2e-3, wrench=spike), ref).tau
    assert_single_trip(guarded, TripSource.WRENCH_LIMIT)
    assert "2000 N" in guarded.trips[0].reason
    assert np.isfinite(tau).all()


class FakeBrakes:
    """Brakes that only count what the layer asks of them."""

    def __init__(self) -> None:
        self.brakes_engaged = False
        self.engaged = self.released = 0

    def engage_brakes(self) -> None:
        self.brakes_engaged, self.engaged = True, self.engaged + 1

    def release_brakes(self) -> None:
        self.brakes_engaged, self.released = False, self.released + 1


@pytest.mark.parametrize("brakes", [True, False])
def test_a_trip_holds_then_stops_on_the_brakes_or_keeps_holding_without(setup, brakes):
    model, inner, guarded, state, ref = setup
    fake = FakeBrakes() if brakes else None
    guarded.bind_brakes(fake)
    inner.tau = model.gravity(state.q)
    v = np.full(7, 0.1)  # moving: the hold damps it
    inner.fault = RuntimeError("once")
    guarded.compute(at(state, 1, v=v), ref)
    assert_single_trip(guarded, TripSource.CONTROLLER)
    # Fresh readings: the hold acts on them, τ = g(q) − D q̇.
    tau = guarded.compute(at(state, 2, v=v), ref).tau
    step = guarded.limits.torque_rate_max * guarded.control_period
    assert np.all(np.abs(tau - hold_torque(guarded, state.q, v)) <= step + 1e-9)
    # hold_ticks = 20: the 21st tick of hold stops.
    taus = [guarded.compute(at(state, k), ref).tau for k in range(3, 300)]
    assert guarded.mode is SafetyState.STOPPED
    if fake is not None:  # the brakes hold the arm: the torque ramps to zero at the rate limit
        assert fake.engaged == 1
        assert guarded.brakes_engaged_tick == 20
        np.testing.assert_array_equal(taus[-1], np.zeros(7))
        assert np.all(np.abs(np.diff(taus, axis=0)) <= step + 1e-9)
        guarded.recover()  # re-arming lets go of the brakes
        assert fake.released == 1
        assert guarded.brakes_engaged_tick is None
    else:  # zero torque would drop the arm: the hold goes on
        np.testing.assert_allclose(taus[-1], model.gravity(state.q))


def test_stale_sensor_at_rest_holds_by_gravity_and_brakes_at_once(setup):
    model, inner, guarded, state, ref = setup
    fake = FakeBrakes()
    guarded.bind_brakes(fake)
    inner.tau = model.gravity(state.q)
    frozen = at(state, 1)
    guarded.compute(frozen, ref)
    # stale_sensor_ticks = 3: the third repeat of the same timestamp trips.
    for _ in range(2):
        guarded.compute(frozen, ref)
        assert guarded.mode is SafetyState.ARMED
    tau = guarded.compute(frozen, ref).tau
    assert [trip.source for trip in guarded.trips] == [TripSource.SENSOR_WATCHDOG]
    # Blind, and the predicted arm at rest (below brake_speed): brakes at once; the torque
    # ramps down at the rate limit from the gravity compensation the arm was getting.
    assert guarded.mode is SafetyState.STOPPED
    assert fake.engaged == 1
    g = model.gravity(state.q)
    step = guarded.limits.torque_rate_max * guarded.control_period
    np.testing.assert_allclose(tau, np.sign(g) * np.maximum(np.abs(g) - step, 0.0), atol=1e-12)


def test_stale_sensor_while_moving_damps_the_predicted_not_the_frozen_velocity(setup):
    """Damping on a frozen 0.5 rad/s pushes with a constant −D·0.5 for ever; the hold
    dead-reckons instead, so its damping torque decays with the arm's predicted speed."""
    model, inner, guarded, state, ref = setup
    v = np.full(7, 0.5)
    inner.tau = model.gravity(state.q)
    frozen = at(state, 1, v=v)
    for _ in range(4):
        guarded.compute(frozen, ref)
    assert guarded.mode is SafetyState.HOLDING
    limits = dataclasses.replace(guarded.limits, torque_rate_max=np.inf)
    damping = []
    for _ in range(15):  # hold_ticks = 20 stops it before a blind hold could
        tau = guarded.compute(frozen, ref).tau
        hold_q = guarded._hold_q  # the predicted state the hold acts on
        damping.append(model.gravity(hold_q) - tau)
    damping = np.array(damping)
    # The damping term D q̂̇ starts at the frozen velocity's and shrinks tick by tick.
    assert np.all(damping[0] > 0)
    assert np.all(np.linalg.norm(np.diff(damping, axis=0), axis=1) > 0)
    assert np.linalg.norm(damping[-1]) < np.linalg.norm(limits.hold_damping * v)


def test_no_automatic_rearming_only_recover(setup):
    model, inner, guarded, state, ref = setup
    inner.fault = RuntimeError("once")
    guarded.compute(at(state, 1), ref)
    inner.fault = None
    inner.tau = model.gravity(state.q) + 1.0
    for k in range(2, 12):  # healthy input, still holding
        guarded.compute(at(state, k), ref)
    assert guarded.mode is SafetyState.HOLDING
    resets = inner.resets
    guarded.recover()
    assert guarded.mode is SafetyState.ARMED
    assert inner.resets == resets + 1  # the inner law restarts from the last state
    taus = [guarded.compute(at(state, k), ref).tau for k in range(12, 20)]
    np.testing.assert_allclose(taus[-1], inner.tau)  # 1 N·m away: reached within 1 tick
    assert len(guarded.trips) == 1


def test_external_trip_from_the_loop(setup):
    _, _, guarded, state, ref = setup
    guarded.compute(at(state, 1), ref)
    guarded.trip(TripSource.COMMUNICATION, "link lost")
    assert_single_trip(guarded, TripSource.COMMUNICATION)
    assert guarded.trips[0].t == pytest.approx(1e-3)


def test_overrun_is_counted_and_trips_after_consecutive_overruns(panda):
    now = [0.0]

    class Slow(Scripted):
        sleep = 0.0

        def compute(self, state, ref):
            now[0] += self.sleep  # an injected clock: the tick "takes" this long
            return super().compute(state, ref)

    inner = Slow(7, panda.gravity(panda.home))
    limits = SafetyLimits.from_model(panda, compute_deadline=1e-3, overrun_ticks=3)
    guarded = SafetyController(inner, panda, limits, clock=lambda: now[0])
    state = RobotState(t=0.0, q=panda.home, v=np.zeros(7))
    ref = JointReference(t=0.0, q=panda.home, v=np.zeros(7), a=np.zeros(7))
    guarded.reset(state)
    schedule = [0.0, 5e-3, 0.0, 5e-3, 5e-3, 0.0]  # single overruns: counted, no trip
    for k, sleep in enumerate(schedule, start=1):
        inner.sleep = sleep
        guarded.compute(at(state, k), ref)
    assert guarded.overruns == 3
    assert guarded.mode is SafetyState.ARMED
    inner.sleep = 5e-3
    for k in range(10, 13):
        guarded.compute(at(state, k), ref)
    assert guarded.overruns == 6
    assert_single_trip(guarded, TripSource.OVERRUN)


def test_velocity_beyond_its_limit_trips(setup):
    model, _, guarded, state, ref = setup
    v = np.zeros(7)
    v[4] = 1.01 * model.limits.velocity_max[4]
    guarded.compute(at(state, 1, v=v), ref)
    assert_single_trip(guarded, TripSource.VELOCITY_LIMIT)
    assert "joint index 4" in guarded.trips[0].reason


def test_hard_position_limit_trips(setup):
    model, _, guarded, state, ref = setup
    q = state.q.copy()
    q[1] = model.limits.position_max[1] + 1e-3
    guarded.compute(at(state, 1, q=q), ref)
    assert_single_trip(guarded, TripSource.JOINT_LIMIT)


@pytest.mark.parametrize("side", [-1, 1])
def test_inside_the_margin_a_wall_pushes_back_without_tripping(panda, side):
    inner = Scripted(7, panda.gravity(panda.home))
    limits = dataclasses.replace(
        SafetyLimits.from_model(panda, position_margin=0.1), torque_rate_max=np.inf
    )
    guarded = SafetyController(inner, panda, limits)
    q = panda.home.copy()
    bound = limits.position_max[0] if side > 0 else limits.position_min[0]
    q[0] = bound - side * 0.05  # halfway into the 0.1 rad band of joint 0
    state = RobotState(t=0.0, q=q, v=np.zeros(7))
    guarded.reset(state)
    inner.tau = np.zeros(7)
    tau = guarded.compute(at(state, 1), JointReference(t=0, q=q, v=np.zeros(7), a=np.zeros(7))).tau
    assert guarded.mode is SafetyState.ARMED
    # k = torque_max / margin: half-way in, the wall asks for half the joint's torque.
    assert tau[0] == pytest.approx(-side * 0.5 * limits.torque_max[0])
    np.testing.assert_array_equal(tau[1:], 0.0)


def test_reset_rearms_and_forgets(setup):
    _, inner, guarded, state, ref = setup
    inner.fault = RuntimeError("x")
    guarded.compute(at(state, 1), ref)
    guarded.reset(state)
    assert guarded.mode is SafetyState.ARMED
    assert guarded.trips == ()


def test_reset_rejects_bad_states(setup):
    _, _, guarded, state, _ = setup
    with pytest.raises(DimensionMismatch):
        guarded.reset(RobotState(t=0.0, q=np.zeros(6), v=np.zeros(6)))
    with pytest.raises(NonFiniteValue):
        guarded.reset(state._replace(v=np.full(7, np.nan)))


def test_mismatched_parts_are_rejected(panda):
    with pytest.raises(DimensionMismatch):
        SafetyController(Scripted(6), panda)
    with pytest.raises(DimensionMismatch):
        SafetyController(Scripted(2), load_robot("planar2"), SafetyLimits.from_model(panda))
    with pytest.raises(ValueError, match="control_period"):
        SafetyController(Scripted(7), panda, control_period=0.0)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"torque_max": np.zeros(7)}, "torque_max must be positive"),
        ({"hold_ticks": 0}, "hold_ticks must be a positive integer"),
        ({"position_margin": np.full(7, 5.0)}, "position_margin must leave room"),
        ({"hold_damping": np.ones(6)}, r"shape \(6,\), expected \(7,\)"),
        ({"force_max": -1.0}, "force_max must be positive"),
    ],
)
def test_bad_limits_get_one_line_errors(panda, change, message):
    with pytest.raises(ValueError, match=message) as info:
        dataclasses.replace(SafetyLimits.from_model(panda), **change)
    assert "\n" not in str(info.value)


# --------------------------------------------------------------------------- closed loop


class NaNReadingPlant:
    """A MujocoPlant whose reading at one tick has NaN joint positions (a sensor fault);
    it records every torque it is asked to apply."""

    def __init__(self, plant: MujocoPlant, bad_tick: int) -> None:
        self.plant, self.bad_tick, self.ticks, self.taus = plant, bad_tick, 0, []

    def __getattr__(self, name):
        return getattr(self.plant, name)

    @property
    def dof(self):
        return self.plant.dof

    @property
    def timestep(self):
        return self.plant.timestep

    @property
    def time(self):
        return self.plant.time

    @property
    def provides(self):
        return self.plant.provides

    def tool_wrench(self):
        return self.plant.tool_wrench()

    def ground_truth(self):
        return self.plant.ground_truth()

    def step(self, tau, substeps=1):
        self.taus.append(np.array(tau))
        reading = self.plant.step(tau, substeps)  # raises NonFiniteValue on a NaN torque
        self.ticks += 1
        if self.ticks == self.bad_tick:
            return reading._replace(q=np.full(self.dof, np.nan))
        return reading


def test_nan_sensor_reading_in_the_closed_loop_ends_in_a_finite_hold():
    description = robot_description("panda")
    model = description.build_model()
    plant = NaNReadingPlant(MujocoPlant(description), bad_tick=100)
    inner = PDGravityController(model, PDGains.critically_damped(model))
    guarded = SafetyController(inner, model, SafetyLimits.from_model(model, hold_ticks=50))
    trajectory = QuinticTrajectory(model.home, model.home + 0.1, 0.3)
    log = simulate(plant, guarded, trajectory, duration=0.3)
    assert np.isfinite(np.array(plant.taus)).all()  # nothing non-finite reached the plant
    assert [trip.source for trip in guarded.trips] == [TripSource.NON_FINITE]
    assert guarded.trips[0].tick == 100
    # 50 ticks of hold, then stopped: zero torque, ramped at 1 N·m per tick.
    assert guarded.mode is SafetyState.STOPPED
    assert np.isfinite(log.tau).all()


def test_unguarded_run_is_unchanged_when_nothing_binds(panda):
    """Wrapped and bare PD+gravity give the same run when no limit binds (the rate limit
    is off here: the start from g(q) and slow motion keep the torques far inside)."""
    description = robot_description("panda")
    trajectory = QuinticTrajectory(panda.home, panda.home + 0.05, 0.2)
    inner = PDGravityController(panda, PDGains.critically_damped(panda))
    bare = simulate(MujocoPlant(description), inner, trajectory, duration=0.2)
    limits = dataclasses.replace(SafetyLimits.from_model(panda), torque_rate_max=np.inf)
    guarded = SafetyController(inner, panda, limits)
    wrapped = simulate(MujocoPlant(description), guarded, trajectory, duration=0.2)
    np.testing.assert_array_equal(wrapped.tau, bare.tau)
    assert guarded.trips == ()


# --------------------------------------------------------------------------- conformance


# `policy` needs a trained policy file (checked in tests/learning/test_policy_controller.py).
@pytest.mark.parametrize("name", sorted(set(CONTROLLERS) - {"policy"}))
def test_wrapped_registered_controller_conforms(name, rng):
    model = load_robot("panda")
    guarded = SafetyController(build_controller(name, model).controller, model)
    check_controller(guarded, model, rng, task_space=CONTROLLERS[name].task_space)
    assert guarded.trips == ()  # the law itself was checked, not the safe hold


def test_wrapped_controller_conforms_on_an_unlimited_robot(rng):
    model = load_robot("planar2")
    guarded = SafetyController(build_controller("pd_gravity", model).controller, model)
    check_controller(guarded, model, rng)
    assert guarded.trips == ()


# ------------------------------------------------------------------ every entry is guarded


def test_every_setup_is_guarded_by_default_and_the_log_says_whether(caplog):
    scenario = Scenario.from_dict({"robot": "panda", "duration": 1.0})
    setup = build_setup(scenario)
    assert isinstance(setup.controller, SafetyController)
    guarded = setup.run().log
    assert guarded.metadata["safety"] is True
    assert guarded.metadata["safety_trips"] == []
    bare_setup = build_setup(scenario, safety=False)
    assert not isinstance(bare_setup.controller, SafetyController)
    bare = bare_setup.run().log
    assert bare.metadata["safety"] is False
    # A run that never trips is the bare run, torque for torque: the default limits (the
    # Panda's, rate limit included) never bind on the default move.
    np.testing.assert_array_equal(guarded.tau, bare.tau)
    np.testing.assert_array_equal(guarded.q, bare.q)


def test_a_law_that_learns_over_trials_learns_behind_the_layer():
    scenario = Scenario.from_dict(
        {"robot": "panda", "duration": 1.0, "controller": {"name": "ilc", "trials": 3}}
    )
    setup = build_setup(scenario)
    assert isinstance(setup.controller, SafetyController)
    result = setup.run()
    assert len(result.trial_logs) == 3
    assert all(log.metadata["safety"] and not log.metadata["safety_trips"]
               for log in result.trial_logs)  # fmt: skip
    rms = [float(np.sqrt(np.mean(log.joint_error**2))) for log in result.trial_logs]
    assert rms[-1] < rms[0]  # the trials still drive the learner inside the layer


def test_the_ft_bound_is_the_sensors_rated_range_by_default(panda):
    assert SafetyLimits.from_model(panda).force_max == RATED_FORCE
    assert SafetyLimits.from_model(panda).moment_max == RATED_MOMENT
    sensor = ForceTorqueSensor(rated_force=100.0, rated_moment=5.0)
    limits = SafetyLimits.from_model(panda, force_sensor=sensor)
    assert (limits.force_max, limits.moment_max) == (100.0, 5.0)
    assert SafetyLimits.from_model(panda, force_sensor=sensor, force_max=50.0).force_max == 50.0
    with pytest.raises(ValueError, match="rated_force must be a positive number"):
        ForceTorqueSensor(rated_force=math.inf)


def test_rt_times_the_law_against_its_period():
    setup = real_time_setup("panda", "pd_gravity", rate_hz=500.0, duration_s=1.0)
    assert isinstance(setup.controller, SafetyController)
    assert setup.controller.limits.compute_deadline == pytest.approx(1 / 500.0)


def test_a_gain_that_pins_the_torque_at_its_limit_is_reported(caplog):
    scenario = Scenario.from_dict(
        {"robot": "panda", "duration": 1.0,
         "controller": {"name": "pd_gravity", "gains": {"kp": 1e12}}}
    )  # fmt: skip
    # Unguarded (behind the layer the arm trips its velocity limit within 0.1 s instead).
    setup = build_setup(scenario, safety=False)
    with caplog.at_level(logging.WARNING, logger="roboctl.experiments.setup"):
        log = setup.run().log
    warning = log.metadata["torque_saturation_warning"]
    assert "torque at its limit for most of the run" in warning
    assert "\n" not in warning
    assert warning in caplog.text
    calm = build_setup(Scenario.from_dict({"robot": "panda", "duration": 1.0}), safety=False)
    assert saturation_warning(calm.run().log, calm.model, calm.name) is None


@pytest.mark.parametrize("rate_limited", [True, False])
def test_the_compiled_limit_is_the_numpy_saturation_and_rate_limit_to_the_bit(rate_limited):
    # The kernel must give exactly the NumPy expression it replaced, binding or not, with an
    # infinite rate bound on some joints (the rate limit then leaves those to saturation).
    from roboctl.runtime.safety import _limit_into

    rng = np.random.default_rng(7)
    n = 7
    tau_max = rng.uniform(10.0, 90.0, n)
    delta = rng.uniform(0.1, 2.0, n)
    delta[[1, 4]] = np.inf
    for _ in range(200):
        tau = rng.normal(0.0, 60.0, n)
        last = rng.normal(0.0, 40.0, n)
        if rate_limited:
            lower = np.maximum(last - delta, -tau_max)
            upper = np.minimum(last + delta, tau_max)
        else:
            lower, upper = -tau_max, tau_max
        expected = np.minimum(np.maximum(tau, lower), upper)
        out = np.empty(n)
        assert _limit_into(tau, last, delta, tau_max, rate_limited, out)
        np.testing.assert_array_equal(out, expected)
        tau[rng.integers(n)] = rng.choice([np.nan, np.inf, -np.inf])
        assert not _limit_into(tau, last, delta, tau_max, rate_limited, out)
        np.testing.assert_array_equal(out, np.minimum(np.maximum(tau, lower), upper))


def test_the_compiled_state_checks_are_the_checks_they_replaced():
    # Each bit against the Python it replaced: any q or v entry non-finite; a joint not
    # strictly inside its soft position and speed bounds (NaN fails the comparison, so it
    # counts as outside too); any joint-reference entry non-finite. Edge values sit exactly
    # on a bound, where the strict inequality decides.
    from roboctl.runtime import safety

    rng = np.random.default_rng(5)
    n = 7
    lo, hi = rng.uniform(-3.0, -1.0, n), rng.uniform(1.0, 3.0, n)
    v_max = rng.uniform(1.0, 3.0, n)
    bounds = np.array([lo, hi, -v_max, v_max])
    special = [np.nan, np.inf, -np.inf]
    for _ in range(500):
        q, v = rng.uniform(-3.5, 3.5, n), rng.uniform(-3.5, 3.5, n)
        refs = [rng.normal(size=n) for _ in range(3)]
        for array in (q, v, *refs):
            if rng.random() < 0.15:
                array[rng.integers(n)] = rng.choice(special)
        if rng.random() < 0.2:
            j = rng.integers(n)
            q[j] = rng.choice([lo[j], hi[j]])
        expected = 0
        if not np.isfinite(q).all():
            expected |= safety._Q_NOT_FINITE
        if not np.isfinite(v).all():
            expected |= safety._V_NOT_FINITE
        inside = all(lo[i] < q[i] < hi[i] and -v_max[i] < v[i] < v_max[i] for i in range(n))
        if not inside:
            expected |= safety._IN_MARGIN
        if not all(np.isfinite(r).all() for r in refs):
            expected |= safety._REFERENCE_NOT_FINITE
        assert safety._state_checks(q, v, bounds, *refs) == expected


def test_a_state_or_reference_of_the_wrong_size_is_refused_not_read_past(panda):
    model = panda
    gains = PDGains.critically_damped(model, natural_frequency=10.0)
    layer = SafetyController(PDGravityController(model, gains), model)
    home, zero = model.home, np.zeros(model.dof)
    layer.reset(RobotState(0.0, home, zero))
    with pytest.raises(DimensionMismatch, match=r"state\.v"):
        layer.compute(
            RobotState(1e-3, home, np.zeros(model.dof + 3)), JointReference(0, home, zero, zero)
        )
    short = np.zeros(model.dof - 1)
    layer.compute(RobotState(2e-3, home, zero), JointReference(2e-3, short, short, short))
    assert layer.mode is SafetyState.HOLDING
    assert layer.trips[-1].source is TripSource.CONTROLLER
