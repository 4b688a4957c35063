"""UdpRobotLink ⇄ robot_server on loopback: packets, losses, faults, safe states, security.

Counts are asserted only in lockstep (an in-process server and its link on one simulated
clock, ``robot_server_fixture.Lockstep``), where they follow from the seeds alone. The tests
against a real server process (wall-clock, on a machine that may be loaded) assert what
holds however many ticks it manages.
"""

from __future__ import annotations

import os
import socket
import stat
import time

import numpy as np
import pytest

from roboctl.controllers import ComputedTorqueController
from roboctl.errors import CommunicationFault, NonFiniteValue, RoboctlError
from roboctl.models import load_robot
from roboctl.runtime import _udp_packets as pk
from roboctl.runtime import robot_server
from roboctl.runtime.link_statistics import PacketRejections, ServerStatistics
from roboctl.runtime.remote_run import run_over_link, run_remote
from roboctl.runtime.robot_server_process import RobotServerProcess
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.safety_events import SafetyState, TripSource
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.runtime.udp_link import LinkSetupError, UdpRobotLink, read_key_file, write_key_file
from roboctl.trajectories import QuinticTrajectory

from .robot_server_fixture import Lockstep, robot_server_fixture, seeded_draws  # noqa: F401

PANDA = load_robot("panda")
PANDA_TIMESTEP = 1e-3  # the servers' tick [s]
GRAVITY = PANDA.gravity(PANDA.home)


def guarded_computed_torque(limits: SafetyLimits | None = None) -> SafetyController:
    # Over the link its own miss detection is the dropout watchdog (as in run_remote); the
    # sensor watchdog waits as long.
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


@pytest.fixture
def lockstep():
    pair = Lockstep()
    yield pair
    pair.close()


# ------------------------------------------------------------------ faults, in lockstep


def test_ten_percent_packet_loss_both_ways_keeps_running():
    pair = Lockstep(loss_probability=0.1, server_loss_probability=0.1, seed=7)
    controller = guarded_computed_torque()
    result, completed = run_over_link(pair, controller, motion(), duration=0.5)
    stats = pair.link.statistics
    server = pair.close()
    assert completed
    assert result.fault is None
    assert controller.trips == ()
    assert controller.mode is SafetyState.ARMED
    assert np.isfinite(result.tau).all()
    # 500 ticks, one loss draw per command (client) and per state (server; its first draw
    # was the RESET's answer, which got through, or the session would not have started).
    dropped_commands = int(seeded_draws(7, 500, 0.1).sum())
    server_draws = seeded_draws(7, 501, 0.1)
    assert not server_draws[0]
    dropped_states = int(server_draws[1:].sum())
    assert 20 <= dropped_commands <= 90  # the seed gives a loss near 10 %
    assert stats.commands_dropped == dropped_commands
    assert stats.commands_sent == 500 - dropped_commands
    assert server is not None
    assert server.commands_received == stats.commands_sent
    assert server.commands_missed == dropped_commands  # each lost command: a held tick
    assert server.states_dropped == dropped_states
    assert stats.ticks_extrapolated == stats.states_lost == dropped_states
    assert stats.deadline_misses == 0
    assert server.ticks == 500
    assert server.safe_state == 0
    assert server.rejected.total == 0
    # The arm still tracks: held commands and extrapolated states cost little at 10%.
    assert np.abs(result.q[-1] - result.q_ref[-1]).max() < 0.02
    report = result._replace(link=stats, server=server).link_counters()
    assert report["commands_dropped"] == dropped_commands
    assert report["commands_lost"] == 0  # loopback loses nothing on its own
    assert report["ticks_held"] == dropped_commands
    assert report["ticks_extrapolated"] == dropped_states
    assert report["packets_rejected"] == dict.fromkeys(server.rejected._fields, 0)


def test_killed_server_is_a_communication_fault_and_a_safe_state():
    pair = Lockstep(max_missed_states=10)
    controller = guarded_computed_torque()
    trajectory = ActionAt(motion(), 0.1, pair.kill_server)
    result, completed = run_over_link(pair, controller, trajectory, duration=0.5)
    stats = pair.link.statistics
    with pytest.raises(CommunicationFault):  # and stays faulted
        pair.link.step(np.zeros(7))
    assert pair.close() is None  # nobody answers the BYE
    assert not completed
    assert result.fault is not None
    assert "no state" in result.fault
    assert controller.mode is SafetyState.HOLDING
    assert [trip.source for trip in controller.trips] == [TripSource.COMMUNICATION]
    assert np.isfinite(result.tau).all()
    # Killed as tick 100 began: the RESET's answer and the states of ticks 0-99 were used,
    # ticks 100-109 extrapolated, and the tenth miss raised.
    assert stats.longest_miss_streak == stats.ticks_extrapolated == 10
    assert stats.states_used == 101
    assert result.ticks == 110


