"""The closed loop: simulate() and its RunLog."""

from roboctl.runtime.run_log import RunLog
from roboctl.runtime.simulate import ClosedLoop, simulate, substeps_per_tick

__all__ = ["ClosedLoop", "RunLog", "simulate", "substeps_per_tick"]
