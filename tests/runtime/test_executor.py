"""MultiRateExecutor: schedule, order, hand-over, overrun skipping, equivalence with simulate."""

from __future__ import annotations

import logging
import math
import time

import numpy as np
import pinocchio as pin
import pytest

from roboctl.capability import Capability
from roboctl.controllers import ComputedTorqueController
from roboctl.errors import DimensionMismatch
from roboctl.estimators.finite_difference import FiniteDifferenceEstimator
from roboctl.models import load_robot
from roboctl.plants import JointSensors, RigidBodyPlant
from roboctl.runtime import simulate
from roboctl.runtime.executor import (
    ControllerLayer,
    Handover,
    LayerRole,
    MultiRateExecutor,
    ScheduledLayer,
    TrajectoryLayer,
)
from roboctl.runtime.pacing import PacingStrategy, RealTimeOptions
from roboctl.runtime.timing import TIMING_KEYS
from roboctl.trajectories import QuinticTrajectory
from roboctl.types import RobotState, SensorReading, TaskReference, TorqueCommand


class StillPlant:
    """A two-joint plant that stays at rest and counts its steps (fast, deterministic)."""

    dof = 2
    timestep = 1e-3
    provides = Capability.NONE

    def __init__(self) -> None:
        self.steps = 0
        self.torques: list[np.ndarray] = []

    def reset(self, q, v=None) -> SensorReading:
        self.steps = 0
        return self._read(np.zeros(2))

    def step(self, tau, substeps: int = 1) -> SensorReading:
        self.steps += substeps
        self.torques.append(np.array(tau))
        return self._read(np.asarray(tau))

    def _read(self, tau) -> SensorReading:
        return SensorReading(
            t=self.steps * self.timestep, q=np.zeros(2), v=np.zeros(2), tau_applied=tau
        )


class Recording:
    """A layer that records (name, t, upstream) and outputs f(t) (or a torque, as servo)."""

    def __init__(self, name, calls, output=None, on_update=None) -> None:
        self.name, self.calls = name, calls
        self.output = output or (lambda t: np.array([math.sin(3.0 * t), t * t]))
        self.on_update = on_update
        self.upstream: list[tuple[float, object]] = []

    def reset(self, state: RobotState) -> None:
        self.upstream.clear()

    def update(self, t: float, state: RobotState, upstream: object):
        self.calls.append((self.name, t))
        self.upstream.append((t, upstream))
        if self.on_update is not None:
            self.on_update(t)
        return self.output(t)


def torque(t: float) -> TorqueCommand:
    return TorqueCommand(tau=np.array([t, -t]))


def four_layers(calls, handover=Handover.ZERO_ORDER_HOLD):
    layers = {
        LayerRole.PLANNING: Recording("planning", calls),
        LayerRole.MOTION: Recording("motion", calls),
        LayerRole.FORCE: Recording("force", calls),
        LayerRole.SERVO: Recording("servo", calls, output=torque),
    }
    rates = {LayerRole.PLANNING: 10.0, LayerRole.MOTION: 100.0, LayerRole.FORCE: 500.0,
             LayerRole.SERVO: 1000.0}  # fmt: skip
    # Given fastest first on purpose: the executor orders them by role.
    scheduled = [
        ScheduledLayer(role, layers[role], rates[role], handover) for role in reversed(LayerRole)
    ]
    return layers, rates, scheduled


def test_each_layer_runs_rate_times_duration_in_the_documented_order():
    calls: list[tuple[str, float]] = []
    _, rates, scheduled = four_layers(calls)
    plant = StillPlant()
    result = MultiRateExecutor(plant, scheduled).run(0.5, q0=np.zeros(2))
    names = [name for name, _ in calls]
    for role, rate in rates.items():
        assert names.count(role.name.lower()) == round(rate * 0.5)
        assert result.timing.layer(role.name.lower()).ticks == round(rate * 0.5)
    # Tick k (t = k / 1 kHz) runs the due layers slowest first: the whole call sequence is
    # the concatenation, tick by tick, of the due layers in role order.
    expected = []
    for k in range(500):
        for role, rate in rates.items():
            if k % round(1000.0 / rate) == 0:
                expected.append((role.name.lower(), k / 1000.0))
    assert calls == expected
    assert plant.steps == 500  # one plant step per base tick
    assert result.log is not None
    np.testing.assert_array_equal(result.log.t, np.arange(500) / 1000.0)
    np.testing.assert_array_equal(result.log.tau[:, 0], np.arange(500) / 1000.0)
    unlogged = MultiRateExecutor(StillPlant(), scheduled).run(0.1, q0=np.zeros(2), record_log=False)
    assert unlogged.log is None
    assert unlogged.timing.overall.ticks == 100


