"""The fault matrix: every fault the safety layer guards against, injected into a closed loop
on the MuJoCo Panda while it moves, ends in a safe state that is safe in physics — the trip
reported in the log, the brakes engaged, the arm stopped and staying put for the following
seconds — and no non-finite torque ever reaches the plant.

(The link's faults — packet loss, a killed server or client — are tested with the UDP link.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from roboctl.capability import Capability
from roboctl.controllers import PDGains, PDGravityController
from roboctl.models import robot_description
from roboctl.plants import ForceTorqueSensor, MujocoPlant, RigidBodyPlant
from roboctl.plants.plant import Brakes
from roboctl.runtime import simulate
from roboctl.runtime.run_log import RunLog
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.safety_events import SafetyState, TripSource
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.trajectories import QuinticTrajectory
from roboctl.types import Reference, RobotState, SensorReading, TorqueCommand

#: Control period [s] and the tick the fault starts at (mid-move: the arm at full speed).
PERIOD = 1e-3
FAULT_TICK = 500
#: Move of 1 s, then the reference holds; the run lasts until 2 s after the brakes engage.
MOVE_S = 1.0
#: Default hold before the brakes [ticks] (``SafetyLimits.hold_ticks``), and its most
#: without trustworthy readings (``blind_hold_ticks``: those faults are BLIND).
HOLD_TICKS, BLIND_HOLD_TICKS = 1000, 300
BLIND = ("NaN sensor", "stale sensor")
DURATION = (FAULT_TICK + HOLD_TICKS) * PERIOD + 2.0
#: Joint 0 heads for its upper limit (2.8973 rad), joint 1 lifts against gravity.
START = np.array([1.6, -0.9, 0.0, -2.356, 0.0, 1.571, 0.785])
END = START + np.array([0.6, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
#: Give of the locked joints once braked [rad]: the lock is MuJoCo's soft joint-limit
#: constraint (time constant 0.02 s), whose static give under the Panda's gravity load is
#: about (τ_g / M)·(0.02 s)² — a few mrad; a falling arm moves tenths of a radian in 2 s.
BRAKED_GIVE = 0.01


class FaultyPlant:
    """A MujocoPlant whose readings go bad from one tick on; it records every torque it is
    asked to apply. Everything else (brakes, ground truth) is the plant's."""

    def __init__(self, plant: MujocoPlant, fault: str) -> None:
        self.plant, self.fault, self.ticks = plant, fault, 0
        self.taus: list[np.ndarray] = []
        self._frozen: SensorReading | None = None

    def __getattr__(self, name: str):
        return getattr(self.plant, name)

    @property
    def dof(self) -> int:
        return self.plant.dof

    @property
    def timestep(self) -> float:
        return self.plant.timestep

    @property
    def time(self) -> float:
        return self.plant.time

    @property
    def provides(self) -> Capability:
        return self.plant.provides

    def reset(self, q, v=None) -> SensorReading:
        self.ticks, self.taus, self._frozen = 0, [], None
        return self.plant.reset(q, v)

    def step(self, tau, substeps: int = 1) -> SensorReading:
        self.taus.append(np.array(tau))
        reading = self.plant.step(tau, substeps)  # raises NonFiniteValue on a NaN torque
        self.ticks += 1
        if self.ticks < FAULT_TICK:
            return reading
        if self.fault == "NaN sensor":
            return reading._replace(q=np.full(self.dof, np.nan))
        if self.fault == "stale sensor":  # the same reading, timestamp and all, from now on
            self._frozen = self._frozen or reading
            return self._frozen
        if self.fault == "F/T spike" and self.ticks == FAULT_TICK:
            return reading._replace(wrench=np.array([0.0, 0.0, -2000.0, 0.0, 0.0, 0.0]))
        return reading


