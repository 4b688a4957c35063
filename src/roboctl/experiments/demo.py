"""``roboctl demo``: every registered law that fits the default Panda scenario, compared."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

from roboctl.experiments.advise import applicable_setups
from roboctl.experiments.compare import Comparison, compare
from roboctl.experiments.metrics import Metrics, summarize
from roboctl.experiments.registry import CONTROLLERS
from roboctl.experiments.scenario import Scenario
from roboctl.runtime.run_log import RunLog

#: The demo's joint-space motion: the default quintic on the realistic plant with noisy
#: 20-bit encoders and a Kalman velocity filter, and an unknown 1 kg payload at the tool.
JOINT_SETUP = {
    "duration": 4.0,
    "plant.payload_kg": 1.0,
    "sensors.encoder_counts": 2**20,
    "estimator.velocity": "kalman",
}
#: Free-space tool motion (a 5 cm circle) and the press task on a 5e4 N/m table.
LINE_SETUP = {"duration": 4.0, "reference.task": "circle"}
PRESS_SETUP = {"duration": 5.0, "reference.task": "press", "sensors.ft_noise_n": 0.2}
#: Laws that cannot press on a surface (they hold a pose without a force target) are left out
#: of the press comparison; the rest of the task-space laws run both tasks.
FREE_SPACE_ONLY = ("osc",)


class DemoResult(NamedTuple):
    """The demo's three comparisons and where the reports were written.

    Attributes:
        comparisons: ``joint``, ``free space`` and ``contact`` comparisons.
        report: Path of the combined ``report.html`` (every run).
        group_reports: Per comparison, its own ``report.html``, ranked by its metric.
    """

    comparisons: Mapping[str, Comparison]
    report: Path
    group_reports: Mapping[str, Path]


def run_demo(out_dir: str | Path = "roboctl-demo") -> DemoResult:
    """Compare every registered law on the default Panda setups and write the reports: one
    per comparison (with the run logs) and a combined page that links them."""
    from roboctl.experiments.report import write_report

    joint_laws = [name for name, entry in CONTROLLERS.items() if not entry.task_space]
    joint_laws = [name for name in joint_laws if not CONTROLLERS[name].needs_artifact]
    task_laws = [name for name, entry in CONTROLLERS.items() if entry.task_space]
    press_laws = [name for name in task_laws if name not in FREE_SPACE_ONLY]
    base = Scenario()
    free = base.with_overrides(LINE_SETUP)
    # Laws that regulate a contact force (they need the table's normal and a force target)
    # sit the free-space task out; the rest of the task-space laws run both tasks.
    free_laws = [name for name, _ in applicable_setups(free)[0] if name in task_laws]
    comparisons = {
        "joint": compare(base.with_overrides(JOINT_SETUP), joint_laws),
        "free space": compare(free, free_laws),
        "contact": compare(base.with_overrides(PRESS_SETUP), press_laws),
    }
    model = base.robot.description().build_model()
    runs: dict[str, RunLog] = {}
    metrics: dict[str, Metrics] = {}
    group_reports = {}
    for group, comparison in comparisons.items():
        group_runs = {entry.label: entry.log for entry in comparison.ranking}
        group_metrics = {name: summarize(log, model) for name, log in group_runs.items()}
        # One report per comparison, ranked by what matters there (joint error, tool error,
        # force error), with the logs; the combined page ranks each kind apart and links
        # the logs already written rather than writing them again.
        folder = Path(out_dir) / group.replace(" ", "_")
        group_reports[group] = write_report(
            folder,
            group_runs,
            model,
            title=f"roboctl demo, {group}: every law that fits, on the Panda",
            metrics=group_metrics,
        )
        for name, log in group_runs.items():
            runs[f"{name} ({group})"] = log
            metrics[f"{name} ({group})"] = group_metrics[name]
    report = write_report(
        out_dir,
        runs,
        model,
        title="roboctl demo: every law on the Panda",
        metrics=metrics,
        save_logs=False,
    )
    return DemoResult(comparisons, report, group_reports)