def test_zero_order_hold_hands_over_the_latest_slower_output():
    calls: list[tuple[str, float]] = []
    layers, _, scheduled = four_layers(calls, Handover.ZERO_ORDER_HOLD)
    MultiRateExecutor(StillPlant(), scheduled).run(0.2, q0=np.zeros(2))
    f = layers[LayerRole.PLANNING].output
    assert all(upstream is None for _, upstream in layers[LayerRole.PLANNING].upstream)
    for faster, slower_rate in ((LayerRole.MOTION, 10.0), (LayerRole.FORCE, 100.0),
                                (LayerRole.SERVO, 500.0)):  # fmt: skip
        for t, upstream in layers[faster].upstream:
            held_since = math.floor(t * slower_rate + 1e-9) / slower_rate
            # Exactly the value computed at the last release: nothing is recomputed.
            np.testing.assert_array_equal(upstream, f(held_since))


def test_linear_hand_over_ramps_from_the_previous_to_the_latest_output():
    calls: list[tuple[str, float]] = []
    layers, _, scheduled = four_layers(calls, Handover.LINEAR)
    MultiRateExecutor(StillPlant(), scheduled).run(0.2, q0=np.zeros(2))
    f = layers[LayerRole.PLANNING].output
    for faster, rate in ((LayerRole.MOTION, 10.0), (LayerRole.FORCE, 100.0),
                         (LayerRole.SERVO, 500.0)):  # fmt: skip
        for t, upstream in layers[faster].upstream:
            j = math.floor(t * rate + 1e-9)
            latest, previous = f(j / rate), f(max(j - 1, 0) / rate)
            s = t * rate - j
            # One rounding of a + s (b − a) on values of order 1: a few ulps.
            np.testing.assert_allclose(upstream, previous + s * (latest - previous), atol=1e-14)


def test_linear_hand_over_with_lead_passes_through_the_trajectory_samples():
    model = load_robot("planar2")
    trajectory = QuinticTrajectory(model.home, model.home + 0.5, 0.2)
    calls: list[tuple[str, float]] = []
    servo = Recording("servo", calls, output=torque)
    scheduled = [
        ScheduledLayer(LayerRole.MOTION, TrajectoryLayer(trajectory, lead_s=0.01), 100.0),
        ScheduledLayer(LayerRole.SERVO, servo, 1000.0, Handover.LINEAR),
    ]
    MultiRateExecutor(StillPlant(), scheduled).run(0.2, q0=np.zeros(2))
    for t, reference in servo.upstream[10:]:  # after the first motion period (held)
        knot = t * 100.0
        if abs(knot - round(knot)) < 1e-9:
            # At a motion knot the ramp is at its start: the sample computed one period ago
            # for this very time. Tolerance: a + 0 (b − a) evaluated in floating point.
            sample = trajectory.sample(round(knot) / 100.0)
            np.testing.assert_allclose(reference.q, sample.q, atol=1e-15)
            np.testing.assert_allclose(reference.v, sample.v, atol=1e-13)
        else:  # between knots: the chord, within the quintic's curvature over 10 ms
            np.testing.assert_allclose(reference.q, trajectory.sample(t).q, atol=1e-3)


