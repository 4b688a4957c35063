"""The engine (the one closed loop: simulated time, real time, robot link, step by step),
simulate() over it, learning trials, the safety layer, the run log and the robot link."""

from typing import TYPE_CHECKING

from roboctl._lazy import lazy_exports

if TYPE_CHECKING:
    from roboctl.runtime.executor import (
        ControllerLayer,
        EngineRun,
        ExecutorResult,
        Handover,
        Layer,
        LayerRole,
        MultiRateExecutor,
        ScheduledLayer,
        TrajectoryLayer,
        substeps_per_tick,
    )
    from roboctl.runtime.link_statistics import LinkStatistics, ServerStatistics
    from roboctl.runtime.pacing import Pacer, PacingStrategy, RealTimeOptions
    from roboctl.runtime.remote_run import RemoteRunResult, run_over_link, run_remote
    from roboctl.runtime.robot_server_process import RobotServerProcess
    from roboctl.runtime.run_log import RunLog
    from roboctl.runtime.safety import SafetyController
    from roboctl.runtime.safety_events import SafetyState, SafetyTrip, TripSource
    from roboctl.runtime.safety_limits import SafetyLimits
    from roboctl.runtime.simulate import control_loop, simulate
    from roboctl.runtime.timing import LayerTiming, TimingStatistics
    from roboctl.runtime.trials import TrialResult, run_trials
    from roboctl.runtime.udp_link import UdpRobotLink

__all__ = [
    "ControllerLayer",
    "EngineRun",
    "ExecutorResult",
    "Handover",
    "Layer",
    "LayerRole",
    "LayerTiming",
    "LinkStatistics",
    "MultiRateExecutor",
    "Pacer",
    "PacingStrategy",
    "RealTimeOptions",
    "RemoteRunResult",
    "RobotServerProcess",
    "RunLog",
    "SafetyController",
    "SafetyLimits",
    "SafetyState",
    "SafetyTrip",
    "ScheduledLayer",
    "ServerStatistics",
    "TimingStatistics",
    "TrajectoryLayer",
    "TrialResult",
    "TripSource",
    "UdpRobotLink",
    "control_loop",
    "run_over_link",
    "run_remote",
    "run_trials",
    "simulate",
    "substeps_per_tick",
]

lazy_exports(__name__, __file__)
