"""run_remote(): a controller, behind the safety layer, driving a robot over the UDP link.

A minimal real-time client loop: the robot keeps the clock (one state per tick), the loop
answers each state with one command. It is what ``roboctl rt ... --remote`` runs; the
multi-rate executor is separate.
"""

from __future__ import annotations

import logging
import math
import time
from typing import NamedTuple

import numpy as np

from roboctl.controllers.controller import Capability, Controller
from roboctl.errors import DimensionMismatch
from roboctl.models import robot_description
from roboctl.runtime.link_statistics import LinkStatistics, ServerStatistics
from roboctl.runtime.robot_interface import CommunicationFault, RobotInterface
from roboctl.runtime.robot_server_process import RobotServerProcess
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.safety_events import SafetyState, SafetyTrip, TripSource
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.runtime.udp_link import UdpRobotLink
from roboctl.trajectories.trajectory import Trajectory
from roboctl.types import FloatArray, RobotState

logger = logging.getLogger(__name__)


#: Consecutive missed states that end a remote run with a communication fault.
UDP_MAX_MISSED_STATES = 20


class RemoteRunResult(NamedTuple):
    """What one run over a robot link produced.

    Attributes:
        t: Robot time of each tick's state [s], (N,).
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


def run_over_link(
    link: RobotInterface,
    controller: SafetyController,
    trajectory: Trajectory,
    *,
    duration: float,
    period: float,
    q0: FloatArray | None = None,
) -> tuple[RemoteRunResult, bool]:
    """Run ``controller`` against ``link`` for ``duration`` [s] of robot time.

    The reference is sampled at the robot's clock (time since the first state). A
    CommunicationFault trips the safety layer (``TripSource.COMMUNICATION``) and ends the
    run: there is no robot left to command. Returns the result (with no link or server
    counters filled in: ``link`` zeros, ``server`` None) and whether the run completed.

    Args:
        link: The robot (a UdpRobotLink, or any RobotInterface).
        controller: The guarded controller.
        trajectory: The joint reference.
        duration: Run length [s], at least one period.
        period: The robot's tick period [s].
        q0: Start joint positions [rad]; the reference at t = 0 by default.
    """
    if not (math.isfinite(duration) and duration >= period > 0):
        raise ValueError(f"duration must be at least one period ({period} s), got {duration}")
    if link.dof != controller.dof or trajectory.dof != controller.dof:
        raise DimensionMismatch("link/trajectory joints", (controller.dof,), (link.dof,))
    ticks = round(duration / period)
    n = controller.dof
    start = trajectory.sample(0.0)
    reading = link.reset(start.q if q0 is None else q0)
    pass_wrench = bool(controller.requires & Capability.FT_SENSOR)
    state = RobotState(reading.t, reading.q, reading.v, reading.wrench if pass_wrench else None)
    controller.reset(state)
    t0 = reading.t
    t_log, arrival = np.empty(ticks), np.empty(ticks)
    q_log, ref_log, tau_log = np.empty((ticks, n)), np.empty((ticks, n)), np.empty((ticks, n))
    clock = time.perf_counter
    fault: str | None = None
    done = ticks
    for k in range(ticks):
        ref = trajectory.sample(reading.t - t0)
        tau = controller.compute(state, ref).tau
        t_log[k], q_log[k], ref_log[k], tau_log[k] = reading.t, reading.q, ref.q, tau
        arrival[k] = clock()
        try:
            reading = link.step(tau)
        except CommunicationFault as e:
            fault = str(e)
            controller.trip(TripSource.COMMUNICATION, fault, reading.t)
            done = k + 1
            break
        state = RobotState(reading.t, reading.q, reading.v, reading.wrench if pass_wrench else None)
    result = RemoteRunResult(
        t=t_log[:done], q=q_log[:done], q_ref=ref_log[:done], tau=tau_log[:done],
        arrival=arrival[:done], period=period, fault=fault, trips=controller.trips,
        safety_state=controller.mode, link=LinkStatistics(*([0] * 9)), server=None,
    )  # fmt: skip
    return result, fault is None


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
) -> RemoteRunResult:
    """Start a robot server for ``robot``, connect, run ``controller`` behind the safety
    layer for ``duration`` [s] at 1 kHz, stop the server, return the run and its counters.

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
        friction: Simulate the robot's joint friction.
    """
    model = robot_description(robot).build_model()
    if limits is None:
        # Over the link, its own fault detection (max_missed_states) watches for dropouts; the
        # sensor watchdog waits as long, so scheduler stalls of the server are not trips.
        limits = SafetyLimits.from_model(model, stale_sensor_ticks=UDP_MAX_MISSED_STATES)
    if not isinstance(controller, SafetyController):
        controller = SafetyController(controller, model, limits)
    with RobotServerProcess(robot, friction=friction) as server:
        link = UdpRobotLink(
            server.address,
            timeout,
            max_missed_states=UDP_MAX_MISSED_STATES,
            loss_probability=loss_probability,
            server_loss_probability=server_loss_probability,
            seed=seed,
        )
        try:
            result, _ = run_over_link(
                link, controller, trajectory, duration=duration, period=link.timestep, q0=q0
            )
            counters = link.statistics
        finally:
            server_counters = link.close(shutdown_server=True)
    return result._replace(link=counters, server=server_counters)