def test_linear_hand_over_interpolates_a_tool_reference_along_se3():
    start = pin.SE3(np.eye(3), np.array([0.3, 0.0, 0.5]))
    end = pin.SE3(pin.exp3(np.array([0.0, 0.0, 0.4])), np.array([0.5, 0.2, 0.5]))

    def reference(t: float) -> TaskReference:
        pose = start if t < 0.01 else end  # the motion layer jumps once, at 10 ms
        return TaskReference(
            t=t, pose=pose, twist=np.full(6, t), acceleration=np.zeros(6), posture=np.zeros(2)
        )

    calls: list[tuple[str, float]] = []
    servo = Recording("servo", calls, output=torque)
    scheduled = [
        ScheduledLayer(LayerRole.MOTION, Recording("motion", calls, output=reference), 100.0),
        ScheduledLayer(LayerRole.SERVO, servo, 1000.0, Handover.LINEAR),
    ]
    log = MultiRateExecutor(StillPlant(), scheduled).run(0.03, q0=np.zeros(2)).log
    t, halfway = servo.upstream[15]  # 15 ms: half-way from the 10 ms output to the 20 ms one
    assert t == pytest.approx(0.015)
    # Half-way: the midpoint of the straight line, half the rotation angle about the same
    # axis (a few roundings of values of order 1).
    np.testing.assert_allclose(halfway.pose.translation, [0.4, 0.1, 0.5], atol=1e-12)
    np.testing.assert_allclose(pin.log3(halfway.pose.rotation), [0, 0, 0.2], atol=1e-12)
    np.testing.assert_allclose(halfway.twist, np.full(6, 0.005), atol=1e-15)
    assert log is not None
    np.testing.assert_allclose(log.task_position_ref[15], [0.4, 0.1, 0.5], atol=1e-12)


@pytest.mark.parametrize("with_estimator", [False, True], ids=["readings", "estimator"])
def test_executor_equals_simulate_for_one_trajectory_and_one_controller_layer(with_estimator):
    model = load_robot("panda")
    trajectory = QuinticTrajectory(model.home, model.home + 0.2, 0.2)
    controller = ComputedTorqueController(model, ComputedTorqueController.default_gains(model))
    # Encoder quantisation makes the estimator's output differ from the readings.
    plant = RigidBodyPlant(model, sensors=JointSensors.from_counts(2**16))
    estimator = FiniteDifferenceEstimator(1e-3) if with_estimator else None
    expected = simulate(plant, controller, trajectory, duration=0.3, estimator=estimator)
    executor = MultiRateExecutor(
        plant,
        [
            ScheduledLayer(LayerRole.MOTION, TrajectoryLayer(trajectory), 1000.0),
            ScheduledLayer(LayerRole.SERVO, ControllerLayer(controller), 1000.0),
        ],
        estimator=estimator,
    )
    log = executor.run(0.3, q0=trajectory.sample(0.0).q).log
    assert log is not None
    assert log.steps == expected.steps == 300
    # The executor's tick times are k / 1000 Hz, simulate's k · 1e-3 s: they differ by an ulp
    # (~1e-19 s), which through the reference's slope and the gains moves the torque by
    # far less than 1e-12 N·m; everything else is the same arithmetic in the same order.
    for name in ("t", "q", "v", "q_measured", "v_measured", "q_estimated", "v_estimated",
                 "q_ref", "v_ref", "a_ref", "tau", "tau_applied", "wrench"):  # fmt: skip
        np.testing.assert_allclose(getattr(log, name), getattr(expected, name), atol=1e-12)
    np.testing.assert_array_equal(log.task_position_ref, expected.task_position_ref)  # NaN


class FakeClock:
    """Time passes 1 µs per reading, and jumps when a layer 'sleeps': a deterministic clock."""

    def __init__(self) -> None:
        self.now = 1_000_000_000

    def __call__(self) -> int:
        self.now += 1_000
        return self.now

    def sleep_s(self, seconds: float) -> None:
        self.now += round(seconds * 1e9)


