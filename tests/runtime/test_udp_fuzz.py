"""Fuzzing the robot link's parsers: no datagram makes the server's per-packet handling (or
the client's) raise, none of them is accepted unless authentic and in order, and every one
dropped is counted once, by its reason.

The server is in-process (``RobotServer.handle``, fast) on a simulated clock that moves a
second per example, so each one arrives with its sender's rate-limit bucket full and reaches
the parser; one smoke test sends junk at a real server process during a session.
"""

from __future__ import annotations

import socket

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from roboctl.models import load_robot, robot_description
from roboctl.runtime import _udp_packets as pk
from roboctl.runtime.robot_server import RobotServer
from roboctl.runtime.udp_link import UdpRobotLink

from .robot_server_fixture import Lockstep, SimulatedClock, robot_server_fixture  # noqa: F401

PANDA = load_robot("panda")
GRAVITY = PANDA.gravity(PANDA.home)
N = PANDA.dof
KEY = Lockstep.KEY
SEALER = pk.Sealer(KEY)
FUZZ = settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


class Session:
    """A server with a live session from ``peer`` (a real socket that absorbs its states)."""

    def __init__(self) -> None:
        self.clock = SimulatedClock()
        self.server = RobotServer(
            robot_description("panda"), key=KEY, friction=False, clock=self.clock,
            session_timeout=1e9, silence_timeout=1e9,
        )  # fmt: skip
        self.peer_socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.peer_socket.bind((pk.LOOPBACK, 0))
        self.peer_socket.setblocking(False)
        self.peer = self.peer_socket.getsockname()
        self.seq = 0
        self.session = self.start(self.peer, self.peer_socket)
        assert self.server.peer == self.peer

    def challenge(self, sender, sock) -> int:
        drain(sock)  # answers to earlier packets of this sender
        self.server.handle(SEALER.seal(pk.Kind.HELLO, 0, 7, 0, 0.0), sender)
        info = SEALER.open(self.receive(sock), {pk.Kind.INFO: pk.INFO_SIZE})
        assert isinstance(info, pk.Header)
        return info.session

    def start(self, sender, sock) -> int:
        session = self.challenge(sender, sock)
        self.server.handle(reset_packet(session, PANDA.home, np.zeros(N)), sender)
        self.receive(sock)  # the RESET's answer
        return session

    @staticmethod
    def receive(sock) -> bytes:
        sock.settimeout(1.0)
        data = sock.recv(pk.MAX_PACKET)
        sock.setblocking(False)
        return data

    def command(self, tau) -> bytes:
        self.seq += 1
        body = pk.COMMAND_EXTRA.pack(0) + np.asarray(tau, "<f8").tobytes()
        return SEALER.seal(pk.Kind.COMMAND, N, self.session, self.seq, 0.0, body)

    def rejected(self) -> int:
        return self.server.statistics.rejected.total

    def send(self, data, sender=None) -> None:
        """One datagram, with a full rate-limit bucket (a second later)."""
        self.clock.t += 1.0
        self.server.handle(data, self.peer if sender is None else sender)

    def close(self) -> None:
        self.server.close()
        self.peer_socket.close()


def drain(sock) -> None:
    sock.setblocking(False)
    while True:
        try:
            sock.recv(pk.MAX_PACKET)
        except BlockingIOError:
            return


def reset_packet(session: int, q, v, seq: int = 0) -> bytes:
    body = pk.RESET_EXTRA.pack(0.0, 0) + np.concatenate((q, v)).astype("<f8").tobytes()
    return SEALER.seal(pk.Kind.RESET, N, session, seq, 0.0, body)


@pytest.fixture(scope="module")
def session():
    live = Session()
    yield live
    live.close()


