"""``roboctl rt``: a registered law on a built-in robot in wall-clock real time, on the engine —
locally (the MuJoCo plant in this process) or against a robot server over the UDP link."""

from __future__ import annotations

import math
import os
from typing import Any

from roboctl.errors import RoboctlError
from roboctl.experiments.metrics import summarize
from roboctl.experiments.registry import controller_entry
from roboctl.experiments.scenario import Scenario
from roboctl.experiments.setup import MOTION_RATE_MAX_HZ, Setup, build_setup
from roboctl.runtime.pacing import PacingStrategy, RealTimeOptions
from roboctl.runtime.remote_run import run_remote
from roboctl.runtime.safety import SafetyController

#: The UDP robot server's fixed rate [Hz].
REMOTE_RATE_HZ = 1000.0
#: Longest plant step [s] of a real-time run: the servo period, or a divisor of it.
MAX_PLANT_STEP_S = 1e-3


def real_time_setup(
    robot: str, controller: str, *, rate_hz: float, duration_s: float, safety: bool = True
) -> Setup:
    """The ``rt`` setup: ``controller`` (behind the safety layer unless ``safety`` is False,
    its compute timed against the control period: three overruns in a row trip) at
    ``rate_hz`` on ``robot``'s
    MuJoCo plant (published friction simulated), following the default joint move (a
    rest-to-rest quintic over the first half of the run, then a hold), sampled by a motion
    layer at the fastest rate up to 500 Hz that divides ``rate_hz`` and handed over by linear
    interpolation (sampled one motion period ahead, so there is no lag).

    Raises:
        ScenarioError: For a task-space law, an unknown name, or a rate or duration that does
            not work.
    """
    if controller_entry(controller).task_space:
        raise ValueError(
            f"controller {controller!r} tracks a tool reference; rt runs joint-space laws "
            "(e.g. pd_gravity, computed_torque)"
        )
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"--rate must be a positive number of hertz, got {rate_hz!r}")
    # A plant step of at most 1 ms that divides the servo period.
    substeps = max(1, math.ceil(1.0 / (rate_hz * MAX_PLANT_STEP_S) - 1e-9))
    scenario = Scenario.from_dict(
        {
            "robot": robot,
            "duration": duration_s,
            "plant": {"timestep": 1.0 / (rate_hz * substeps)},
            "controller": {"name": controller, "control_period": 1.0 / rate_hz},
        }
    )
    motion_rate = rate_hz / math.ceil(rate_hz / MOTION_RATE_MAX_HZ - 1e-9)
    # A law slower than its period cannot keep up in real time: that is a fault, not a stat.
    return build_setup(
        scenario, safety=safety, compute_deadline=1.0 / rate_hz, motion_rate_hz=motion_rate
    )


def real_time_run(
    robot: str,
    controller: str,
    *,
    rate_hz: float = 1000.0,
    duration_s: float = 5.0,
    pacing: PacingStrategy = PacingStrategy.BUSY_WAIT,
    fifo_priority: int | None = None,
    cpu_affinity: tuple[int, ...] | None = None,
    safety: bool = True,
) -> dict[str, Any]:
    """Run :func:`real_time_setup` paced by the wall clock (behind the safety layer unless
    ``safety`` is False); its timing statistics
    (:meth:`~roboctl.runtime.executor.ExecutorResult.to_dict`) plus ``robot``,
    ``controller``, ``safety_trips`` and the run's metrics under ``metrics``."""
    setup = real_time_setup(
        robot, controller, rate_hz=rate_hz, duration_s=duration_s, safety=safety
    )
    options = RealTimeOptions(pacing=pacing, fifo_priority=fifo_priority, cpu_affinity=cpu_affinity)
    result = setup.run(real_time=options)
    if result.engine is None:  # pragma: no cover - only learning laws run without it
        raise RoboctlError(f"{controller!r} cannot run in real time")
    summary = result.engine.to_dict()
    guard = setup.controller
    summary["robot"] = robot
    summary["controller"] = controller
    summary["safety_trips"] = len(guard.trips) if isinstance(guard, SafetyController) else 0
    summary["metrics"] = summarize(result.log, setup.model).to_dict()
    return summary


def remote_run(
    robot: str,
    controller: str,
    *,
    duration_s: float = 5.0,
    loss: float = 0.0,
    server_port: int | None = None,
    key_file: str | os.PathLike[str] | None = None,
) -> dict[str, Any]:
    """``rt --remote``: the law (behind the safety layer) in this process, the robot in a
    server process over the UDP link at 1 kHz; timing, link counters
    (:meth:`~roboctl.runtime.remote_run.RemoteRunResult.link_counters`: commands dropped and
    lost, ticks held and extrapolated, packets rejected by reason) and trips. With
    ``server_port`` and ``key_file``, the server is one already running (``python -m
    roboctl.runtime.robot_server --key-file KEY``), left running afterwards."""
    # The link's own safety limits wrap the law (its watchdog waits as long as the link does).
    setup = real_time_setup(
        robot, controller, rate_hz=REMOTE_RATE_HZ, duration_s=duration_s, safety=False
    )
    result = run_remote(
        robot, setup.controller, setup.trajectory, duration=duration_s, loss_probability=loss,
        server_port=server_port, key_file=key_file,
    )  # fmt: skip
    p50, p99, worst = result.period_error_percentiles_us()
    link = result.link
    return {
        "robot": robot,
        "controller": controller,
        "ticks": result.ticks,
        "deadline_misses": link.deadline_misses,
        "period_error_us_p50": p50,
        "period_error_us_p99": p99,
        "period_error_us_max": worst,
        **result.link_counters(),
        "safety_trips": len(result.trips),
        "fault": result.fault,
    }