def test_killed_server_process_is_a_communication_fault():
    # The real thing: SIGKILL, the kernel's port-unreachable answers, a wall clock. Killed at
    # the first tick, so whatever the load, the link's ten misses come after the kill.
    server = RobotServerProcess("panda", silence_timeout=5.0, lifetime=60.0, friction=False)
    try:
        controller = guarded_computed_torque()
        with UdpRobotLink(server.address, key=server.key, max_missed_states=10) as link:
            trajectory = ActionAt(motion(), 1e-3, server.kill)
            result, completed = run_over_link(link, controller, trajectory, duration=0.5)
            stats = link.statistics
    finally:
        server.stop()
    assert server.process.returncode == -9
    assert not completed
    assert result.fault is not None
    assert "no state" in result.fault
    assert controller.mode is SafetyState.HOLDING
    assert [trip.source for trip in controller.trips] == [TripSource.COMMUNICATION]
    assert np.isfinite(result.tau).all()
    assert stats.longest_miss_streak == 10


def test_a_killed_client_puts_the_server_in_its_safe_state(lockstep):
    lockstep.reset(PANDA.home)
    for _ in range(5):
        lockstep.step(GRAVITY)
    server = lockstep.server
    # The client dies: no more commands. The server holds the last one for 19 ticks, then
    # goes to gravity compensation + damping on the 20th miss.
    lockstep.run_server(19)
    assert not server.safe_state
    lockstep.run_server(1)
    assert server.safe_state
    lockstep.run_server(480)
    stats = server.statistics
    assert stats.safe_state == 1
    assert stats.commands_missed == stats.longest_miss_streak == 500
    # The arm stayed put (not fell): gravity compensation + damping.
    assert np.abs(server.reading.q - PANDA.home).max() < 0.05
    assert np.abs(server.reading.v).max() < 0.05
    # Every state says so; a client that comes back is told at once.
    with pytest.raises(CommunicationFault, match="safe state"):
        lockstep.link.await_state()
    # A second of its silence ends the session, so another client can start one.
    lockstep.clock.t += server.session_timeout
    server.tick()
    assert server.peer is None


def test_an_overrun_tick_is_counted_by_the_link_and_the_watchdog():
    pair = Lockstep()
    limits = SafetyLimits.from_model(PANDA, compute_deadline=2e-3, overrun_ticks=3)
    controller = guarded_computed_torque(limits)
    inner_compute = controller.inner.compute
    ticks = [0]

    def compute_with_one_overrun(state, ref):
        ticks[0] += 1
        if ticks[0] == 50:
            time.sleep(6e-3)  # past the compute deadline, for the watchdog's own clock
            pair.run_server(6)  # and the robot ran on for six ticks meanwhile
        return inner_compute(state, ref)

    controller.inner.compute = compute_with_one_overrun
    _result, completed = run_over_link(pair, controller, motion(0.2), duration=0.2)
    stats = pair.link.statistics
    server = pair.close()
    assert completed
    assert controller.overruns >= 1  # counted, one overrun does not trip
    assert controller.trips == ()
    assert stats.deadline_misses == 1
    assert stats.states_late == 6  # the states queued meanwhile were skipped for the newest
    assert server is not None
    assert server.commands_missed == 6
    assert server.safe_state == 0


def test_non_finite_torque_is_never_sent(lockstep):
    lockstep.reset(PANDA.home)
    with pytest.raises(NonFiniteValue):
        lockstep.link.step(np.full(7, np.nan))
    assert lockstep.link.statistics.commands_sent == 0
    lockstep.step(GRAVITY)
    assert lockstep.link.statistics.commands_sent == 1
    assert lockstep.server.statistics.commands_invalid == 0


def test_a_new_session_after_a_fault_starts_clean():
    pair = Lockstep(max_missed_states=3)
    pair.reset(PANDA.home)
    pair.step(GRAVITY)
    pair.run_server(50)  # the client stalls 50 ticks: the server holds, then goes safe
    with pytest.raises(CommunicationFault, match="safe state"):
        pair.step(GRAVITY)
    reading = pair.reset(PANDA.home)
    assert pair.link.faulted is None
    assert pair.server.statistics == type(pair.server.statistics)()  # counters restarted
    # The server keeps the clock, restarted with the session, at home.
    assert reading.t == 0.0
    np.testing.assert_allclose(reading.q, PANDA.home, atol=1e-12)
    later = pair.step(GRAVITY)
    assert later.t == pytest.approx(PANDA_TIMESTEP)
    pair.close()