def test_an_overrun_skips_the_missed_cycles_and_the_run_goes_on():
    clock = FakeClock()
    calls: list[tuple[str, float]] = []

    def stall(t: float) -> None:
        if abs(t - 0.027) < 1e-9:
            clock.sleep_s(0.0255)  # tick 27 ends at ~52.5 ms: ticks 28..52 are late

    motion = Recording("motion", calls)
    servo = Recording("servo", calls, output=torque, on_update=stall)
    plant = StillPlant()
    executor = MultiRateExecutor(
        plant,
        [ScheduledLayer(LayerRole.MOTION, motion, 100.0),
         ScheduledLayer(LayerRole.SERVO, servo, 1000.0)],
        clock_ns=clock,
    )  # fmt: skip
    result = executor.run(
        0.1, q0=np.zeros(2), real_time=RealTimeOptions(pacing=PacingStrategy.BUSY_WAIT)
    )
    timing = result.timing
    servo_times = [t for name, t in calls if name == "servo"]
    skipped = [k / 1000 for k in range(28, 53)]
    assert servo_times == [k / 1000 for k in range(100) if k / 1000 not in skipped]
    assert timing.overall.deadline_misses == 25
    assert timing.overall.overruns == 1
    assert timing.layer("servo").deadline_misses == 25
    assert timing.overall.ticks == 75
    # Motion releases at 30, 40 and 50 ms fell in the gap: it runs once, late, at the next
    # executed tick (53 ms), not three times to catch up — two cycles missed.
    motion_times = [t for name, t in calls if name == "motion"]
    assert motion_times == [0.0, 0.01, 0.02, 0.053, 0.06, 0.07, 0.08, 0.09]
    assert timing.layer("motion").deadline_misses == 2
    # The plant held the last torque over the skipped ticks: its time still covers the run.
    assert plant.steps == 100
    np.testing.assert_array_equal(plant.torques[27], [0.027, -0.027])
    assert result.log is not None
    assert result.log.steps == 75
    assert result.log.t[-1] == pytest.approx(0.099)
    # The gap shows in the period error: 26 periods instead of one.
    assert timing.overall.period_error_us_max == pytest.approx(25_000, abs=100)


class DelayedStillPlant(StillPlant):
    """StillPlant behind a one-step delay of the torque: each step applies the torque of the
    step before, so the hold over skipped ticks applies another torque than the tick's own."""

    def reset(self, q, v=None) -> SensorReading:
        self._queued = np.zeros(2)
        return super().reset(q, v)

    def step(self, tau, substeps: int = 1) -> SensorReading:
        applied, self._queued = self._queued, np.array(tau)
        self.steps += substeps
        self.torques.append(applied)
        return self._read(applied)


@pytest.mark.parametrize("lockstep", [True, False], ids=["lockstep", "multi-rate"])
def test_each_row_logs_the_torque_its_own_step_applied_across_an_overrun(lockstep):
    # A row's applied torque comes with the next reading, but after an overrun the next
    # reading is the hold's: the row must still log its own step's torque.
    clock = FakeClock()

    def stall(t: float) -> None:
        if abs(t - 0.027) < 1e-9:
            clock.sleep_s(0.0255)

    servo = Recording("servo", [], output=torque, on_update=stall)
    motion_rate = 1000.0 if lockstep else 100.0
    plant = DelayedStillPlant()
    executor = MultiRateExecutor(
        plant,
        [ScheduledLayer(LayerRole.MOTION, Recording("motion", []), motion_rate),
         ScheduledLayer(LayerRole.SERVO, servo, 1000.0)],
        clock_ns=clock,
    )  # fmt: skip
    log = executor.run(
        0.1, q0=np.zeros(2), real_time=RealTimeOptions(pacing=PacingStrategy.BUSY_WAIT)
    ).log
    assert log is not None
    # The plant's steps in order: one per executed tick (ticks 0-27, then 53-99), with the
    # hold over the skipped ticks as step 28, which no row owns.
    own_steps = plant.torques[:28] + plant.torques[29:]
    np.testing.assert_array_equal(log.tau_applied, np.array(own_steps))
    # One step late: row 27's step applied tick 26's command, the hold tick 27's.
    np.testing.assert_array_equal(log.tau_applied[27], torque(0.026).tau)
    np.testing.assert_array_equal(plant.torques[28], torque(0.027).tau)


class CountingLayer(Recording):
    """A servo layer that counts its updates across copies (a class-wide tally)."""

    updates_of_copies = 0

    def __deepcopy__(self, memo):
        twin = CountingLayer(self.name, [], output=self.output)
        twin.is_copy = True
        return twin

    def update(self, t, state, upstream):
        if getattr(self, "is_copy", False):
            CountingLayer.updates_of_copies += 1
        return super().update(t, state, upstream)


class Uncopyable(Recording):
    def __deepcopy__(self, memo):
        raise TypeError("holds a socket")


