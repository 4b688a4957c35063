"""A simulated robot behind a UDP link: a MujocoPlant stepping at 1 kHz in wall-clock time.

Run as its own process (``python -m roboctl.runtime.robot_server --robot panda --port 0
--key-file KEY``, the key file made once with ``--new-key-file KEY``); it writes one line
``READY <port>`` to stdout once it listens on 127.0.0.1, then serves one client at a time
(see ``roboctl.runtime._udp_packets`` for the packets). Each
tick it takes the newest command that arrived, holds the last one if none did (counted), steps
the plant, sends one STATE packet and waits for the next tick, reading packets as they come.

Every packet is authenticated with the link's key (given by the process that started the
server through an inherited pipe, or read from a 0600 key file). The first authenticated
RESET, carrying a challenge the server issued, binds the session to its sender: RESET, COMMAND
and BYE from anyone else are refused until the session ends. Each packet is checked for its
kind's exact length before anything is parsed; a bad one is counted by reason and dropped, and
each sender is rate-limited (token bucket), so a flood costs the server little and never
starves the session.

Safe state: ``max_missed_commands`` consecutive ticks without a command switch the server
to gravity compensation plus joint damping (``τ = g(q) − D q̇``), flagged in every later
state, until the next RESET. A peer silent for ``session_timeout`` loses its session. The
process exits on SHUTDOWN, after ``silence_timeout`` seconds without an authentic packet, or
after ``lifetime`` seconds in all.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import secrets
import select
import socket
import sys
import time
from collections.abc import Callable, Sequence

import numpy as np

from roboctl.capability import Capability
from roboctl.errors import RoboctlError, SimulationDiverged
from roboctl.models import robot_description
from roboctl.models.description import RobotDescription
from roboctl.plants.mujoco_plant import MujocoPlant
from roboctl.runtime import _udp_packets as pk
from roboctl.runtime.link_statistics import PacketRejections, ServerStatistics
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.types import FloatArray, SensorReading

logger = logging.getLogger(__name__)

#: The last part of each tick is spent spinning on the clock: sleep() overshoots by ~0.1 ms.
_SPIN_MARGIN_S = 2e-4
#: Packets read at the tick itself at most (the rest were read while waiting for it).
_MAX_PACKETS_PER_TICK = 256
#: Senders with a rate-limit bucket of their own; beyond, unknown senders share one.
_MAX_SENDERS = 64
#: Outstanding HELLO challenges kept (one per sender, the oldest forgotten first).
_MAX_CHALLENGES = 16
#: Token buckets [packets/s, burst]: the peer sends one command per tick (four per tick
#: leaves room for a burst after a stall); anyone else needs a few packets to say HELLO.
_OTHER_RATE_HZ, _OTHER_BURST = 200.0, 20.0
_PEER_TICKS_RATE, _PEER_BURST = 4.0, 64.0
_UDP_RECEIVE_BUFFER = 1 << 20


class RobotServer:
    """Serves a MujocoPlant over UDP at ``timestep`` in wall-clock time.

    :meth:`handle` (one datagram) and :meth:`tick` (one plant tick) are the whole protocol;
    :meth:`serve` only paces them, so tests can drive both (and :meth:`handle_queued`) on an
    injected ``clock``.

    Args:
        description: The robot.
        key: The link's secret key (at least 16 bytes).
        port: UDP port on 127.0.0.1; 0 picks a free one (see :attr:`address`).
        timestep: Plant step and tick period [s].
        silence_timeout: Seconds without any authentic packet after which :meth:`serve` ends.
        max_missed_commands: Consecutive ticks without a command that trip the safe state.
        session_timeout: Seconds of silence from the session's peer that end its session
            (so another client can start one).
        lifetime: Hard bound on the process's run time [s].
        friction: Simulate the description's joint friction.
        clock: Monotonic clock [s] (``time.perf_counter``, shared with the client process).

    Raises:
        ValueError: For out-of-range settings; LinkSetupError for a short key.
    """

    # Per-session state, (re)set by _new_session.
    _seq: int
    _command_seq: int
    _peer_seq: int
    _command: FloatArray
    _fresh: bool
    _just_reset: bool
    _safe: bool
    _streak: int
    _longest_streak: int
    _ticks: int
    _commands: int
    _missed: int
    _late: int
    _invalid: int
    _dropped: int
    _overruns: int
    _rejected: list[int]
    _loss: float
    _rng: np.random.Generator
    _reading: SensorReading

    def __init__(
        self,
        description: RobotDescription,
        *,
        key: bytes,
        port: int = 0,
        timestep: float = 1e-3,
        silence_timeout: float = 2.0,
        max_missed_commands: int = 20,
        session_timeout: float = 1.0,
        lifetime: float = 600.0,
        friction: bool = True,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        for name, value in (
            ("timestep", timestep),
            ("silence_timeout", silence_timeout),
            ("session_timeout", session_timeout),
            ("lifetime", lifetime),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value}")
        if max_missed_commands < 1:
            raise ValueError(f"max_missed_commands must be >= 1, got {max_missed_commands}")
        self._sealer = pk.Sealer(key)
        self.plant = MujocoPlant(
            description,
            timestep=timestep,
            friction=description.friction if friction else None,
        )
        self.model = description.build_model()
        self._damping = SafetyLimits.from_model(self.model, control_period=timestep).hold_damping
        limits = self.model.limits
        self._q_min, self._q_max = limits.position_min, limits.position_max
        self._v_max = limits.velocity_max
        self.timestep = float(timestep)
        self.silence_timeout = float(silence_timeout)
        self.max_missed_commands = int(max_missed_commands)
        self.session_timeout = float(session_timeout)
        self.lifetime = float(lifetime)
        self._clock = clock
        self._dof = self.plant.dof
        self._sizes = pk.client_sizes(self._dof)
        self._has_wrench = bool(self.plant.provides & Capability.FT_SENSOR)
        self._no_wrench = np.full(6, np.nan)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        with contextlib.suppress(OSError):  # room for the peer's commands behind junk
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, _UDP_RECEIVE_BUFFER)
        self._sock.bind((pk.LOOPBACK, int(port)))
        self._sock.setblocking(False)
        self._buffer = bytearray(pk.MAX_PACKET)
        self._peer: tuple[str, int] | None = None
        self._session: int | None = None
        self._challenges: dict[tuple[str, int], int] = {}
        # sender → [tokens, last refill time]; senders beyond _MAX_SENDERS share _crowd.
        self._buckets: dict[tuple[str, int], list[float]] = {}
        self._crowd = [_OTHER_BURST, clock()]
        self._pruned = clock()
        self._shutdown = False
        self._last_heard = self._peer_heard = clock()
        self._new_session()

    @property
    def address(self) -> tuple[str, int]:
        """``(host, port)`` the server listens on."""
        host, port = self._sock.getsockname()
        return str(host), int(port)

    @property
    def peer(self) -> tuple[str, int] | None:
        """The address the current session is bound to (``None`` between sessions)."""
        return self._peer

    @property
    def safe_state(self) -> bool:
        """Whether the session's plant is in the safe state (gravity compensation + damping)."""
        return self._safe

    @property
    def reading(self) -> SensorReading:
        """The plant's latest reading."""
        return self._reading

    @property
    def statistics(self) -> ServerStatistics:
        """The counters of the current (or last) session."""
        return ServerStatistics(
            ticks=self._ticks,
            commands_received=self._commands,
            commands_missed=self._missed,
            commands_late=self._late,
            commands_invalid=self._invalid,
            states_dropped=self._dropped,
            overruns=self._overruns,
            longest_miss_streak=self._longest_streak,
            safe_state=int(self._safe),
            rejected=PacketRejections(*self._rejected),
        )

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()

    # ---------------------------------------------------------------------------- serving

    def serve(self) -> None:
        """Serve until SHUTDOWN, ``silence_timeout`` without packets, or ``lifetime``."""
        clock = self._clock
        started = clock()
        period = self.timestep
        deadline = clock() + period
        while not self._shutdown:
            now = clock()
            if now - self._last_heard > self.silence_timeout:
                logger.info("no packet for %.1f s: exiting", self.silence_timeout)
                break
            if now - started > self.lifetime:
                logger.info("lifetime of %.0f s reached: exiting", self.lifetime)
                break
            if self._session is None:
                self._receive_until(now + 0.05, stop_at_session=True)
                deadline = clock() + period
                continue
            # Pace: read packets as they come until just before the tick, spin the rest; a
            # tick that starts more than a period late is an overrun, and the schedule
            # restarts from now (no burst).
            self._receive_until(deadline - _SPIN_MARGIN_S)
            while clock() < deadline:
                pass
            deadline += period
            if clock() > deadline:
                self._overruns += 1
                deadline = clock() + period
            self.handle_queued(_MAX_PACKETS_PER_TICK)
            if self._session is not None and not self._shutdown:
                self.tick()

    def _receive_until(self, until: float, *, stop_at_session: bool = False) -> None:
        """Handle datagrams as they arrive until ``until`` (clock time [s])."""
        sock, clock = self._sock, self._clock
        while (remaining := until - clock()) > 0 and not self._shutdown:
            if stop_at_session and self._session is not None:
                return
            try:
                nbytes, sender = sock.recvfrom_into(self._buffer)
            except BlockingIOError:
                select.select((sock,), (), (), remaining)
                continue
            except OSError:  # an ICMP error queued on the socket: nothing to read
                continue
            self.handle(memoryview(self._buffer)[:nbytes], sender)

    def handle_queued(self, limit: int = _MAX_PACKETS_PER_TICK) -> None:
        """:meth:`handle` the datagrams already queued on the socket, ``limit`` at most."""
        for _ in range(limit):
            try:
                nbytes, sender = self._sock.recvfrom_into(self._buffer)
            except BlockingIOError:
                return
            except OSError:
                continue
            self.handle(memoryview(self._buffer)[:nbytes], sender)

    def tick(self) -> None:
        """One tick of the session: apply the newest command (or hold the last one, or the
        safe state), step the plant, send the state. Ends a session whose peer fell silent."""
        if self._session is None:
            return
        if self._clock() - self._peer_heard > self.session_timeout:
            logger.warning(
                "session %d: no packet from its peer for %.1f s; session ended",
                self._session,
                self.session_timeout,
            )
            self._end_session()
            return
        if self._just_reset:  # the RESET already sent this tick's state
            self._just_reset = False
            return
        if self._fresh:
            self._fresh = False
            self._streak = 0
            held = False
        else:
            self._missed += 1
            self._streak += 1
            self._longest_streak = max(self._longest_streak, self._streak)
            held = True
            if self._streak >= self.max_missed_commands and not self._safe:
                self._safe = True
                logger.warning(
                    "no command for %d ticks: safe state (gravity compensation + damping)",
                    self._streak,
                )
        reading = self._reading
        if self._safe:
            tau = self.model.gravity(reading.q) - self._damping * reading.v
        else:
            tau = self._command
        try:
            self._reading = self.plant.step(tau)
        except SimulationDiverged as e:
            logger.error("%s; ending the session", e)
            self._safe = True
            self._send_state(held)
            self._end_session()
            return
        self._ticks += 1
        self._send_state(held)

    # ---------------------------------------------------------------------------- packets

    def handle(self, data: bytes | bytearray | memoryview, sender: tuple[str, int]) -> None:
        """Handle one datagram from ``sender``. Never raises: a packet that is over its
        sender's rate, malformed, unauthentic, stale or not from the session's peer is
        counted (:attr:`statistics` ``.rejected``) and dropped."""
        now = self._clock()
        if not self._admit(sender, now):
            self._rejected[pk.Reject.RATE] += 1
            return
        opened = self._sealer.open(data, self._sizes)
        if isinstance(opened, pk.Reject):
            self._rejected[opened] += 1
            return
        head = opened
        if head.kind != pk.Kind.HELLO and head.dof != self._dof:
            self._rejected[pk.Reject.SIZE] += 1  # authentic, but for another robot
            return
        self._last_heard = now
        if head.kind == pk.Kind.HELLO:
            self._challenge(sender, head.session)
        elif head.kind == pk.Kind.RESET:
            self._reset(data, head, sender, now)
        elif sender != self._peer:
            self._rejected[pk.Reject.PEER] += 1
        elif head.session != self._session:
            self._rejected[pk.Reject.SESSION] += 1
        elif head.seq <= self._peer_seq:
            if head.kind == pk.Kind.COMMAND:
                self._commands += 1
                self._late += 1  # reordered in transit, or a replay: never applied
            else:
                self._rejected[pk.Reject.REPLAY] += 1
        else:
            self._peer_seq = head.seq
            self._peer_heard = now
            if head.kind == pk.Kind.COMMAND:
                self._command_packet(data, head)
            elif head.kind == pk.Kind.BYE:
                self._send(self._stats_packet(), sender)
                self._end_session()
            else:  # SHUTDOWN
                self._send(self._stats_packet(), sender)
                self._shutdown = True

    def _admit(self, sender: tuple[str, int], now: float) -> bool:
        """Token bucket of ``sender``: whether it may send one more packet now."""
        bucket = self._buckets.get(sender)
        if bucket is None:
            if len(self._buckets) >= _MAX_SENDERS and now - self._pruned > 0.1:
                self._forget_idle_senders(now)  # at most every 0.1 s: a scan of the table
            if len(self._buckets) >= _MAX_SENDERS:
                bucket = self._crowd
            else:
                bucket = self._buckets[sender] = [_OTHER_BURST, now]
        if sender == self._peer:
            rate, burst = _PEER_TICKS_RATE / self.timestep, _PEER_BURST
        else:
            rate, burst = _OTHER_RATE_HZ, _OTHER_BURST
        tokens = min(burst, bucket[0] + (now - bucket[1]) * rate)
        bucket[1] = now
        if tokens < 1.0:
            bucket[0] = tokens
            return False
        bucket[0] = tokens - 1.0
        return True

    def _forget_idle_senders(self, now: float) -> None:
        self._pruned = now
        idle = [s for s, (_, last) in self._buckets.items() if now - last > 1.0 and s != self._peer]
        for sender in idle:
            del self._buckets[sender]

    def _challenge(self, sender: tuple[str, int], client_nonce: int) -> None:
        """Answer HELLO with INFO carrying a fresh challenge for ``sender``'s next RESET."""
        self._challenges.pop(sender, None)
        while len(self._challenges) >= _MAX_CHALLENGES:
            del self._challenges[next(iter(self._challenges))]
        challenge = int.from_bytes(secrets.token_bytes(4), "little") or 1
        self._challenges[sender] = challenge
        flags = pk.FLAG_HAS_WRENCH if self._has_wrench else 0
        body = pk.INFO_EXTRA.pack(self.timestep)
        info = self._sealer.seal(
            pk.Kind.INFO, self._dof, challenge, client_nonce, self._clock(), body, flags
        )
        self._send(info, sender)

    def _refuse(self, reason: pk.Reject, head: pk.Header, sender: tuple[str, int]) -> None:
        self._rejected[reason] += 1
        body = pk.REFUSED_EXTRA.pack(reason)
        packet = self._sealer.seal(
            pk.Kind.REFUSED, self._dof, head.session, head.seq, self._clock(), body
        )
        self._send(packet, sender)

    def _reset(
        self,
        data: bytes | bytearray | memoryview,
        head: pk.Header,
        sender: tuple[str, int],
        now: float,
    ) -> None:
        if self._peer is not None and sender != self._peer:
            self._refuse(pk.Reject.PEER, head, sender)  # one client at a time
            return
        if sender == self._peer and head.session == self._session:
            return  # a retry of the RESET that started this session: its states answer it
        if self._challenges.get(sender) != head.session:
            self._rejected[pk.Reject.SESSION] += 1  # a replayed or unsolicited RESET
            return
        del self._challenges[sender]  # each challenge starts one session at most
        n = self._dof
        offset = pk.HEADER.size
        loss, seed = pk.RESET_EXTRA.unpack_from(data, offset)
        offset += pk.RESET_EXTRA.size
        q = pk.vector(data, offset, n)
        v = pk.vector(data, offset + 8 * n, n)
        if not (
            math.isfinite(loss)
            and np.isfinite(q).all()
            and np.isfinite(v).all()
            and (q >= self._q_min).all()
            and (q <= self._q_max).all()
            and (np.abs(v) <= self._v_max).all()
        ):
            logger.warning("RESET outside the joint limits refused: q=%s v=%s", q, v)
            self._refuse(pk.Reject.LIMITS, head, sender)
            return
        self._new_session()
        self._reading = self.plant.reset(q, v)
        self._command = self.model.gravity(q)  # hold the arm until the first command
        self._session, self._peer = head.session, sender
        # The peer's own bucket, even if it said HELLO from the crowd's (a full table).
        self._buckets[sender] = [_PEER_BURST, now]
        self._peer_seq = head.seq
        self._peer_heard = now
        self._loss = min(max(float(loss), 0.0), 1.0)
        self._rng = np.random.default_rng(seed)
        logger.info("session %d from %s:%d", head.session, *sender)
        self._send_state(held=True)
        self._just_reset = True

    def _command_packet(self, data: bytes | bytearray | memoryview, head: pk.Header) -> None:
        tau = pk.vector(data, pk.HEADER.size + pk.COMMAND_EXTRA.size, self._dof)
        self._commands += 1
        if not np.isfinite(tau).all():
            self._invalid += 1
        else:
            self._command_seq, self._command, self._fresh = head.seq, tau, True

    def _send_state(self, held: bool) -> None:
        if self._peer is None:
            return
        if self._loss > 0.0 and self._rng.random() < self._loss:
            self._dropped += 1
            self._seq += 1
            return
        reading = self._reading
        flags = (pk.FLAG_SAFE_STATE if self._safe else 0) | (pk.FLAG_HELD if held else 0)
        wrench = reading.wrench
        if wrench is None:
            wrench = self._no_wrench
        else:
            flags |= pk.FLAG_HAS_WRENCH
        body = np.concatenate((reading.q, reading.v, reading.tau_applied, wrench))
        extra = pk.STATE_EXTRA.pack(reading.t, self._command_seq & 0xFFFFFFFF)
        packet = self._sealer.seal(
            pk.Kind.STATE, self._dof, self._session or 0, self._seq, self._clock(),
            extra + body.astype("<f8").tobytes(), flags,
        )  # fmt: skip
        self._send(packet, self._peer)
        self._seq += 1

    def _send(self, data: bytes, to: tuple[str, int]) -> None:
        try:
            self._sock.sendto(data, to)
        except OSError as e:  # a vanished client: keep ticking, the timeouts end it
            logger.debug("send failed: %s", e)

    def _stats_packet(self) -> bytes:
        body = pk.STATS_EXTRA.pack(*self.statistics.counters())
        return self._sealer.seal(
            pk.Kind.STATS, self._dof, self._session or 0, self._peer_seq, self._clock(), body
        )

    def _new_session(self) -> None:
        self._seq = 0
        self._command_seq = 0
        self._peer_seq = 0
        self._command = np.zeros(self._dof)
        self._fresh = False
        self._just_reset = False
        self._safe = False
        self._streak = self._longest_streak = 0
        self._ticks = self._commands = self._missed = self._late = self._invalid = 0
        self._dropped = self._overruns = 0
        self._rejected = [0] * len(pk.Reject)
        self._loss = 0.0
        self._rng = np.random.default_rng(0)
        self._reading = self.plant.reset(self.model.home)

    def _end_session(self) -> None:
        self._session = None
        self._peer = None


