"""Robot servers for the link tests: a real process (always stopped; import the fixture) and
an in-process server in lockstep with its link on one simulated clock."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.models import robot_description
from roboctl.runtime.robot_server import RobotServer
from roboctl.runtime.robot_server_process import RobotServerProcess
from roboctl.runtime.udp_link import UdpRobotLink


@pytest.fixture(scope="module", name="robot_server")
def robot_server_fixture():
    """One panda server (frictionless) per test module; every test opens its own session.
    The silence timeout and lifetime make it exit by itself should the stop be missed. Its
    safe state waits 1,000 missed ticks: a loaded machine stalls processes for tens of
    milliseconds, and how soon the safe state trips is tested in lockstep, not here."""
    server = RobotServerProcess(
        "panda", silence_timeout=30.0, lifetime=120.0, friction=False, max_missed_commands=1000
    )
    try:
        yield server
    finally:
        server.stop()
        assert not server.running


class SimulatedClock:
    """A clock [s] that moves only when told to."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class Lockstep:
    """An in-process RobotServer and a UdpRobotLink to it (real loopback sockets) on one
    simulated clock, as a Plant: each ``step`` advances the clock a period, sends the command,
    lets the server read it and tick once, then takes the state. Loopback delivers a datagram
    before ``sendto`` returns, so every count depends on the seeds alone, never on the load.

    Args:
        server_options: RobotServer keywords (``max_missed_commands``, ``session_timeout``…).
        link_options: UdpRobotLink keywords (losses, seed, ``max_missed_states``…).
    """

    KEY = b"lockstep-test-key-0123456789abcdef"

    def __init__(self, server_options=None, **link_options) -> None:
        self.clock = SimulatedClock()
        self.server = RobotServer(
            robot_description("panda"), key=self.KEY, friction=False, clock=self.clock,
            **(server_options or {}),
        )  # fmt: skip
        self.server_alive = True
        self._handshaking = True
        # A state that is coming arrives at once; one that was dropped costs this real wait.
        link_options.setdefault("timeout", 0.02)
        self.link = UdpRobotLink(
            self.server.address, key=self.KEY, clock=self._link_clock, **link_options
        )
        self._handshaking = False

    def _link_clock(self) -> float:
        # While the link says HELLO, RESET or BYE (loops that wait for an answer), the server
        # answers at every look at the clock, which creeps on (10 ms a look) so the loops end
        # on their deadlines even with no server.
        if self._handshaking:
            self.clock.t += 1e-2
            if self.server_alive:
                self.server.handle_queued()
        return self.clock.t

    @property
    def dof(self) -> int:
        return self.link.dof

    @property
    def timestep(self) -> float:
        return self.link.timestep

    @property
    def provides(self):
        return self.link.provides

    def reset(self, q, v=None):
        self._handshaking = True
        try:
            reading = self.link.reset(q, v)
        finally:
            self._handshaking = False
        self.server.tick()  # the tick the RESET's answer stood for
        return reading

    def step(self, tau, substeps=1):
        """The command leaves at once; the server ticks a period later (the clock moves on)
        and its state is there when the link looks."""
        assert substeps == 1
        self.link.send_command(tau)
        self.run_server(1)
        return self.link.await_state()

    def run_server(self, ticks: int) -> None:
        """``ticks`` periods pass: the server reads what came and ticks, each period."""
        for _ in range(ticks):
            self.clock.t += self.link.timestep
            if self.server_alive:
                self.server.handle_queued()
                self.server.tick()

    def kill_server(self) -> None:
        """As SIGKILL would: the server's socket goes away (the link's sends are refused)."""
        self.server_alive = False
        self.server.close()

    def close(self):
        """End the session (BYE, answered in lockstep); the server's counters, as it sent them."""
        self._handshaking = True
        try:
            stats = self.link.close()
        finally:
            self._handshaking = False
        if self.server_alive:
            self.server.close()
        return stats


def seeded_draws(seed: int, n: int, p: float) -> np.ndarray:
    """The first ``n`` loss decisions of a link or server seeded with ``seed`` (a draw per
    packet, lost when below ``p``), as both generate them."""
    return np.random.default_rng(seed).random(n) < p