class FaultyLaw:
    """PD + gravity that goes wrong from one tick on: NaN or inf torques, an exception, or a
    compute that takes 5 ms on an injected clock."""

    def __init__(self, inner: PDGravityController, fault: str, clock: list[float]) -> None:
        self.inner, self.fault, self.clock, self.ticks = inner, fault, clock, 0

    @property
    def requires(self) -> Capability:
        # The engine hands the measured wrench only to a law that declares the sensor (a
        # force law): the F/T case is one.
        sensed = Capability.FT_SENSOR if self.fault == "F/T spike" else Capability.NONE
        return self.inner.requires | sensed

    @property
    def dof(self) -> int:
        return self.inner.dof

    def reset(self, state: RobotState) -> None:
        self.ticks = 0
        self.inner.reset(state)

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        self.ticks += 1
        command = self.inner.compute(state, ref)
        if self.ticks < FAULT_TICK:
            return command
        if self.fault in ("NaN command", "inf command"):
            tau = command.tau.copy()
            tau[1] = math.nan if self.fault == "NaN command" else math.inf
            return TorqueCommand(tau)
        if self.fault == "controller exception":
            raise RuntimeError("QP solver failed")
        if self.fault == "overrun":
            self.clock[0] += 5e-3  # the injected clock: this compute "took" 5 ms
        return command


#: Fault → the trip it must be reported as.
MATRIX = {
    "NaN command": TripSource.NON_FINITE,
    "inf command": TripSource.NON_FINITE,
    "NaN sensor": TripSource.NON_FINITE,
    "F/T spike": TripSource.WRENCH_LIMIT,
    "stale sensor": TripSource.SENSOR_WATCHDOG,
    "controller exception": TripSource.CONTROLLER,
    "overrun": TripSource.OVERRUN,
}


def run_with_fault(fault: str) -> tuple[RunLog, FaultyPlant, SafetyController]:
    description = robot_description("panda")
    model = description.build_model()
    # The F/T spike needs readings that carry a wrench; its bound is the default one (the
    # sensor's rated range), not one chosen for the test.
    sensor = ForceTorqueSensor() if fault == "F/T spike" else None
    plant = FaultyPlant(MujocoPlant(description, force_sensor=sensor), fault)
    now = [0.0]
    law = FaultyLaw(PDGravityController(model, PDGains.critically_damped(model)), fault, now)
    # The defaults, with the compute timed against the period as `rt` does.
    limits = SafetyLimits.from_model(model, compute_deadline=PERIOD)
    guarded = SafetyController(law, model, limits, control_period=PERIOD, clock=lambda: now[0])
    log = simulate(
        plant, guarded, QuinticTrajectory(START, END, MOVE_S), duration=DURATION,
        control_period=PERIOD,
    )  # fmt: skip
    return log, plant, guarded


@pytest.mark.parametrize("fault", list(MATRIX))
def test_every_fault_ends_braked_with_the_arm_put_and_the_trip_reported(fault):
    log, plant, guarded = run_with_fault(fault)
    model_limits = robot_description("panda").limits
    assert model_limits is not None
    # Nothing non-finite reached the plant, in any state of the layer.
    assert np.isfinite(np.array(plant.taus)).all()
    # The trip is reported — in the layer and in the log — as what it was, once.
    assert [trip.source for trip in guarded.trips] == [MATRIX[fault]]
    trips = log.metadata["safety_trips"]
    assert [trip["source"] for trip in trips] == [MATRIX[fault].value]
    assert log.metadata["safety"] is True
    # The trip comes within the watchdog's ticks of the fault (the overrun's three in a row,
    # the stale sensor's five repeats).
    assert FAULT_TICK - 1 <= trips[0]["tick"] <= FAULT_TICK + 5
    # The safe state: stopped, the brakes engaged after the hold.
    assert guarded.mode is SafetyState.STOPPED
    assert isinstance(plant, Brakes)
    assert plant.brakes_engaged
    braked_at = log.metadata["brakes_engaged_at"]
    trip_s = trips[0]["tick"] * PERIOD
    if fault in BLIND:  # dead-reckoned: braked once the predicted motion has died out
        assert trip_s < braked_at <= trip_s + BLIND_HOLD_TICKS * PERIOD
    else:
        assert braked_at == pytest.approx(trip_s + HOLD_TICKS * PERIOD)
    # In physics: the true arm (the log's q, v are the plant's) stays inside its limits and,
    # braked, stays put for the following 2 s instead of falling.
    assert (log.q > model_limits.position_min).all()
    assert (log.q < model_limits.position_max).all()
    braked = log.t >= braked_at + 0.05  # after the lock's ~20 ms time constant
    assert np.abs(log.q[braked] - log.q[braked][0]).max() < BRAKED_GIVE
    assert np.abs(log.v[braked]).max() < BRAKED_GIVE / 0.05