def _read_key(args: argparse.Namespace) -> bytes:
    if args.key_fd is not None:
        return pk.key_from_fd(args.key_fd)
    if args.key_file is not None:
        return pk.read_key_file(args.key_file)
    raise pk.LinkSetupError(
        "the robot server needs the link's key: pass --key-file PATH (make one with "
        "--new-key-file PATH), or start it with RobotServerProcess"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse arguments, listen, write ``READY <port>`` to stdout, serve.

    Bad settings (a non-loopback host, a missing or unsafe key file, an unknown robot) end
    the process with one ``robot_server: error: …`` line on stderr and exit status 2.
    """
    parser = argparse.ArgumentParser(
        prog="robot_server", description=(__doc__ or "").splitlines()[0]
    )
    parser.add_argument("--robot", default="panda", help="built-in robot name")
    parser.add_argument("--host", default=pk.LOOPBACK, help="must be 127.0.0.1")
    parser.add_argument("--port", type=int, default=0, help="UDP port; 0 picks a free one")
    keys = parser.add_mutually_exclusive_group()
    keys.add_argument("--key-file", metavar="PATH", help="the link's key (hex, mode 0600)")
    keys.add_argument("--key-fd", type=int, metavar="FD", help="read the key from this pipe")
    keys.add_argument(
        "--new-key-file", metavar="PATH", help="write a new key file (mode 0600) and exit"
    )
    parser.add_argument("--timestep", type=float, default=1e-3, help="tick period [s]")
    parser.add_argument("--silence-timeout", type=float, default=2.0, help="[s]")
    parser.add_argument("--session-timeout", type=float, default=1.0, help="[s]")
    parser.add_argument("--max-missed-commands", type=int, default=20)
    parser.add_argument("--lifetime", type=float, default=600.0, help="[s]")
    parser.add_argument("--no-friction", action="store_true", help="frictionless joints")
    parser.add_argument("--log-level", default="WARNING")
    args = parser.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), stream=sys.stderr)
    try:
        if args.new_key_file is not None:
            pk.write_key_file(args.new_key_file)
            sys.stdout.write(f"{args.new_key_file}\n")
            return 0
        pk.loopback_only(args.host)
        server = RobotServer(
            robot_description(args.robot),
            key=_read_key(args),
            port=args.port,
            timestep=args.timestep,
            silence_timeout=args.silence_timeout,
            max_missed_commands=args.max_missed_commands,
            session_timeout=args.session_timeout,
            lifetime=args.lifetime,
            friction=not args.no_friction,
        )
    except (RoboctlError, ValueError, OSError) as e:
        parser.exit(2, f"robot_server: error: {e}\n")
    try:
        # The one line of output is the port, for the process that started us.
        sys.stdout.write(f"READY {server.address[1]}\n")
        sys.stdout.flush()
        server.serve()
    finally:
        server.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
