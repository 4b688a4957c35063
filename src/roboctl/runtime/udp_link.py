"""UdpRobotLink: the client side of a robot behind a UDP link on the loopback interface.

Every packet is sealed with the link's key (see ``roboctl.runtime._udp_packets``): the key of
a server this process started (:class:`~roboctl.runtime.robot_server_process.RobotServerProcess`)
is found by its address; for a separately started server, pass the same ``key_file`` it got.
"""

from __future__ import annotations

import logging
import math
import os
import secrets
import socket
import time
from collections.abc import Callable
from types import TracebackType

import numpy as np

from roboctl._validation import ArrayLike, as_vector
from roboctl.capability import Capability
from roboctl.errors import CommunicationFault, RoboctlError
from roboctl.runtime import _udp_packets as pk
from roboctl.runtime._udp_packets import LinkSetupError, read_key_file, write_key_file
from roboctl.runtime.link_statistics import LinkStatistics, ServerStatistics
from roboctl.runtime.robot_server_process import key_for
from roboctl.types import FloatArray, SensorReading

__all__ = ["LinkSetupError", "UdpRobotLink", "read_key_file", "write_key_file"]

logger = logging.getLogger(__name__)

#: Queued states read per tick at most (the newest is used).
_MAX_DRAIN = 64


class UdpRobotLink:
    """A remote robot (``roboctl.runtime.robot_server``) as a :class:`~roboctl.plants.plant.Plant`.

    The server keeps the clock, as Franka's FCI does: it sends one STATE per tick; ``step``
    sends one COMMAND answering the newest state and returns the next state. Faults:

    * a state that does not arrive within ``timeout``: the last one is extrapolated
      (``q += q̇ Δt``, time advanced by a period), counted in ``ticks_extrapolated``;
    * states queued behind a newer one, or older than one used: dropped, ``states_late``;
    * ``max_missed_states`` extrapolated ticks in a row, a refused connection for as long, or
      a state flagged with the server's safe state: :class:`CommunicationFault`, raised by
      this ``step`` and every later one until ``reset``;
    * a command sent more than a period after its state arrived: ``deadline_misses``.

    A command with NaN/inf is refused (NonFiniteValue) before anything is sent. Datagrams
    that are not authentic STATE packets of the session are dropped unparsed and counted
    (``packets_rejected``).

    Args:
        address: ``(host, port)`` of the server; the host must be 127.0.0.1.
        key: The link's secret key (at least 16 bytes).
        key_file: Read the key from this file (mode 0600, as the server's ``--key-file``).
            With neither, the key of the server this process started at ``address``.
        timeout: Longest wait for the next state [s]; about 1.5 periods.
        max_missed_states: Consecutive extrapolated ticks that raise CommunicationFault.
        connect_timeout: Longest wait for the server to answer HELLO, RESET or BYE [s].
        loss_probability: Fault injection: probability of dropping each outgoing command.
        server_loss_probability: Fault injection, asked of the server at each ``reset``:
            probability of dropping each state it sends.
        seed: Seed of both loss generators.
        clock: Wall clock [s] (``time.perf_counter``; shared with the server process).

    Raises:
        LinkSetupError: For a non-loopback host, or no usable key.
        ValueError: For out-of-range settings.
        CommunicationFault: If the server does not answer within ``connect_timeout``.
    """

    # Per-session counters, (re)set by _clear_counters.
    _seq: int
    _tx_seq: int
    _received: int
    _used: int
    _late: int
    _extrapolated: int
    _sent: int
    _dropped: int
    _deadline_misses: int
    _streak: int
    _longest_streak: int
    _rejected: int
    _received_at: float
    _sent_at: float
    _rng: np.random.Generator

    def __init__(
        self,
        address: tuple[str, int],
        timeout: float = 1.5e-3,
        *,
        key: bytes | None = None,
        key_file: str | os.PathLike[str] | None = None,
        max_missed_states: int = 20,
        connect_timeout: float = 2.0,
        loss_probability: float = 0.0,
        server_loss_probability: float = 0.0,
        seed: int = 0,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        host, port = address
        self.address = (pk.loopback_only(host), int(port))
        for name, value in (("timeout", timeout), ("connect_timeout", connect_timeout)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value}")
        for name, value in (
            ("loss_probability", loss_probability),
            ("server_loss_probability", server_loss_probability),
        ):
            if not 0.0 <= value < 1.0:
                raise ValueError(f"{name} must lie in [0, 1), got {value}")
        if max_missed_states < 1:
            raise ValueError(f"max_missed_states must be >= 1, got {max_missed_states}")
        self.timeout = float(timeout)
        self.max_missed_states = int(max_missed_states)
        self.connect_timeout = float(connect_timeout)
        self.loss_probability = float(loss_probability)
        self.server_loss_probability = float(server_loss_probability)
        self.seed = int(seed)
        self._clock = clock
        self._sealer = pk.Sealer(self._resolve_key(key, key_file))
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((pk.LOOPBACK, 0))
        # Connected: only the server's datagrams arrive, and a dead server shows up as
        # ConnectionRefusedError (ICMP port unreachable) instead of silence.
        self._sock.connect(self.address)
        self._buffer = bytearray(pk.MAX_PACKET)
        self._session = 0
        self._refused: pk.Reject | None = None
        self._dof, self.timestep, self._measures_wrench, challenge = self._hello()
        self._challenge: int | None = challenge
        self._sizes = pk.server_sizes(self._dof)
        self._reading: SensorReading | None = None
        self._fault: str | None = None
        self._clear_counters()

    # ------------------------------------------------------------------------- protocol

    @property
    def dof(self) -> int:
        """Number of joints of the remote robot."""
        return self._dof

    @property
    def provides(self) -> Capability:
        """``FT_SENSOR`` when the remote robot has a force/torque sensor, else ``NONE``."""
        return Capability.FT_SENSOR if self._measures_wrench else Capability.NONE

    @property
    def faulted(self) -> str | None:
        """The communication fault, once one happened (until the next ``reset``)."""
        return self._fault

    @property
    def last_receive_time(self) -> float:
        """Wall-clock time [s] the last used state arrived (or was extrapolated)."""
        return self._received_at

    @property
    def statistics(self) -> LinkStatistics:
        """The client's counters since the last ``reset``."""
        return LinkStatistics(
            states_received=self._received,
            states_used=self._used,
            states_late=self._late,
            states_lost=max(0, self._seq + 1 - self._received),
            ticks_extrapolated=self._extrapolated,
            commands_sent=self._sent,
            commands_dropped=self._dropped,
            deadline_misses=self._deadline_misses,
            longest_miss_streak=self._longest_streak,
            packets_rejected=self._rejected,
        )

    def reset(self, q: ArrayLike, v: ArrayLike | None = None) -> SensorReading:
        """Start a new session at ``q`` [rad], ``v`` [rad/s] and return its first state.

        Raises:
            LinkSetupError: If the server refused ``q`` or ``v`` as outside the joint limits.
            RoboctlError: If the server is serving another client.
            CommunicationFault: If the server does not answer within ``connect_timeout``.
        """
        n = self._dof
        q = as_vector("q", q, n)
        v = np.zeros(n) if v is None else as_vector("v", v, n)
        self._clear_counters()
        self._fault = None
        body = (
            pk.RESET_EXTRA.pack(self.server_loss_probability, self.seed & 0xFFFFFFFF)
            + np.concatenate((q, v)).astype("<f8").tobytes()
        )
        deadline = self._clock() + self.connect_timeout
        while self._clock() < deadline:
            # Each RESET carries a challenge the server issued (from the constructor's HELLO,
            # then a new one per try), so no recorded RESET can start a session again.
            challenge = self._challenge
            self._challenge = None
            if challenge is None:
                challenge = self._hello(min(deadline, self._clock() + 0.1))[3]
                if challenge is None:
                    continue
            self._session = challenge
            self._send(self._sealer.seal(pk.Kind.RESET, n, challenge, 0, self._clock(), body))
            got = self._receive(min(deadline, self._clock() + 0.1))
            if self._refused is not None:
                raise self._refusal(q, v)
            if got:
                assert self._reading is not None
                return self._reading
        raise CommunicationFault(
            f"robot server at {self.address[0]}:{self.address[1]} did not answer RESET "
            f"within {self.connect_timeout:g} s; is it running?"
        )

    def step(self, tau: ArrayLike, substeps: int = 1) -> SensorReading:
        """Send ``tau`` [N·m] and return the next state (or the extrapolated last one):
        :meth:`send_command`, then :meth:`await_state`.

        Raises:
            NonFiniteValue: If ``tau`` has NaN or infinities (nothing is sent).
            CommunicationFault: If the link is lost (see the class docstring).
        """
        if substeps != 1:
            raise ValueError(
                f"a remote robot steps on its own clock: substeps must be 1, got {substeps}"
            )
        self.send_command(tau)
        return self.await_state()

    def send_command(self, tau: ArrayLike) -> None:
        """The first half of :meth:`step`: send ``tau`` [N·m] (or drop it, when fault
        injection says so). Tests that drive a server in-process between the halves use it.

        Raises:
            NonFiniteValue: If ``tau`` has NaN or infinities (nothing is sent).
            CommunicationFault: If the link is already lost.
        """
        tau = as_vector("tau", tau, self._dof)
        if self._fault is not None:
            raise CommunicationFault(self._fault)
        if self._reading is None:
            raise RoboctlError("call reset() before step(): the link has no session yet")
        now = self._sent_at = self._clock()
        if now - self._received_at > self.timestep:
            self._deadline_misses += 1
        self._tx_seq += 1
        if self.loss_probability > 0.0 and self._rng.random() < self.loss_probability:
            self._dropped += 1
            return
        body = pk.COMMAND_EXTRA.pack(self._seq & 0xFFFFFFFF) + tau.astype("<f8").tobytes()
        seq = self._tx_seq
        self._send(self._sealer.seal(pk.Kind.COMMAND, self._dof, self._session, seq, now, body))

    def await_state(self) -> SensorReading:
        """The second half of :meth:`step`: wait up to ``timeout`` after the command for a
        newer state, else extrapolate the last one.

        Raises:
            CommunicationFault: If the link is lost (see the class docstring).
        """
        if self._reading is None:
            raise RoboctlError("call reset() before step(): the link has no session yet")
        if self._receive(self._sent_at + self.timeout):
            self._streak = 0
        else:
            self._extrapolate()
        if self._fault is not None:
            raise CommunicationFault(self._fault)
        return self._reading

    def close(self, *, shutdown_server: bool = False) -> ServerStatistics | None:
        """End the session (the server then waits for the next one, or exits with
        ``shutdown_server``) and close the socket; the server's counters, if it answered
        (``None`` too for a link that has no session: the server would refuse its BYE)."""
        if self._sock.fileno() < 0:
            return None
        if self._reading is None:
            self._sock.close()
            return None
        kind = pk.Kind.SHUTDOWN if shutdown_server else pk.Kind.BYE
        stats = None
        try:
            deadline = self._clock() + min(self.connect_timeout, 0.5)
            while stats is None and self._clock() < deadline:
                self._tx_seq += 1  # a retry is a new packet: the server drops repeats
                self._send(
                    self._sealer.seal(kind, self._dof, self._session, self._tx_seq, self._clock())
                )
                stats = self._await_stats(min(deadline, self._clock() + 0.05))
        finally:
            self._sock.close()
        return stats

    def __enter__(self) -> UdpRobotLink:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    # ----------------------------------------------------------------------- internals

    def _resolve_key(self, key: bytes | None, key_file: str | os.PathLike[str] | None) -> bytes:
        if key is not None and key_file is not None:
            raise LinkSetupError("pass the link's key or its key_file, not both")
        if key is not None:
            return key
        if key_file is not None:
            return read_key_file(key_file)
        known = key_for(self.address)
        if known is None:
            host, port = self.address
            raise LinkSetupError(
                f"no key for the robot server at {host}:{port}: pass key_file= (the file the "
                "server was started with, --key-file) or key="
            )
        return known

    def _clear_counters(self) -> None:
        self._seq = -1
        self._tx_seq = 0
        self._rejected = 0
        self._refused = None
        self._received = self._used = self._late = self._extrapolated = 0
        self._sent = self._dropped = self._deadline_misses = 0
        self._streak = self._longest_streak = 0
        self._received_at = self._sent_at = self._clock()
        self._rng = np.random.default_rng(self.seed)
        self._reading = None

    def _send(self, data: bytes) -> None:
        try:
            self._sock.send(data)
            if data[4] == pk.Kind.COMMAND:
                self._sent += 1
        except OSError:  # refused (server gone) or buffer full: a miss, seen on receive
            pass

    def _hello(self, deadline: float | None = None) -> tuple[int, float, bool, int | None]:
        """HELLO until INFO: the robot's ``dof``, ``timestep`` [s], whether it measures a
        wrench, and a fresh RESET challenge (``None`` if none came before ``deadline``; the
        constructor's call raises instead)."""
        first = deadline is None
        if deadline is None:
            deadline = self._clock() + self.connect_timeout
        while self._clock() < deadline:
            nonce = int.from_bytes(secrets.token_bytes(4), "little")
            self._send(self._sealer.seal(pk.Kind.HELLO, 0, nonce, 0, self._clock()))
            wait_until = min(deadline, self._clock() + 0.05)
            while (remaining := wait_until - self._clock()) > 0:
                self._sock.settimeout(remaining)
                try:
                    nbytes = self._sock.recv_into(self._buffer)
                except (TimeoutError, ConnectionRefusedError):
                    break
                data = memoryview(self._buffer)[:nbytes]
                head = self._sealer.open(data, {pk.Kind.INFO: pk.INFO_SIZE})
                if isinstance(head, pk.Reject) or head.seq != nonce:
                    continue  # a state of an old session, or the answer to an older HELLO
                (timestep,) = pk.INFO_EXTRA.unpack_from(data, pk.HEADER.size)
                wrench = bool(head.flags & pk.FLAG_HAS_WRENCH)
                return int(head.dof), float(timestep), wrench, head.session
        if not first:
            return 0, 0.0, False, None
        self._sock.close()
        raise CommunicationFault(
            f"no robot server answered at {self.address[0]}:{self.address[1]} within "
            f"{self.connect_timeout:g} s; is one running, and with this link's key? (start one "
            "with RobotServerProcess, or python -m roboctl.runtime.robot_server --key-file)"
        )

    def _receive(self, deadline: float) -> bool:
        """Wait until ``deadline`` for a newer state; then take the newest queued. True if a
        newer state was taken."""
        sock, clock = self._sock, self._clock
        got = False
        refused = False
        for _ in range(_MAX_DRAIN):
            remaining = 0.0 if got else deadline - clock()
            if remaining <= 0.0:
                sock.setblocking(False)
            else:
                sock.settimeout(remaining)
            try:
                nbytes = sock.recv_into(self._buffer)
            except (BlockingIOError, TimeoutError):
                break
            except ConnectionRefusedError:
                refused = True
                break
            if self._take_state(memoryview(self._buffer)[:nbytes]):
                if got:
                    self._late += 1  # the one taken before was superseded
                else:
                    self._used += 1
                got = True
            elif self._refused is not None:
                break
        if got:
            self._received_at = clock()
        elif refused:
            logger.debug("robot server refused the connection (not listening)")
        return got

    def _take_state(self, data: memoryview) -> bool:
        head = self._sealer.open(data, self._sizes)
        if isinstance(head, pk.Reject):
            self._rejected += 1
            return False
        if head.session != self._session:
            return False  # an old session's, or an INFO or STATS answering a retry
        if head.kind == pk.Kind.REFUSED:
            (reason,) = pk.REFUSED_EXTRA.unpack_from(data, pk.HEADER.size)
            try:
                self._refused = pk.Reject(reason)
            except ValueError:  # a newer server's reason
                self._refused = pk.Reject.KIND
            return False
        if head.kind != pk.Kind.STATE:
            return False
        self._received += 1
        if head.seq <= self._seq:
            self._late += 1
            return False
        n = self._dof
        offset = pk.HEADER.size
        t, _command_seq = pk.STATE_EXTRA.unpack_from(data, offset)
        offset += pk.STATE_EXTRA.size
        body = pk.vector(data, offset, 3 * n + 6)
        wrench = body[3 * n :] if head.flags & pk.FLAG_HAS_WRENCH else None
        self._reading = SensorReading(
            t=float(t), q=body[:n], v=body[n : 2 * n], tau_applied=body[2 * n : 3 * n],
            wrench=wrench,
        )  # fmt: skip
        self._seq = head.seq
        if head.flags & pk.FLAG_SAFE_STATE and self._fault is None:
            self._fault = (
                "robot server entered its safe state (gravity compensation + damping) after "
                "missing commands; reset() the link to start a new session"
            )
            logger.warning("communication fault: %s", self._fault)
        return True

    def _refusal(self, q: FloatArray, v: FloatArray) -> RoboctlError:
        host, port = self.address
        if self._refused is pk.Reject.LIMITS:
            return LinkSetupError(
                f"robot server at {host}:{port} refused RESET: q={np.round(q, 4).tolist()} rad "
                f"or v={np.round(v, 4).tolist()} rad/s lies outside the robot's joint limits; "
                "start inside them"
            )
        if self._refused is pk.Reject.PEER:
            return RoboctlError(
                f"robot server at {host}:{port} is serving another client; wait until its "
                "session ends (BYE, or a second of its silence) or start another server"
            )
        return RoboctlError(f"robot server at {host}:{port} refused RESET ({self._refused!r})")

    def _extrapolate(self) -> None:
        reading = self._reading
        assert reading is not None
        dt = self.timestep
        q: FloatArray = reading.q + reading.v * dt
        self._reading = SensorReading(
            t=reading.t + dt, q=q, v=reading.v, tau_applied=reading.tau_applied,
            wrench=reading.wrench,
        )  # fmt: skip
        self._extrapolated += 1
        self._streak += 1
        self._longest_streak = max(self._longest_streak, self._streak)
        self._received_at = self._clock()
        if self._streak >= self.max_missed_states:
            self._fault = (
                f"no state from the robot server at {self.address[0]}:{self.address[1]} for "
                f"{self._streak} ticks in a row; is it still running?"
            )
            logger.warning("communication fault: %s", self._fault)

    def _await_stats(self, deadline: float) -> ServerStatistics | None:
        for _ in range(_MAX_DRAIN):
            remaining = deadline - self._clock()
            if remaining <= 0:
                return None
            self._sock.settimeout(remaining)
            try:
                nbytes = self._sock.recv_into(self._buffer)
            except (TimeoutError, ConnectionRefusedError):
                return None
            data = memoryview(self._buffer)[:nbytes]
            head = self._sealer.open(data, {pk.Kind.STATS: pk.STATS_SIZE})
            if isinstance(head, pk.Reject) or head.session != self._session:
                continue
            return ServerStatistics.from_counters(pk.STATS_EXTRA.unpack_from(data, pk.HEADER.size))
        return None
