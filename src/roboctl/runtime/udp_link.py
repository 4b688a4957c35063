"""UdpRobotLink: the client side of a robot behind a UDP link on the loopback interface."""

from __future__ import annotations

import logging
import math
import os
import socket
import time
from collections.abc import Callable
from types import TracebackType

import numpy as np

from roboctl._validation import ArrayLike, as_vector
from roboctl.capability import Capability
from roboctl.errors import CommunicationFault, RoboctlError
from roboctl.runtime import _udp_packets as pk
from roboctl.runtime.link_statistics import LinkStatistics, ServerStatistics
from roboctl.types import FloatArray, SensorReading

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

    A command with NaN/inf is refused (NonFiniteValue) before anything is sent.

    Args:
        address: ``(host, port)`` of the server; the host must be 127.0.0.1.
        timeout: Longest wait for the next state [s]; about 1.5 periods.
        max_missed_states: Consecutive extrapolated ticks that raise CommunicationFault.
        connect_timeout: Longest wait for the server to answer HELLO, RESET or BYE [s].
        loss_probability: Fault injection: probability of dropping each outgoing command.
        server_loss_probability: Fault injection, asked of the server at each ``reset``:
            probability of dropping each state it sends.
        seed: Seed of both loss generators.
        clock: Wall clock [s] (``time.perf_counter``; shared with the server process).

    Raises:
        ValueError: For a non-loopback host or out-of-range settings.
        CommunicationFault: If the server does not answer within ``connect_timeout``.
    """

    # Per-session counters, (re)set by _clear_counters.
    _seq: int
    _command_seq: int
    _received: int
    _used: int
    _late: int
    _extrapolated: int
    _sent: int
    _dropped: int
    _deadline_misses: int
    _streak: int
    _longest_streak: int
    _received_at: float
    _rng: np.random.Generator

    def __init__(
        self,
        address: tuple[str, int],
        timeout: float = 1.5e-3,
        *,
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
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((pk.LOOPBACK, 0))
        # Connected: only the server's datagrams arrive, and a dead server shows up as
        # ConnectionRefusedError (ICMP port unreachable) instead of silence.
        self._sock.connect(self.address)
        self._buffer = bytearray(pk.MAX_PACKET)
        self._session = int.from_bytes(os.urandom(4), "little") or 1
        self._dof, self.timestep, self._measures_wrench = self._hello()
        self._state_bytes = pk.state_size(self._dof)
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
        )

    def reset(self, q: ArrayLike, v: ArrayLike | None = None) -> SensorReading:
        """Start a new session at ``q`` [rad], ``v`` [rad/s] and return its first state.

        Raises:
            CommunicationFault: If the server does not answer within ``connect_timeout``.
        """
        n = self._dof
        q = as_vector("q", q, n)
        v = np.zeros(n) if v is None else as_vector("v", v, n)
        self._session = (self._session + 1) & 0xFFFFFFFF or 1
        self._clear_counters()
        self._fault = None
        packet = (
            pk.header(pk.Kind.RESET, n, self._session, 0, self._clock())
            + pk.RESET_EXTRA.pack(self.server_loss_probability, self.seed & 0xFFFFFFFF)
            + np.concatenate((q, v)).astype("<f8").tobytes()
        )
        deadline = self._clock() + self.connect_timeout
        while self._clock() < deadline:
            self._send(packet)
            if self._receive(min(deadline, self._clock() + 0.1)):
                assert self._reading is not None
                return self._reading
        raise CommunicationFault(
            f"robot server at {self.address[0]}:{self.address[1]} did not answer RESET "
            f"within {self.connect_timeout:g} s; is it running?"
        )

    def step(self, tau: ArrayLike, substeps: int = 1) -> SensorReading:
        """Send ``tau`` [N·m] and return the next state (or the extrapolated last one).

        Raises:
            NonFiniteValue: If ``tau`` has NaN or infinities (nothing is sent).
            CommunicationFault: If the link is lost (see the class docstring).
        """
        if substeps != 1:
            raise ValueError(
                f"a remote robot steps on its own clock: substeps must be 1, got {substeps}"
            )
        tau = as_vector("tau", tau, self._dof)
        if self._fault is not None:
            raise CommunicationFault(self._fault)
        if self._reading is None:
            raise RoboctlError("call reset() before step(): the link has no session yet")
        now = self._clock()
        if now - self._received_at > self.timestep:
            self._deadline_misses += 1
        self._command_seq += 1
        if self.loss_probability > 0.0 and self._rng.random() < self.loss_probability:
            self._dropped += 1
        else:
            head = pk.header(pk.Kind.COMMAND, self._dof, self._session, self._command_seq, now)
            self._send(
                head + pk.COMMAND_EXTRA.pack(self._seq & 0xFFFFFFFF) + tau.astype("<f8").tobytes()
            )
        if self._receive(now + self.timeout):
            self._streak = 0
        else:
            self._extrapolate()
        if self._fault is not None:
            raise CommunicationFault(self._fault)
        return self._reading

    def close(self, *, shutdown_server: bool = False) -> ServerStatistics | None:
        """End the session (the server then waits for the next one, or exits with
        ``shutdown_server``) and close the socket; the server's counters, if it answered."""
        if self._sock.fileno() < 0:
            return None
        kind = pk.Kind.SHUTDOWN if shutdown_server else pk.Kind.BYE
        stats = None
        try:
            packet = pk.header(kind, self._dof, self._session, 0, self._clock())
            deadline = self._clock() + min(self.connect_timeout, 0.5)
            while stats is None and self._clock() < deadline:
                self._send(packet)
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

    def _clear_counters(self) -> None:
        self._seq = -1
        self._command_seq = 0
        self._received = self._used = self._late = self._extrapolated = 0
        self._sent = self._dropped = self._deadline_misses = 0
        self._streak = self._longest_streak = 0
        self._received_at = self._clock()
        self._rng = np.random.default_rng(self.seed)
        self._reading = None

    def _send(self, data: bytes) -> None:
        try:
            self._sock.send(data)
            if data[4] == pk.Kind.COMMAND:
                self._sent += 1
        except OSError:  # refused (server gone) or buffer full: a miss, seen on receive
            pass

    def _hello(self) -> tuple[int, float, bool]:
        packet = pk.header(pk.Kind.HELLO, 0, self._session, 0, self._clock())
        deadline = self._clock() + self.connect_timeout
        while self._clock() < deadline:
            self._send(packet)
            self._sock.settimeout(0.05)
            try:
                nbytes = self._sock.recv_into(self._buffer)
            except (TimeoutError, ConnectionRefusedError):
                continue
            data = memoryview(self._buffer)[:nbytes]
            if nbytes < pk.HEADER.size + pk.INFO_EXTRA.size:
                continue
            magic, kind, flags, dof, _, _, _ = pk.HEADER.unpack_from(data)
            if magic == pk.MAGIC and kind == pk.Kind.INFO:
                (timestep,) = pk.INFO_EXTRA.unpack_from(data, pk.HEADER.size)
                return int(dof), float(timestep), bool(flags & pk.FLAG_HAS_WRENCH)
        self._sock.close()
        raise CommunicationFault(
            f"no robot server answered at {self.address[0]}:{self.address[1]} within "
            f"{self.connect_timeout:g} s; start one with python -m roboctl.runtime.robot_server"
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
        if got:
            self._received_at = clock()
        elif refused:
            logger.debug("robot server refused the connection (not listening)")
        return got

    def _take_state(self, data: memoryview) -> bool:
        if len(data) != self._state_bytes:
            return False
        magic, kind, flags, _dof, session, seq, _stamp = pk.HEADER.unpack_from(data)
        if magic != pk.MAGIC or kind != pk.Kind.STATE or session != self._session:
            return False
        self._received += 1
        if seq <= self._seq:
            self._late += 1
            return False
        n = self._dof
        offset = pk.HEADER.size
        t, _command_seq = pk.STATE_EXTRA.unpack_from(data, offset)
        offset += pk.STATE_EXTRA.size
        body = pk.vector(data, offset, 3 * n + 6)
        wrench = body[3 * n :] if flags & pk.FLAG_HAS_WRENCH else None
        self._reading = SensorReading(
            t=float(t), q=body[:n], v=body[n : 2 * n], tau_applied=body[2 * n : 3 * n],
            wrench=wrench,
        )  # fmt: skip
        self._seq = seq
        if flags & pk.FLAG_SAFE_STATE and self._fault is None:
            self._fault = (
                "robot server entered its safe state (gravity compensation + damping) after "
                "missing commands; reset() the link to start a new session"
            )
            logger.warning("communication fault: %s", self._fault)
        return True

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
            if nbytes != pk.HEADER.size + pk.STATS_EXTRA.size:
                continue
            magic, kind, _, _, session, _, _ = pk.HEADER.unpack_from(data)
            if magic == pk.MAGIC and kind == pk.Kind.STATS and session == self._session:
                return ServerStatistics(*pk.STATS_EXTRA.unpack_from(data, pk.HEADER.size))
        return None