def assert_rejected_untouched(session: Session, data: bytes, reason: pk.Reject | None = None):
    """``data`` from the peer is dropped, counted once (under ``reason``), and the session
    is as it was."""
    before = session.server.statistics
    session.send(data)
    after = session.server.statistics
    assert after.rejected.total == before.rejected.total + 1
    if reason is not None:
        assert after.rejected[reason] == before.rejected[reason] + 1
    assert session.server.peer == session.peer
    assert after.commands_received == before.commands_received


def valid_client_packets(session: Session) -> list[bytes]:
    return [
        SEALER.seal(pk.Kind.HELLO, 0, 1, 0, 0.0),
        reset_packet(session.session, PANDA.home, np.zeros(N), 10**6),
        session.command(np.zeros(N)),
        SEALER.seal(pk.Kind.BYE, N, session.session, 10**6, 0.0),
        SEALER.seal(pk.Kind.SHUTDOWN, N, session.session, 10**6, 0.0),
    ]


# ----------------------------------------------------------------------------- server


@FUZZ
@given(data=st.binary(max_size=2 * pk.MAX_PACKET))
def test_random_bytes_are_dropped_and_counted(session, data):
    assert_rejected_untouched(session, data)


@FUZZ
@given(which=st.integers(0, 4), cut=st.integers(0, 400), tail=st.binary(min_size=1, max_size=64))
def test_truncated_or_extended_packets_are_dropped_by_length(session, which, cut, tail):
    packet = valid_client_packets(session)[which]
    truncated = packet[: min(cut, len(packet) - 1)]
    assert_rejected_untouched(session, truncated, pk.Reject.SIZE)
    assert_rejected_untouched(session, packet + tail, pk.Reject.SIZE)


@FUZZ
@given(kind=st.integers(0, 255), length=st.sampled_from(sorted(set(pk.client_sizes(N).values()))))
def test_kinds_the_server_does_not_take_are_dropped(session, kind, length):
    if kind in pk.client_sizes(N):
        return  # the kinds it takes are fuzzed elsewhere
    body = bytes(length - pk.HEADER.size - pk.MAC_SIZE)
    packet = SEALER.seal(pk.Kind.HELLO, N, session.session, 10**6, 0.0, body)
    packet = packet[:4] + bytes([kind]) + packet[5:]
    packet = packet[: -pk.MAC_SIZE] + SEALER.mac(packet[: -pk.MAC_SIZE])  # authentic
    assert_rejected_untouched(session, packet, pk.Reject.KIND)


@FUZZ
@given(which=st.integers(0, 4), position=st.integers(0, 10**4), flip=st.integers(1, 255))
def test_a_flipped_byte_is_never_accepted(session, which, position, flip):
    packet = bytearray(valid_client_packets(session)[which])
    position %= len(packet)
    packet[position] ^= flip
    reason = None if position < pk.HEADER.size else pk.Reject.MAC
    assert_rejected_untouched(session, bytes(packet), reason)


@FUZZ
@given(key=st.binary(min_size=pk.MIN_KEY_SIZE, max_size=64), which=st.integers(0, 4))
def test_packets_sealed_with_another_key_fail_the_mac(session, key, which):
    if key == KEY:
        return
    packet = valid_client_packets(session)[which]
    resealed = packet[: -pk.MAC_SIZE] + pk.Sealer(key).mac(packet[: -pk.MAC_SIZE])
    assert_rejected_untouched(session, resealed, pk.Reject.MAC)


@FUZZ
@given(other=st.integers(0, 2**32 - 1), kind=st.sampled_from([pk.Kind.COMMAND, pk.Kind.BYE]))
def test_authentic_packets_of_another_session_are_dropped(session, other, kind):
    if other == session.session:
        return
    body = pk.COMMAND_EXTRA.pack(0) + bytes(8 * N) if kind == pk.Kind.COMMAND else b""
    packet = SEALER.seal(kind, N, other, 10**9, 0.0, body)
    assert_rejected_untouched(session, packet, pk.Reject.SESSION)


