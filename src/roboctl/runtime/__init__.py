"""The closed loop: simulate(), learning trials, the real-time multi-rate executor, the safety
layer and the robot boundary."""

from roboctl.runtime.executor import (
    ControllerLayer,
    ExecutorResult,
    Handover,
    Layer,
    LayerInputs,
    LayerRole,
    MultiRateExecutor,
    ScheduledLayer,
    TrajectoryLayer,
    real_time_run,
)
from roboctl.runtime.link_statistics import LinkStatistics, ServerStatistics
from roboctl.runtime.pacing import Pacer, PacingStrategy, RealTimeOptions
from roboctl.runtime.remote_run import RemoteRunResult, run_over_link, run_remote
from roboctl.runtime.robot_interface import CommunicationFault, RobotInterface
from roboctl.runtime.robot_server_process import RobotServerProcess
from roboctl.runtime.run_log import RunLog
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.safety_events import SafetyState, SafetyTrip, TripSource
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.runtime.simulate import ClosedLoop, simulate, substeps_per_tick
from roboctl.runtime.timing import LayerTiming, TimingStatistics
from roboctl.runtime.trials import TrialResult, run_trials
from roboctl.runtime.udp_link import UdpRobotLink

__all__ = [
    "ClosedLoop",
    "CommunicationFault",
    "ControllerLayer",
    "ExecutorResult",
    "Handover",
    "Layer",
    "LayerInputs",
    "LayerRole",
    "LayerTiming",
    "LinkStatistics",
    "MultiRateExecutor",
    "Pacer",
    "PacingStrategy",
    "RealTimeOptions",
    "RemoteRunResult",
    "RobotInterface",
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
    "real_time_run",
    "run_over_link",
    "run_remote",
    "run_trials",
    "simulate",
    "substeps_per_tick",
]
