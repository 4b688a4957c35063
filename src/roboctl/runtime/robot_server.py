"""A simulated robot behind a UDP link: a MujocoPlant stepping at 1 kHz in wall-clock time.

Run as its own process (``python -m roboctl.runtime.robot_server --robot panda --port 0``);
it writes one line ``READY <port>`` to stdout once it listens on 127.0.0.1, then serves one
client at a time (see ``roboctl.runtime._udp_packets`` for the packets). Each tick it takes the
newest command that arrived, holds the last one if none did (counted), steps the plant, sends
one STATE packet and waits for the next tick (sleep, then spin for the last 0.2 ms).

Safe state: ``max_missed_commands`` consecutive ticks without a command switch the server
to gravity compensation plus joint damping (``τ = g(q) − D q̇``), flagged in every later
state, until the next RESET. The process exits on SHUTDOWN, after ``silence_timeout``
seconds without any packet, or after ``lifetime`` seconds in all.
"""

from __future__ import annotations

import argparse
import logging
import math
import socket
import sys
import time
from collections.abc import Sequence

import numpy as np

from roboctl.capability import Capability
from roboctl.errors import SimulationDiverged
from roboctl.models import robot_description
from roboctl.models.description import RobotDescription
from roboctl.plants.mujoco_plant import MujocoPlant
from roboctl.runtime import _udp_packets as pk
from roboctl.runtime.link_statistics import ServerStatistics
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.types import FloatArray, SensorReading

logger = logging.getLogger(__name__)

#: The last part of each tick is spent spinning on the clock: sleep() overshoots by ~0.1 ms.
_SPIN_MARGIN_S = 2e-4
#: Packets read per tick at most, so a flooding client cannot stall the tick.
_MAX_PACKETS_PER_TICK = 64


