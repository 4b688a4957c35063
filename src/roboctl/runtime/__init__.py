"""The closed loop: simulate(), learning trials, the safety layer and the robot boundary."""

from roboctl.runtime.link_statistics import LinkStatistics, ServerStatistics
from roboctl.runtime.remote_run import RemoteRunResult, run_over_link, run_remote
from roboctl.runtime.robot_interface import CommunicationFault, RobotInterface
from roboctl.runtime.robot_server_process import RobotServerProcess
from roboctl.runtime.run_log import RunLog
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.safety_events import SafetyState, SafetyTrip, TripSource
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.runtime.simulate import ClosedLoop, simulate, substeps_per_tick
from roboctl.runtime.trials import TrialResult, run_trials
from roboctl.runtime.udp_link import UdpRobotLink

__all__ = [
    "ClosedLoop",
    "CommunicationFault",
    "LinkStatistics",
    "RemoteRunResult",
    "RobotInterface",
    "RobotServerProcess",
    "RunLog",
    "SafetyController",
    "SafetyLimits",
    "SafetyState",
    "SafetyTrip",
    "ServerStatistics",
    "TrialResult",
    "TripSource",
    "UdpRobotLink",
    "run_over_link",
    "run_remote",
    "run_trials",
    "simulate",
    "substeps_per_tick",
]
