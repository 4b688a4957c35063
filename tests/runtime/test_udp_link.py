"""UdpRobotLink ⇄ robot_server on loopback: packets, losses, faults, safe states.

Every run here is short (≤ 0.5 s of robot time); counters, never timings, are asserted.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from roboctl.controllers import ComputedTorqueController
from roboctl.errors import CommunicationFault, NonFiniteValue
from roboctl.models import load_robot
from roboctl.runtime.remote_run import run_over_link
from roboctl.runtime.robot_server_process import RobotServerProcess
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.safety_events import SafetyState, TripSource
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.runtime.udp_link import UdpRobotLink
from roboctl.trajectories import QuinticTrajectory

from .robot_server_fixture import robot_server_fixture  # noqa: F401 - the fixture

PANDA = load_robot("panda")


def guarded_computed_torque(limits: SafetyLimits | None = None) -> SafetyController:
    # Over the link its own miss detection is the dropout watchdog (as in run_remote); the
    # sensor watchdog waits as long, so a loaded 2-core machine stalling the server process
    # for a few ticks does not trip it.
    if limits is None:
        limits = SafetyLimits.from_model(PANDA, stale_sensor_ticks=20)
    inner = ComputedTorqueController(PANDA, ComputedTorqueController.default_gains(PANDA))
    return SafetyController(inner, PANDA, limits)


def motion(duration: float = 0.5) -> QuinticTrajectory:
    return QuinticTrajectory(PANDA.home, PANDA.home + 0.1, duration)


class ActionAt:
    """A trajectory that runs ``action`` once when first sampled at or after ``t``."""

    def __init__(self, inner, t, action):
        self.inner, self.t, self.action, self.done = inner, t, action, False
        self.dof, self.duration, self.provides = inner.dof, inner.duration, inner.provides

    def sample(self, t):
        if t >= self.t and not self.done:
            self.done = True
            self.action()
        return self.inner.sample(t)


def test_ten_percent_packet_loss_both_ways_keeps_running(robot_server):
    controller = guarded_computed_torque()
    with UdpRobotLink(
        robot_server.address, loss_probability=0.1, server_loss_probability=0.1, seed=7
    ) as link:
        result, completed = run_over_link(link, controller, motion(), duration=0.5)
        stats = link.statistics
        server = link.close()
    assert completed
    assert result.fault is None
    assert controller.trips == ()
    assert controller.mode is SafetyState.ARMED
    assert np.isfinite(result.tau).all()
    # Losses are counted on both sides: ~10% of 500 commands and of ~500 states.
    assert 20 <= stats.commands_dropped <= 90
    assert server is not None
    assert 20 <= server.states_dropped <= 120
    # Every dropped state is missed — of those the client's session covered: the server's
    # counters run on until close(), so the states it sent (or dropped) after the last one the
    # client took (sequence number received + lost − 1; the server numbered ticks + 1 states,
    # the RESET answer included) are outside the client's count.
    after_last = server.ticks + 1 - (stats.states_received + stats.states_lost)
    assert after_last >= 0
    assert stats.states_lost >= server.states_dropped - after_last
    assert server.commands_missed >= stats.commands_dropped  # each lost one was held over
    assert server.safe_state == 0
    # The arm still tracks: held commands and extrapolated states cost little at 10%.
    assert np.abs(result.q[-1] - result.q_ref[-1]).max() < 0.02


def test_killed_server_is_a_communication_fault_and_a_safe_state():
    server = RobotServerProcess("panda", silence_timeout=5.0, lifetime=60.0, friction=False)
    try:
        controller = guarded_computed_torque()
        with UdpRobotLink(server.address, max_missed_states=10) as link:
            result, completed = run_over_link(
                link, controller, ActionAt(motion(), 0.1, server.kill), duration=0.5
            )
            stats = link.statistics
            with pytest.raises(CommunicationFault):  # and stays faulted
                link.step(np.zeros(7))
    finally:
        server.stop()
    assert not completed
    assert result.fault is not None
    assert "no state" in result.fault
    assert controller.mode is SafetyState.HOLDING
    assert [trip.source for trip in controller.trips] == [TripSource.COMMUNICATION]
    assert np.isfinite(result.tau).all()
    assert stats.longest_miss_streak == 10  # extrapolated until the tenth miss
    assert 100 <= result.ticks < 500


def test_a_silent_client_puts_the_server_in_its_safe_state(robot_server):
    with UdpRobotLink(robot_server.address) as link:
        reading = link.reset(PANDA.home)
        gravity = PANDA.gravity(PANDA.home)
        for _ in range(5):
            reading = link.step(gravity)
        time.sleep(0.1)  # the server misses ~100 commands: more than its 20
        with pytest.raises(CommunicationFault, match="safe state"):
            link.step(gravity)
        server = link.close()
    assert server is not None
    assert server.safe_state == 1
    assert server.longest_miss_streak >= 20
    # Safe state: gravity compensation + damping, so the arm stayed put (not fell).
    assert np.abs(reading.q - PANDA.home).max() < 0.05


def test_an_overrun_tick_is_counted_by_the_link_and_the_watchdog(robot_server):
    limits = SafetyLimits.from_model(PANDA, compute_deadline=2e-3, overrun_ticks=3)
    controller = guarded_computed_torque(limits)
    inner_compute = controller.inner.compute
    ticks = [0]

    def compute_with_one_overrun(state, ref):
        ticks[0] += 1
        if ticks[0] == 50:
            time.sleep(6e-3)  # sleeps past the tick and the compute deadline
        return inner_compute(state, ref)

    controller.inner.compute = compute_with_one_overrun
    with UdpRobotLink(robot_server.address) as link:
        _result, completed = run_over_link(link, controller, motion(0.2), duration=0.2)
        stats = link.statistics
        server = link.close()
    assert completed
    assert controller.overruns >= 1  # counted, one overrun does not trip
    assert controller.trips == ()
    assert stats.deadline_misses >= 1
    assert stats.states_late >= 3  # the states queued meanwhile were skipped for the newest
    assert server is not None
    assert server.commands_missed >= 4
    assert server.safe_state == 0


def test_non_finite_torque_is_never_sent(robot_server):
    with UdpRobotLink(robot_server.address) as link:
        link.reset(PANDA.home)
        with pytest.raises(NonFiniteValue):
            link.step(np.full(7, np.nan))
        assert link.statistics.commands_sent == 0
        link.step(PANDA.gravity(PANDA.home))
        assert link.statistics.commands_sent == 1
        server = link.close()
    assert server is not None
    assert server.commands_invalid == 0


def test_a_new_session_after_a_fault_starts_clean(robot_server):
    with UdpRobotLink(robot_server.address, max_missed_states=3) as link:
        link.reset(PANDA.home)
        time.sleep(0.05)
        with pytest.raises(CommunicationFault):
            link.step(PANDA.gravity(PANDA.home))
        reading = link.reset(PANDA.home)
        assert link.faulted is None
        # The server keeps the clock: its first state after RESET is at t = 0, or a tick or
        # two later if it stepped (under the held gravity command, at rest to ~1e-20 rad)
        # before the state went out — how many depends on the machine's load, so the bound
        # is what tells a restarted clock apart: far below the 50 ms the old session ran.
        # Either way the session restarted at home.
        np.testing.assert_allclose(reading.q, PANDA.home, atol=1e-12)
        assert reading.t < 0.05
        later = link.step(PANDA.gravity(PANDA.home))
        assert reading.t < later.t < reading.t + 0.05


def test_only_loopback_addresses():
    with pytest.raises(ValueError, match="loopback-only"):
        UdpRobotLink(("192.168.1.10", 7000))


def test_no_server_is_a_communication_fault():
    with pytest.raises(CommunicationFault, match="no robot server answered"):
        UdpRobotLink(("127.0.0.1", 9), connect_timeout=0.2)
