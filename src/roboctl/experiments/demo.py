"""``roboctl demo``: every registered law that fits the default Panda scenario, compared."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

import numpy as np

from roboctl.controllers.registry import CONTROLLERS
from roboctl.experiments.compare import Comparison, compare
from roboctl.experiments.scenario import Scenario
from roboctl.experiments.task_motion import TaskKind
from roboctl.models.builtin import load_robot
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
#: Laws that need something trained first (a policy file) sit the demo out.
NEEDS_ARTIFACTS = ("policy",)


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
    """Compare every registered law on the default Panda setups and write the report."""
    from roboctl.experiments.metrics import compute_metrics
    from roboctl.experiments.report import write_report

    joint_laws = [
        name
        for name, entry in CONTROLLERS.items()
        if not entry.task_space and name not in NEEDS_ARTIFACTS
    ]
    task_laws = [name for name, entry in CONTROLLERS.items() if entry.task_space]
    press_laws = [name for name in task_laws if name not in FREE_SPACE_ONLY]
    base = Scenario()
    joint = base.with_overrides(JOINT_SETUP)
    free = base.with_overrides({**LINE_SETUP, "controller.name": task_laws[0]})
    press = base.with_overrides({**PRESS_SETUP, "controller.name": press_laws[0]})
    comparisons = {
        "joint": compare(joint, joint_laws),
        "free space": compare(free, task_laws),
        "contact": compare(press, press_laws),
    }
    model = load_robot(base.robot)
    runs: dict[str, RunLog] = {}
    metrics = {}
    group_reports = {}
    for group, comparison in comparisons.items():
        contact = group == "contact"
        group_runs, group_metrics = {}, {}
        for entry in comparison.ranking:
            group_runs[entry.controller] = entry.log
            group_metrics[entry.controller] = compute_metrics(
                entry.log,
                model,
                target_force=press.reference.force_n if contact else None,
                surface_normal=np.array([0.0, 0.0, 1.0]) if contact else None,
            )
        # One report per comparison, ranked by what matters there (joint error, tool error,
        # force error), and one combined report of every run.
        group_reports[group] = write_report(
            Path(out_dir) / group.replace(" ", "_"),
            group_runs,
            model,
            title=f"roboctl demo, {group}: every law that fits, on the Panda",
            metrics=group_metrics,
        )
        for name in group_runs:
            runs[f"{name} ({group})"] = group_runs[name]
            metrics[f"{name} ({group})"] = group_metrics[name]
    report = write_report(
        out_dir, runs, model, title="roboctl demo: every law on the Panda", metrics=metrics
    )
    return DemoResult(comparisons, report, group_reports)


def is_contact(scenario: Scenario) -> bool:
    """Whether the scenario's task touches a surface."""
    return scenario.reference.task is TaskKind.PRESS
