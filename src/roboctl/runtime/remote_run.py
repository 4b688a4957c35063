"""run_remote(): a controller, behind the safety layer, driving a robot over the UDP link.

The engine with the link as its plant: the robot keeps the clock (one state per tick), the
engine answers each state with one command. It is what ``roboctl rt ... --remote`` runs.
"""

from __future__ import annotations

import logging
import os
from typing import Any, NamedTuple

import numpy as np

from roboctl.controllers.controller import Controller
from roboctl.errors import RoboctlError
from roboctl.models import robot_description
from roboctl.plants.plant import Plant
from roboctl.runtime._udp_packets import LOOPBACK, LinkSetupError
from roboctl.runtime.link_statistics import LinkStatistics, ServerStatistics
from roboctl.runtime.robot_server_process import RobotServerProcess
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.safety_events import SafetyState, SafetyTrip
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.runtime.simulate import control_loop, initial_position
from roboctl.runtime.udp_link import UdpRobotLink
from roboctl.trajectories.trajectory import Trajectory
from roboctl.types import FloatArray

logger = logging.getLogger(__name__)


#: Consecutive missed states that end a remote run with a communication fault.
UDP_MAX_MISSED_STATES = 20


class RemoteRunResult(NamedTuple):
    """What one run over a robot link produced.

    Attributes:
        t: Engine time of each tick [s], (N,) (the link delivers one state per tick).
        q: Joint positions the robot reported [rad], (N, n).
        q_ref: Reference positions [rad], (N, n).
        tau: Torques sent [N·m], (N, n); always finite.
        arrival: Client wall time each state was handed to the loop [s], (N,).
        period: The link's tick period [s].
        fault: The communication fault that ended the run, or ``None``.
        trips: The safety layer's trips.
        safety_state: The safety layer's state at the end.
        link: The client's link counters.
        server: The server's counters (``None`` if it did not answer at the end).
    """

    t: FloatArray
    q: FloatArray
    q_ref: FloatArray
    tau: FloatArray
    arrival: FloatArray
    period: float
    fault: str | None
    trips: tuple[SafetyTrip, ...]
    safety_state: SafetyState
    link: LinkStatistics
    server: ServerStatistics | None

    @property
    def ticks(self) -> int:
        """Ticks run."""
        return int(self.t.size)

    @property
    def period_error_us(self) -> FloatArray:
        """Client-seen interval between states minus the period [µs], (N − 1,)."""
        result: FloatArray = (np.diff(self.arrival) - self.period) * 1e6
        return result

    def period_error_percentiles_us(self) -> tuple[float, float, float]:
        """``(p50, p99, max)`` of ``|period_error_us|`` [µs] (zeros for under two ticks)."""
        error = np.abs(self.period_error_us)
        if error.size == 0:
            return 0.0, 0.0, 0.0
        p50, p99 = np.percentile(error, [50, 99])
        return float(p50), float(p99), float(error.max())

    def link_counters(self) -> dict[str, Any]:
        """What the link did, as plain JSON values: commands sent, dropped (client-side
        fault injection) and lost on the way (sent but never received by the server), ticks
        the server held the last command, ticks the client extrapolated the last state,
        states lost and late, the server's safe state, and the packets rejected by the server
        (by reason) and by the client. Server counts are ``None`` when it did not answer."""
        link, server = self.link, self.server
        return {
            "commands_sent": link.commands_sent,
            "commands_dropped": link.commands_dropped,
            "commands_lost": (
                None if server is None else max(0, link.commands_sent - server.commands_received)
            ),
            "ticks_held": None if server is None else server.commands_missed,
            "ticks_extrapolated": link.ticks_extrapolated,
            "states_lost": link.states_lost,
            "states_late": link.states_late,
            "server_safe_state": None if server is None else bool(server.safe_state),
            "packets_rejected_total": None if server is None else server.rejected.total,
            "packets_rejected": None if server is None else server.rejected._asdict(),
            "packets_rejected_by_client": link.packets_rejected,
        }