@pytest.fixture(scope="module")
def others():
    """Sockets of other senders (the server may answer them; nobody else gets its packets)."""
    sockets = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(3)]
    for sock in sockets:
        sock.bind((pk.LOOPBACK, 0))
        sock.setblocking(False)
    yield sockets
    for sock in sockets:
        sock.close()


@FUZZ
@given(index=st.integers(0, 2), which=st.integers(1, 3))
def test_authentic_packets_from_another_sender_are_dropped(session, others, index, which):
    sender = others[index].getsockname()
    before = session.server.statistics.rejected
    session.send(valid_client_packets(session)[which], sender)
    after = session.server.statistics.rejected
    # A RESET from another sender is refused as a second client's; the others as a peer's
    # impostor's; either way the session's peer stays.
    assert after.peer == before.peer + 1
    assert after.total == before.total + 1
    assert session.server.peer == session.peer


def test_replays_are_dropped(session):
    command = session.command(np.zeros(N))
    session.send(command)
    received = session.server.statistics.commands_received
    late = session.server.statistics.commands_late
    session.send(command)  # the same COMMAND again: counted, never applied
    assert session.server.statistics.commands_late == late + 1
    assert session.server.statistics.commands_received == received + 1
    # An old RESET (its challenge was used) cannot start a session again.
    assert_rejected_untouched(
        session, reset_packet(session.session - 1, PANDA.home, np.zeros(N)), pk.Reject.SESSION
    )
    # A BYE with an old sequence number does not end the session.
    assert_rejected_untouched(
        session, SEALER.seal(pk.Kind.BYE, N, session.session, 1, 0.0), pk.Reject.REPLAY
    )


finite = st.floats(allow_nan=True, allow_infinity=True, width=64)


@FUZZ
@given(q=st.lists(finite, min_size=N, max_size=N), v=st.lists(finite, min_size=N, max_size=N))
def test_resets_with_any_values_never_raise_and_start_only_within_limits(idle, others, q, v):
    q, v = np.array(q), np.array(v)
    live = idle
    assert live.server.peer is None
    live.clock.t += 1.0  # the sender's rate-limit bucket refills
    sock = others[0]
    sender = sock.getsockname()
    challenge = live.challenge(sender, sock)
    before = live.server.statistics.rejected.limits
    live.server.handle(reset_packet(challenge, q, v), sender)
    within = (
        np.isfinite(q).all()
        and np.isfinite(v).all()
        and (q >= PANDA.limits.position_min).all()
        and (q <= PANDA.limits.position_max).all()
        and (np.abs(v) <= PANDA.limits.velocity_max).all()
    )
    assert (live.server.peer == sender) == within
    if within:
        np.testing.assert_array_equal(live.server.reading.q, q)
        live.server.handle(SEALER.seal(pk.Kind.BYE, N, challenge, 1, 0.0), sender)
        sock.recv(pk.MAX_PACKET)  # STATS
    else:
        assert live.server.statistics.rejected.limits == before + 1


@pytest.fixture(scope="module")
def idle():
    """A server between sessions."""
    live = Session()
    live.server.handle(SEALER.seal(pk.Kind.BYE, N, live.session, 1, 0.0), live.peer)
    yield live
    live.close()


def test_a_flood_from_one_sender_is_dropped_unread_and_the_session_goes_on(session):
    """10,000 junk datagrams within one tick: the first 20 (the bucket's burst) are checked
    and fail; the rest are dropped unread; the peer's command in the middle is applied."""
    junk = pk.MAGIC_BYTES + bytes(60)
    flooder = (pk.LOOPBACK, 9)
    session.server.tick()  # a tick without the command (the flag of a fresh one clears)
    before = session.server.statistics
    session.clock.t += 1.0
    for i in range(10_000):
        session.server.handle(junk, flooder)
        if i == 5_000:
            session.server.handle(session.command(GRAVITY), session.peer)
    session.server.tick()
    after = session.server.statistics
    assert after.rejected.rate - before.rejected.rate == 10_000 - 20
    assert after.rejected.total - before.rejected.total == 10_000
    assert after.commands_received == before.commands_received + 1
    np.testing.assert_array_equal(session.server.reading.tau_applied, GRAVITY)


