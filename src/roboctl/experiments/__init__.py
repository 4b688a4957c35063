"""Experiments: scenarios, metrics, comparison and strategy selection, reports.

``write_report`` is imported on first use: it pulls in matplotlib, which most runs never need.
"""

from typing import Any

from roboctl.experiments.advise import Advice, advise
from roboctl.experiments.compare import Comparison, compare
from roboctl.experiments.metrics import (
    Metrics,
    RunSummary,
    TaskSummary,
    ToolTracking,
    compute_metrics,
    summarize,
    task_summary,
    tool_tracking,
)
from roboctl.experiments.scenario import (
    Scenario,
    ScenarioError,
    ScenarioResult,
    load_scenario,
    run_scenario,
)
from roboctl.experiments.sweep import Sweep, load_sweep
from roboctl.experiments.sweep_backends import SweepBackend
from roboctl.experiments.sweep_record import RunRecord
from roboctl.experiments.sweep_runner import SweepResult, run_sweep
from roboctl.experiments.sweep_summary import SweepSummary

__all__ = [
    "Advice",
    "Comparison",
    "Metrics",
    "RunRecord",
    "RunSummary",
    "Scenario",
    "ScenarioError",
    "ScenarioResult",
    "Sweep",
    "SweepBackend",
    "SweepResult",
    "SweepSummary",
    "TaskSummary",
    "ToolTracking",
    "advise",
    "compare",
    "compute_metrics",
    "load_scenario",
    "load_sweep",
    "run_scenario",
    "run_sweep",
    "summarize",
    "task_summary",
    "tool_tracking",
    "write_report",
]


def __getattr__(name: str) -> Any:
    if name == "write_report":
        from roboctl.experiments.report import write_report

        return write_report
    raise AttributeError(f"module 'roboctl.experiments' has no attribute {name!r}")