@pytest.mark.parametrize("handover", list(Handover))
def test_a_real_time_run_warms_up_on_copies_before_its_first_deadline(handover, caplog):
    # A compiled kernel's first call loads its machine code (milliseconds): a real-time run
    # makes two ticks' calls on copies of its layers first, so the first deadline is not
    # spent on it; the layers themselves, and the log, see nothing of it.
    calls: list[tuple[str, float]] = []
    CountingLayer.updates_of_copies = 0
    servo = CountingLayer("servo", calls, output=torque)
    executor = MultiRateExecutor(
        StillPlant(),
        [ScheduledLayer(LayerRole.MOTION, Recording("motion", calls), 500.0),
         ScheduledLayer(LayerRole.SERVO, servo, 1000.0, handover)],
        clock_ns=FakeClock(),
    )  # fmt: skip
    options = RealTimeOptions(pacing=PacingStrategy.BUSY_WAIT)
    result = executor.run(0.01, q0=np.zeros(2), real_time=options)
    assert CountingLayer.updates_of_copies == 2
    assert [t for name, t in calls if name == "servo"] == [k / 1000 for k in range(10)]
    assert result.log is not None
    assert result.log.steps == 10
    # In simulated time nothing is warmed up.
    executor.run(0.01, q0=np.zeros(2))
    assert CountingLayer.updates_of_copies == 2
    # A layer that cannot be copied is not warmed; the run goes on, and says so.
    executor = MultiRateExecutor(
        StillPlant(), [ScheduledLayer(LayerRole.SERVO, Uncopyable("servo", [], output=torque),
                                      1000.0)], clock_ns=FakeClock(),
    )  # fmt: skip
    with caplog.at_level(logging.INFO, logger="roboctl.runtime.executor"):
        assert executor.run(0.01, q0=np.zeros(2), real_time=options).log.steps == 10
    assert "not warmed up before the run (TypeError: holds a socket)" in caplog.text


def test_a_real_overrun_is_counted_and_skipped_on_the_wall_clock():
    calls: list[tuple[str, float]] = []

    def stall(t: float) -> None:
        if abs(t - 0.05) < 1e-9:
            time.sleep(0.0055)  # at least 5 deadlines pass

    servo = Recording("servo", calls, output=torque, on_update=stall)
    plant = StillPlant()
    executor = MultiRateExecutor(plant, [ScheduledLayer(LayerRole.SERVO, servo, 1000.0)])
    # HYBRID: a loop that sleeps most of each period keeps its slices on a loaded machine,
    # where a busy-waiter is preempted for whole scheduler slices.
    options = RealTimeOptions(pacing=PacingStrategy.HYBRID)
    result = executor.run(0.2, q0=np.zeros(2), real_time=options)
    timing = result.timing.overall
    assert timing.deadline_misses >= 5
    assert timing.overruns >= 1
    assert timing.ticks + timing.deadline_misses == 200
    # Sanity only: a loaded shared machine preempts for whole scheduler slices (we have seen
    # a quarter of the ticks lost to that at a load of 3 on 2 cores), on top of the stall.
    assert timing.ticks >= 50
    times = np.array([t for _, t in calls])
    assert (np.diff(times) >= 0.0055).any()  # the skipped ticks never ran
    assert plant.steps == 200


@pytest.mark.parametrize("pacing", list(PacingStrategy))
def test_real_time_runs_report_statistics_per_layer(pacing):
    calls: list[tuple[str, float]] = []
    scheduled = [
        ScheduledLayer(LayerRole.MOTION, Recording("motion", calls), 100.0),
        ScheduledLayer(LayerRole.SERVO, Recording("servo", calls, output=torque), 1000.0),
    ]
    result = MultiRateExecutor(StillPlant(), scheduled).run(
        0.1, q0=np.zeros(2), real_time=RealTimeOptions(pacing=pacing)
    )
    summary = result.to_dict()
    for key in TIMING_KEYS:
        assert key in summary
        for layer in ("motion", "servo"):
            assert key in summary["layers"][layer]
    assert summary["pacing"] == pacing.name
    assert summary["real_time"] is True
    assert summary["gc_paused"] is True
    assert summary["ticks"] + summary["deadline_misses"] == 100
    # Sanity only: on a loaded shared machine a busy-waiter can lose half its ticks to
    # preemption; the loop must still run and account for every tick.
    assert summary["ticks"] >= 10
    # Paced: the last tick waits for its deadline, 100 ms after the first (1 ms after start).
    assert summary["wall_time_s"] >= 0.1
    assert summary["period_error_us_p50"] >= 0.0
    assert summary["compute_us_p99"] > 0.0


