"""Experiments: scenarios, the one Setup builder and the registry of names, metrics,
comparison and strategy selection, reports, sweeps.
"""

from typing import TYPE_CHECKING

from roboctl._lazy import lazy_exports

if TYPE_CHECKING:
    from roboctl.experiments.advise import Advice, advise
    from roboctl.experiments.compare import Comparison, compare
    from roboctl.experiments.metrics import (
        Metrics,
        RunKind,
        ToolTracking,
        ranking_metric,
        run_kind,
        summarize,
        tool_tracking,
    )
    from roboctl.experiments.report import write_report
    from roboctl.experiments.scenario import (
        Scenario,
        ScenarioError,
        ScenarioResult,
        load_scenario,
        run_scenario,
    )
    from roboctl.experiments.setup import Setup, SetupResult, build_plant, build_setup
    from roboctl.experiments.sweep import Sweep, load_sweep
    from roboctl.experiments.sweep_backends import SweepBackend
    from roboctl.experiments.sweep_record import RunRecord
    from roboctl.experiments.sweep_runner import SweepResult, run_sweep
    from roboctl.experiments.sweep_summary import SweepSummary

__all__ = [
    "Advice",
    "Comparison",
    "Metrics",
    "RunKind",
    "RunRecord",
    "Scenario",
    "ScenarioError",
    "ScenarioResult",
    "Setup",
    "SetupResult",
    "Sweep",
    "SweepBackend",
    "SweepResult",
    "SweepSummary",
    "ToolTracking",
    "advise",
    "build_plant",
    "build_setup",
    "compare",
    "load_scenario",
    "load_sweep",
    "ranking_metric",
    "run_kind",
    "run_scenario",
    "run_sweep",
    "summarize",
    "tool_tracking",
    "write_report",
]

lazy_exports(__name__, __file__)