def test_stale_sensor_while_moving_decays_the_speed_instead_of_driving_the_arm():
    """The issue's case: readings freeze while the arm moves. Damping on the frozen velocity
    pushed the arm on (2.8 rad, 11 rad/s, past a limit); the hold's predicted state decays."""
    log, _, guarded = run_with_fault("stale sensor")
    trip_t = guarded.trips[0].t + 5 * PERIOD  # the watchdog's ticks after the last reading
    speed = np.linalg.norm(log.v, axis=1)
    at_trip = speed[np.searchsorted(log.t, trip_t)]
    assert at_trip > 0.3  # the fault came while the arm moved (quintic peak ≈ 0.9 rad/s)
    after = log.t > trip_t
    # Never faster than at the trip, and stopped (to a tenth) within half a second: the hold
    # damps with D = 0.2·τ_max/q̇_max on the Panda's inertia, a time constant below 0.2 s.
    assert speed[after].max() <= at_trip * 1.05
    assert speed[np.searchsorted(log.t, trip_t + 0.5)] < 0.1 * at_trip
    q_trip = log.q[np.searchsorted(log.t, trip_t)]
    assert np.abs(log.q[after] - q_trip).max() < 0.2


# ------------------------------------------------------------------------------ the brakes


@pytest.mark.parametrize("kind", ["mujoco", "rigid body"])
def test_engaged_brakes_hold_the_arm_where_zero_torque_drops_it(kind):
    """The Panda leaning forward (joint 1 at 1 rad), zero torque for 2 s: free, it falls
    (tenths of a radian); braked, it stays within the lock's give."""
    description = robot_description("panda")
    model = description.build_model()
    q0 = model.home.copy()
    q0[1] = 1.0
    drift = {}
    for braked in (False, True):
        plant = MujocoPlant(description) if kind == "mujoco" else RigidBodyPlant(model)
        plant.reset(q0)
        assert isinstance(plant, Brakes)
        assert not plant.brakes_engaged
        if braked:
            plant.engage_brakes()
        for _ in range(2000):
            reading = plant.step(np.zeros(7))
        drift[braked] = np.abs(reading.q - q0).max()
        # reset lets go of the brakes (a new run starts free).
        plant.reset(q0)
        assert not plant.brakes_engaged
    assert drift[False] > 0.3
    assert drift[True] < (BRAKED_GIVE if kind == "mujoco" else 1e-15)


def test_released_mujoco_brakes_give_back_the_file_limits():
    plant = MujocoPlant(robot_description("panda"))
    model = plant._model
    free_range, free_limited = model.jnt_range.copy(), model.jnt_limited.copy()
    plant.reset(robot_description("panda").build_model().home)
    plant.engage_brakes()
    assert plant.brakes_engaged
    plant.release_brakes()
    np.testing.assert_array_equal(model.jnt_range, free_range)
    np.testing.assert_array_equal(model.jnt_limited, free_limited)


def test_a_run_without_brakes_or_without_the_layer_says_so_in_the_log():
    description = robot_description("panda")
    model = description.build_model()
    trajectory = QuinticTrajectory(model.home, model.home + 0.05, 0.1)
    law = PDGravityController(model, PDGains.critically_damped(model))
    bare = simulate(MujocoPlant(description), law, trajectory, duration=0.1)
    assert bare.metadata["safety"] is False
    guarded = simulate(
        MujocoPlant(description), SafetyController(law, model), trajectory, duration=0.1
    )
    assert guarded.metadata["safety"] is True
    assert guarded.metadata["safety_trips"] == []
    assert guarded.metadata["safety_state"] == "armed"
    assert guarded.metadata["brakes_engaged_at"] is None