def test_a_flood_from_many_senders_does_not_starve_the_peer(session):
    """Junk from 500 addresses (more than the rate limiter tracks): each is counted, and the
    peer, with a bucket of its own, still gets its command through."""
    session.server.tick()
    before = session.server.statistics
    session.clock.t += 1.0
    junk = pk.MAGIC_BYTES + bytes(60)
    for port in range(20_000, 20_500):
        for _ in range(30):
            session.server.handle(junk, (pk.LOOPBACK, port))
    session.server.handle(session.command(-GRAVITY), session.peer)
    session.server.tick()
    after = session.server.statistics
    assert after.rejected.total - before.rejected.total == 500 * 30
    assert after.commands_received == before.commands_received + 1
    np.testing.assert_array_equal(session.server.reading.tau_applied, -GRAVITY)


# ----------------------------------------------------------------------------- client


@pytest.fixture(scope="module")
def lockstep():
    pair = Lockstep()
    pair.reset(PANDA.home)
    yield pair
    pair.close()


@FUZZ
@given(data=st.binary(max_size=pk.MAX_PACKET), position=st.integers(0, 10**4))
def test_the_client_drops_anything_but_authentic_states(lockstep, data, position):
    link = lockstep.link
    reading = link._reading
    state = lockstep.server
    assert not link._take_state(memoryview(data))
    # A real state of the session, corrupted at one byte, or cut short.
    state_packet = SEALER.seal(
        pk.Kind.STATE, N, link._session, 10**9, 0.0,
        pk.STATE_EXTRA.pack(0.0, 0) + bytes(8 * (3 * N + 6)),
    )  # fmt: skip
    corrupted = bytearray(state_packet)
    corrupted[position % len(corrupted)] ^= 0x5A
    assert not link._take_state(memoryview(bytes(corrupted)))
    assert not link._take_state(memoryview(state_packet[: position % len(state_packet)]))
    assert link._reading is reading
    assert state.peer is not None


# ------------------------------------------------------------------ real-socket smoke


def test_junk_at_a_real_server_during_a_session(robot_server):
    rng = np.random.default_rng(0)
    junk = [rng.bytes(int(n)) for n in rng.integers(0, 300, 200)]
    junk += [pk.MAGIC_BYTES + bytes([kind]) + rng.bytes(60) for kind in range(10)]
    # The packets that killed the unauthenticated server: a header-only RESET and COMMAND,
    # a RESET cut to 36 and 64 bytes, a RESET with a 60 kB trailer.
    header = pk.HEADER.pack(pk.MAGIC, pk.Kind.RESET, 0, N, 1, 0, 0.0)
    reset = reset_packet(1, PANDA.home, np.zeros(N))
    junk += [header, header[:4] + bytes([pk.Kind.COMMAND]) + header[5:], reset[:36], reset[:64]]
    junk.append(reset + bytes(60_000))
    with UdpRobotLink(robot_server.address, key=robot_server.key, max_missed_states=10**4) as link:
        link.reset(PANDA.home)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:
            for i, datagram in enumerate(junk):
                attacker.sendto(datagram, robot_server.address)
                if i % 20 == 0:
                    link.step(GRAVITY)
        reading = link.step(GRAVITY)
        stats = link.close()
    assert robot_server.running
    assert stats is not None
    # Every datagram counted once (checked and failed, or over the attacker's rate).
    assert stats.rejected.total == len(junk)
    assert stats.rejected.rate + stats.rejected.size + stats.rejected.magic > 0
    assert np.abs(reading.q - PANDA.home).max() < 0.05