def test_simulated_time_has_exact_periods_and_no_misses():
    calls: list[tuple[str, float]] = []
    _, _, scheduled = four_layers(calls)
    summary = MultiRateExecutor(StillPlant(), scheduled).run(0.1, q0=np.zeros(2)).to_dict()
    assert summary["real_time"] is False
    assert summary["pacing"] is None
    assert summary["deadline_misses"] == 0
    assert summary["period_error_us_max"] == 0.0
    assert summary["layers"]["planning"]["period_error_us_p50"] is None  # ran once: no period


def test_rates_must_divide_the_servo_rate():
    calls: list[tuple[str, float]] = []
    servo = ScheduledLayer(LayerRole.SERVO, Recording("servo", calls, output=torque), 1000.0)
    force = ScheduledLayer(LayerRole.FORCE, Recording("force", calls), 700.0)
    with pytest.raises(ValueError, match="force rate 700 Hz does not divide") as info:
        MultiRateExecutor(StillPlant(), [force, servo])
    message = str(info.value)
    assert "\n" not in message
    assert "1000, 500 Hz" in message  # the rates in the force band that work
    motion = ScheduledLayer(LayerRole.MOTION, Recording("motion", calls), 2000.0)
    with pytest.raises(ValueError, match="faster than the 1000 Hz servo rate"):
        MultiRateExecutor(StillPlant(), [motion, servo])
    third = ScheduledLayer(LayerRole.MOTION, Recording("motion", calls), 1000.0 / 3)
    assert MultiRateExecutor(StillPlant(), [third, servo]).divisors == (3, 1)


def test_bad_schedules_are_refused_at_construction():
    calls: list[tuple[str, float]] = []
    servo = ScheduledLayer(LayerRole.SERVO, Recording("servo", calls, output=torque), 1000.0)
    motion = ScheduledLayer(LayerRole.MOTION, Recording("motion", calls), 100.0)
    with pytest.raises(ValueError, match="SERVO layer is required"):
        MultiRateExecutor(StillPlant(), [motion])
    with pytest.raises(ValueError, match="each role may appear once"):
        MultiRateExecutor(StillPlant(), [motion, motion, servo])
    with pytest.raises(ValueError, match="positive number"):
        ScheduledLayer(LayerRole.SERVO, servo.layer, 0.0)
    with pytest.raises(TypeError, match="LayerRole"):
        ScheduledLayer("servo", servo.layer, 1000.0)  # type: ignore[arg-type]
    fast = ScheduledLayer(LayerRole.SERVO, servo.layer, 3000.0)
    with pytest.raises(ValueError, match="not an integer multiple of the plant timestep"):
        MultiRateExecutor(StillPlant(), [fast])  # 1/3 ms is not a multiple of 1 ms
    executor = MultiRateExecutor(StillPlant(), [motion, servo])
    with pytest.raises(ValueError, match="not a whole number of 1000 Hz base ticks"):
        executor.run(0.0105, q0=np.zeros(2))
    panda = load_robot("panda")
    controller = ComputedTorqueController(panda, ComputedTorqueController.default_gains(panda))
    wrong = ScheduledLayer(LayerRole.SERVO, ControllerLayer(controller), 1000.0)
    with pytest.raises(DimensionMismatch, match="servo layer joints"):
        MultiRateExecutor(StillPlant(), [wrong])


def test_the_servo_layer_must_produce_a_torque_command():
    calls: list[tuple[str, float]] = []
    servo = ScheduledLayer(LayerRole.SERVO, Recording("servo", calls), 1000.0)  # outputs arrays
    with pytest.raises(TypeError, match="not a TorqueCommand"):
        MultiRateExecutor(StillPlant(), [servo]).run(0.01, q0=np.zeros(2))


def test_linear_hand_over_refuses_outputs_it_cannot_interpolate():
    calls: list[tuple[str, float]] = []
    scheduled = [
        ScheduledLayer(LayerRole.MOTION, Recording("motion", calls, output=str), 100.0),
        ScheduledLayer(LayerRole.SERVO, Recording("servo", calls, output=torque), 1000.0,
                       Handover.LINEAR),
    ]  # fmt: skip
    with pytest.raises(TypeError, match="cannot interpolate str"):
        MultiRateExecutor(StillPlant(), scheduled).run(0.05, q0=np.zeros(2))