class RobotServer:
    """Serves a MujocoPlant over UDP at ``timestep`` in wall-clock time.

    Args:
        description: The robot.
        port: UDP port on 127.0.0.1; 0 picks a free one (see :attr:`address`).
        timestep: Plant step and tick period [s].
        silence_timeout: Seconds without any packet after which the server exits.
        max_missed_commands: Consecutive ticks without a command that trip the safe state.
        lifetime: Hard bound on the process's run time [s].
        friction: Simulate the description's joint friction.
    """

    # Per-session state, (re)set by _new_session.
    _seq: int
    _command_seq: int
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
    _loss: float
    _rng: np.random.Generator
    _no_wrench: FloatArray
    _reading: SensorReading

    def __init__(
        self,
        description: RobotDescription,
        *,
        port: int = 0,
        timestep: float = 1e-3,
        silence_timeout: float = 2.0,
        max_missed_commands: int = 20,
        lifetime: float = 600.0,
        friction: bool = True,
    ) -> None:
        for name, value in (
            ("timestep", timestep),
            ("silence_timeout", silence_timeout),
            ("lifetime", lifetime),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value}")
        if max_missed_commands < 1:
            raise ValueError(f"max_missed_commands must be >= 1, got {max_missed_commands}")
        self.plant = MujocoPlant(
            description,
            timestep=timestep,
            friction=description.friction if friction else None,
        )
        self.model = description.build_model()
        self._damping = SafetyLimits.from_model(self.model).hold_damping
        self.timestep = float(timestep)
        self.silence_timeout = float(silence_timeout)
        self.max_missed_commands = int(max_missed_commands)
        self.lifetime = float(lifetime)
        self._dof = self.plant.dof
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((pk.LOOPBACK, int(port)))
        self._buffer = bytearray(pk.MAX_PACKET)
        self._client: tuple[str, int] | None = None
        self._session: int | None = None
        self._shutdown = False
        self._last_heard = time.perf_counter()
        self._new_session()

    @property
    def address(self) -> tuple[str, int]:
        """``(host, port)`` the server listens on."""
        host, port = self._sock.getsockname()
        return str(host), int(port)

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()

    # ---------------------------------------------------------------------------- serving

    def serve(self) -> None:
        """Serve until SHUTDOWN, ``silence_timeout`` without packets, or ``lifetime``."""
        started = time.perf_counter()
        clock = time.perf_counter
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
                self._wait_for_session()
                deadline = clock() + period
                continue
            # Pace: sleep most of the way, spin the rest; a tick that starts more than a
            # period late is an overrun, and the schedule restarts from now (no burst).
            remaining = deadline - clock()
            if remaining > _SPIN_MARGIN_S:
                time.sleep(remaining - _SPIN_MARGIN_S)
            while clock() < deadline:
                pass
            deadline += period
            if clock() > deadline:
                self._overruns += 1
                deadline = clock() + period
            self._drain()
            if self._session is not None and not self._shutdown:
                self._tick()

    def _wait_for_session(self) -> None:
        self._sock.settimeout(0.05)
        try:
            nbytes, sender = self._sock.recvfrom_into(self._buffer)
        except TimeoutError:
            return
        finally:
            self._sock.setblocking(False)
        self._handle(memoryview(self._buffer)[:nbytes], sender)

    def _drain(self) -> None:
        self._sock.setblocking(False)
        for _ in range(_MAX_PACKETS_PER_TICK):
            try:
                nbytes, sender = self._sock.recvfrom_into(self._buffer)
            except (BlockingIOError, ConnectionRefusedError):
                return
            self._handle(memoryview(self._buffer)[:nbytes], sender)

    def _tick(self) -> None:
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

    def _handle(self, data: memoryview, sender: tuple[str, int]) -> None:
        if len(data) < pk.HEADER.size:
            return
        magic, kind, _, dof, session, seq, _stamp = pk.HEADER.unpack_from(data)
        if magic != pk.MAGIC:
            return
        self._last_heard = time.perf_counter()
        n = self._dof
        if kind == pk.Kind.HELLO:
            flags = pk.FLAG_HAS_WRENCH if self.plant.provides & Capability.FT_SENSOR else 0
            info = pk.header(pk.Kind.INFO, n, session, 0, time.perf_counter(), flags)
            self._send(info + pk.INFO_EXTRA.pack(self.timestep), sender)
        elif kind == pk.Kind.RESET and dof == n:
            offset = pk.HEADER.size
            loss, seed = pk.RESET_EXTRA.unpack_from(data, offset)
            offset += pk.RESET_EXTRA.size
            q = pk.vector(data, offset, n)
            v = pk.vector(data, offset + 8 * n, n)
            if not (np.isfinite(q).all() and np.isfinite(v).all()):
                logger.warning("RESET with non-finite state ignored")
                return
            self._new_session()
            self._reading = self.plant.reset(q, v)
            self._command = self.model.gravity(q)  # hold the arm until the first command
            self._session, self._client = session, sender
            self._loss = min(max(float(loss), 0.0), 1.0)
            self._rng = np.random.default_rng(seed)
            logger.info("session %d from %s:%d", session, *sender)
            self._send_state(held=True)
            self._just_reset = True
        elif session != self._session or sender != self._client:
            return  # a packet of an old session or another client
        elif kind == pk.Kind.COMMAND and dof == n:
            (_state_seq,) = pk.COMMAND_EXTRA.unpack_from(data, pk.HEADER.size)
            tau = pk.vector(data, pk.HEADER.size + pk.COMMAND_EXTRA.size, n)
            self._commands += 1
            if seq <= self._command_seq:
                self._late += 1
            elif not np.isfinite(tau).all():
                self._invalid += 1
            else:
                self._command_seq, self._command, self._fresh = seq, tau, True
        elif kind == pk.Kind.BYE:
            self._send(self._stats_packet(), sender)
            self._end_session()
        elif kind == pk.Kind.SHUTDOWN:
            self._send(self._stats_packet(), sender)
            self._shutdown = True

    def _send_state(self, held: bool) -> None:
        if self._client is None:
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
        head = pk.header(
            pk.Kind.STATE, self._dof, self._session or 0, self._seq, time.perf_counter(), flags
        )
        body = np.concatenate((reading.q, reading.v, reading.tau_applied, wrench))
        extra = pk.STATE_EXTRA.pack(reading.t, self._command_seq & 0xFFFFFFFF)
        self._send(head + extra + body.astype("<f8").tobytes(), self._client)
        self._seq += 1

    def _send(self, data: bytes, to: tuple[str, int]) -> None:
        try:
            self._sock.sendto(data, to)
        except OSError as e:  # a vanished client: keep ticking, the silence timeout ends us
            logger.debug("send failed: %s", e)

    def _stats_packet(self) -> bytes:
        stats = ServerStatistics(
            ticks=self._ticks,
            commands_received=self._commands,
            commands_missed=self._missed,
            commands_late=self._late,
            commands_invalid=self._invalid,
            states_dropped=self._dropped,
            overruns=self._overruns,
            longest_miss_streak=self._longest_streak,
            safe_state=int(self._safe),
        )
        head = pk.header(pk.Kind.STATS, self._dof, self._session or 0, 0, time.perf_counter())
        return head + pk.STATS_EXTRA.pack(*stats)

    def _new_session(self) -> None:
        self._seq = 0
        self._command_seq = 0
        self._command = np.zeros(self._dof)
        self._fresh = False
        self._just_reset = False
        self._safe = False
        self._streak = self._longest_streak = 0
        self._ticks = self._commands = self._missed = self._late = self._invalid = 0
        self._dropped = self._overruns = 0
        self._loss = 0.0
        self._rng = np.random.default_rng(0)
        self._no_wrench = np.full(6, np.nan)
        self._reading = self.plant.reset(self.model.home)

    def _end_session(self) -> None:
        self._session = None
        self._client = None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse arguments, listen, write ``READY <port>`` to stdout, serve."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="panda", help="built-in robot name")
    parser.add_argument("--host", default=pk.LOOPBACK, help="must be 127.0.0.1")
    parser.add_argument("--port", type=int, default=0, help="UDP port; 0 picks a free one")
    parser.add_argument("--timestep", type=float, default=1e-3, help="tick period [s]")
    parser.add_argument("--silence-timeout", type=float, default=2.0, help="[s]")
    parser.add_argument("--max-missed-commands", type=int, default=20)
    parser.add_argument("--lifetime", type=float, default=600.0, help="[s]")
    parser.add_argument("--no-friction", action="store_true", help="frictionless joints")
    parser.add_argument("--log-level", default="WARNING")
    args = parser.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), stream=sys.stderr)
    pk.loopback_only(args.host)
    server = RobotServer(
        robot_description(args.robot),
        port=args.port,
        timestep=args.timestep,
        silence_timeout=args.silence_timeout,
        max_missed_commands=args.max_missed_commands,
        lifetime=args.lifetime,
        friction=not args.no_friction,
    )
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