# ------------------------------------------------------------------------ security


def test_a_reset_beyond_the_joint_limits_is_refused(lockstep):
    q = PANDA.home.copy()
    q[0] = PANDA.limits.position_max[0] + 3.0
    with pytest.raises(LinkSetupError, match="outside the robot's joint limits"):
        lockstep.reset(q)
    v = np.zeros(7)
    v[3] = 2 * PANDA.limits.velocity_max[3]
    with pytest.raises(LinkSetupError, match="outside the robot's joint limits"):
        lockstep.reset(PANDA.home, v)
    assert lockstep.server.statistics.rejected.limits == 2
    assert lockstep.server.peer is None  # no session was started
    lockstep.reset(PANDA.home)  # within limits: accepted
    assert lockstep.server.peer is not None


def test_a_hijack_from_a_second_socket_is_rejected_and_counted(lockstep):
    link, server = lockstep.link, lockstep.server
    lockstep.reset(PANDA.home)
    lockstep.step(GRAVITY)
    session = server.statistics
    attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    attacker.bind((pk.LOOPBACK, 0))
    try:
        # Without the key: a well-formed RESET and a 30 N·m COMMAND, sealed with a guess.
        forged = pk.Sealer(pk.new_key())
        q_v = np.concatenate((PANDA.home + 1.0, np.zeros(7))).tobytes()
        body = pk.RESET_EXTRA.pack(0.0, 0) + q_v
        attacker.sendto(forged.seal(pk.Kind.RESET, 7, 0, 0, 0.0, body), server.address)
        command = pk.COMMAND_EXTRA.pack(0) + np.full(7, 30.0).tobytes()
        attacker.sendto(forged.seal(pk.Kind.COMMAND, 7, 0, 99, 0.0, command), server.address)
        # With the key (a second client of the same user): a fresh challenge, then a RESET
        # and a COMMAND in the live session's name.
        keyed = pk.Sealer(Lockstep.KEY)
        attacker.sendto(keyed.seal(pk.Kind.HELLO, 0, 1, 0, 0.0), server.address)
        server.handle_queued()
        info = attacker.recv(pk.MAX_PACKET)
        challenge = keyed.open(info, {pk.Kind.INFO: pk.INFO_SIZE}).session
        reset = pk.RESET_EXTRA.pack(0.0, 0) + np.concatenate((PANDA.home, np.zeros(7))).tobytes()
        attacker.sendto(keyed.seal(pk.Kind.RESET, 7, challenge, 0, 0.0, reset), server.address)
        live = link._session
        attacker.sendto(keyed.seal(pk.Kind.COMMAND, 7, live, 10**6, 0.0, command), server.address)
        server.handle_queued()
        refusal = keyed.open(attacker.recv(pk.MAX_PACKET), pk.server_sizes(7))
    finally:
        attacker.close()
    assert refusal.kind is pk.Kind.REFUSED
    rejected = server.statistics.rejected
    assert rejected.mac == 2  # the forged RESET and COMMAND
    assert rejected.peer == 2  # the keyed RESET and COMMAND from another address
    assert rejected.total == 4
    # The session goes on, untouched: same peer, the 30 N·m never applied, the clock on.
    assert server.peer == link._sock.getsockname()
    assert server.statistics.commands_received == session.commands_received
    reading = lockstep.step(GRAVITY)
    assert reading.t == pytest.approx(2 * PANDA_TIMESTEP)
    assert np.abs(reading.tau_applied - GRAVITY).max() < 1e-9
    assert link.faulted is None


def test_a_second_client_of_a_real_server_is_refused_while_the_first_runs(robot_server):
    with UdpRobotLink(robot_server.address, key=robot_server.key, max_missed_states=10**4) as first:
        first.reset(PANDA.home)
        first.step(GRAVITY)
        received = first.statistics.states_received
        second = UdpRobotLink(robot_server.address, key=robot_server.key)
        with second, pytest.raises(RoboctlError, match="serving another client"):
            second.reset(PANDA.home)
        # The first session went on: the server still sends it states. A step on a loaded
        # machine may time out and extrapolate instead of waiting, so the count is read after
        # enough steps for the server's next states to have arrived (each waits up to the
        # link's timeout; a state arrives every 1 ms of the server's clock).
        for _ in range(200):
            first.step(GRAVITY)
            if first.statistics.states_received > received:
                break
        assert first.statistics.states_received > received
        stats = first.close()
    assert stats is not None
    assert stats.rejected.peer == 1