def run_over_link(
    link: Plant,
    controller: SafetyController,
    trajectory: Trajectory,
    *,
    duration: float,
    q0: FloatArray | None = None,
) -> tuple[RemoteRunResult, bool]:
    """Run ``controller`` against ``link`` for ``duration`` [s] on the engine.

    The link is the engine's plant: it keeps the robot's clock (one state per tick, held or
    extrapolated by the link when a state is late), so the engine runs in simulated-time mode
    and each ``step`` waits for the robot. A CommunicationFault trips the safety layer
    (``TripSource.COMMUNICATION``) and ends the run. Returns the result (with no link or
    server counters filled in: ``link`` zeros, ``server`` None) and whether the run completed.

    Args:
        link: The robot (a UdpRobotLink, or any plant, for comparison).
        controller: The guarded controller.
        trajectory: The joint reference.
        duration: Run length [s], a whole number of the link's periods.
        q0: Start joint positions [rad]; the reference at t = 0 by default.
    """
    period = link.timestep
    engine = control_loop(link, controller, trajectory, control_period=period)
    run = engine.start(
        initial_position(trajectory) if q0 is None else q0,
        max_ticks=engine.ticks(duration),
        record_log=True,
    )
    run.advance()
    arrival = run.start_times_ns * 1e-9
    outcome = run.finish()
    log = outcome.log
    if log is None:  # pragma: no cover - recorded above
        raise RuntimeError("the engine recorded no log")
    result = RemoteRunResult(
        t=log.t, q=log.q_measured, q_ref=log.q_ref, tau=log.tau,
        arrival=arrival, period=period, fault=outcome.fault, trips=controller.trips,
        safety_state=controller.mode, link=LinkStatistics(), server=None,
    )  # fmt: skip
    return result, outcome.fault is None


def run_remote(
    robot: str,
    controller: Controller,
    trajectory: Trajectory,
    *,
    duration: float,
    q0: FloatArray | None = None,
    limits: SafetyLimits | None = None,
    timeout: float = 1.5e-3,
    loss_probability: float = 0.0,
    server_loss_probability: float = 0.0,
    seed: int = 0,
    friction: bool = True,
    server_port: int | None = None,
    key_file: str | os.PathLike[str] | None = None,
) -> RemoteRunResult:
    """Start a robot server for ``robot`` (or connect to a running one), run ``controller``
    behind the safety layer for ``duration`` [s] at 1 kHz, stop the server if it was ours,
    and return the run and its counters.

    Args:
        robot: Built-in robot name (the server simulates it; the safety layer uses its model).
        controller: The control law (wrapped in a SafetyController unless it is one).
        trajectory: The joint reference.
        duration: Run length [s].
        q0: Start joint positions [rad]; the reference at t = 0 by default.
        limits: Safety limits; ``SafetyLimits.from_model`` by default.
        timeout: The link's wait for each state [s].
        loss_probability: Client-side command loss (fault injection).
        server_loss_probability: Server-side state loss (fault injection).
        seed: Seed of the loss generators.
        friction: Simulate the robot's joint friction (a server we start).
        server_port: Connect to the robot server already listening on this 127.0.0.1 port
            (started with ``python -m roboctl.runtime.robot_server --key-file``) instead of
            starting one; it is left running.
        key_file: That server's key file (required with ``server_port``).

    Raises:
        LinkSetupError: For ``server_port`` without a usable ``key_file`` (before any run).
        RoboctlError: If the running server simulates a robot with another number of joints.
    """
    model = robot_description(robot).build_model()
    if limits is None:
        # Over the link, its own fault detection (max_missed_states) watches for dropouts; the
        # sensor watchdog waits as long, so scheduler stalls of the server are not trips.
        limits = SafetyLimits.from_model(model, stale_sensor_ticks=UDP_MAX_MISSED_STATES)
    if not isinstance(controller, SafetyController):
        controller = SafetyController(controller, model, limits)

    def connect(
        address: tuple[str, int],
        key: bytes | None = None,
        key_file: str | os.PathLike[str] | None = None,
    ) -> UdpRobotLink:
        return UdpRobotLink(
            address, timeout, key=key, key_file=key_file,
            max_missed_states=UDP_MAX_MISSED_STATES, loss_probability=loss_probability,
            server_loss_probability=server_loss_probability, seed=seed,
        )  # fmt: skip

    if server_port is not None:
        if key_file is None:
            raise LinkSetupError(
                f"a robot server started on its own (port {server_port}) needs its key: pass "
                "the key file it was started with (--key-file)"
            )
        link = connect((LOOPBACK, server_port), key_file=key_file)
        return _run_and_close(link, controller, trajectory, duration, q0, model.dof, False)
    with RobotServerProcess(robot, friction=friction) as server:
        link = connect(server.address, key=server.key)
        return _run_and_close(link, controller, trajectory, duration, q0, model.dof, True)


def _run_and_close(
    link: UdpRobotLink,
    controller: SafetyController,
    trajectory: Trajectory,
    duration: float,
    q0: FloatArray | None,
    dof: int,
    shutdown_server: bool,
) -> RemoteRunResult:
    server_counters = None
    try:
        if link.dof != dof:
            host, port = link.address
            raise RoboctlError(
                f"the robot server at {host}:{port} simulates a {link.dof}-joint robot, the "
                f"model has {dof} joints; start the server with the same --robot"
            )
        result, _ = run_over_link(link, controller, trajectory, duration=duration, q0=q0)
        counters = link.statistics
    finally:
        server_counters = link.close(shutdown_server=shutdown_server)
    return result._replace(link=counters, server=server_counters)