def test_a_separately_started_server_reads_its_key_file(tmp_path):
    key_file = tmp_path / "link.key"
    key = write_key_file(key_file)
    assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
    assert read_key_file(key_file) == key
    with RobotServerProcess("panda", friction=False, key_file=key_file) as server:
        with UdpRobotLink(server.address, key_file=key_file) as link:
            link.reset(PANDA.home)
            link.step(GRAVITY)
        # Another key is not answered (its packets fail the MAC check).
        with pytest.raises(CommunicationFault, match="with this link's key"):
            UdpRobotLink(server.address, key=pk.new_key(), connect_timeout=0.3)
        # rt --remote against it: refused up front without the key or for another robot;
        # with both right it runs, and the server is left running.
        port = server.address[1]
        with pytest.raises(LinkSetupError, match="needs its key"):
            run_remote("panda", guarded_computed_torque(), motion(0.1), duration=0.1,
                       server_port=port)  # fmt: skip
        planar = load_robot("planar2")
        law = ComputedTorqueController(planar, ComputedTorqueController.default_gains(planar))
        with pytest.raises(RoboctlError, match="7-joint robot, the model has 2"):
            run_remote("planar2", law, QuinticTrajectory(planar.home, planar.home, 0.1),
                       duration=0.1, server_port=port, key_file=key_file)  # fmt: skip
        result = run_remote("panda", guarded_computed_torque(), motion(0.1), duration=0.1,
                            server_port=port, key_file=key_file)  # fmt: skip
        assert result.server is not None  # it answered the BYE
        assert server.running


def test_key_files_must_be_private_and_hold_a_key(tmp_path, capsys):
    key_file = tmp_path / "link.key"
    assert robot_server.main(["--new-key-file", str(key_file)]) == 0
    assert capsys.readouterr().out == f"{key_file}\n"
    assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
    assert len(read_key_file(key_file)) == pk.KEY_SIZE
    with pytest.raises(LinkSetupError, match="already exists"):
        write_key_file(key_file)
    os.chmod(key_file, 0o644)
    with pytest.raises(LinkSetupError, match="chmod 600"):
        read_key_file(key_file)
    link = tmp_path / "link-to-key"
    link.symlink_to(key_file)
    with pytest.raises(LinkSetupError, match="not a link"):
        read_key_file(link)
    short = tmp_path / "short.key"
    short.write_text("abcd\n")
    short.chmod(0o600)
    with pytest.raises(LinkSetupError, match="at least 16"):
        read_key_file(short)
    with pytest.raises(LinkSetupError, match="does not exist"):
        read_key_file(tmp_path / "missing.key")


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--host", "0.0.0.0"], ["'0.0.0.0'", "loopback-only"]),
        ([], ["needs the link's key", "--key-file"]),
        (["--key-file", "/nonexistent/link.key"], ["/nonexistent/link.key", "does not exist"]),
        (["--new-key-file", "/nonexistent/dir/k"], ["/nonexistent/dir/k", "cannot create"]),
    ],
)
def test_server_refuses_bad_settings_in_one_line(argv, words, capsys):
    with pytest.raises(SystemExit) as exit_info:
        robot_server.main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("robot_server: error: ")
    assert "Traceback" not in err
    for word in words:
        assert word in err


def test_only_loopback_addresses():
    with pytest.raises(LinkSetupError, match="loopback-only"):
        UdpRobotLink(("192.168.1.10", 7000), key=pk.new_key())


def test_a_link_needs_the_servers_key():
    with pytest.raises(LinkSetupError, match="no key for the robot server"):
        UdpRobotLink(("127.0.0.1", 9))


def test_no_server_is_a_communication_fault():
    with pytest.raises(CommunicationFault, match="no robot server answered"):
        UdpRobotLink(("127.0.0.1", 9), key=pk.new_key(), connect_timeout=0.2)


def test_the_stats_packet_carries_every_counter():
    assert PacketRejections._fields == tuple(reason.name.lower() for reason in pk.Reject)
    stats = ServerStatistics(*range(1, 10), rejected=PacketRejections(*range(10, 19)))
    packed = pk.STATS_EXTRA.pack(*stats.counters())
    assert ServerStatistics.from_counters(pk.STATS_EXTRA.unpack(packed)) == stats
