"""One real comparison report, written once for the report tests (plain and browser)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from roboctl.experiments.joint_motion import JointMotionRun
from roboctl.experiments.metrics import Metrics, compute_metrics
from roboctl.experiments.report import write_report
from roboctl.experiments.task_motion import TaskKind, TaskMotionRun
from roboctl.models import RobotModel, load_robot
from roboctl.runtime.run_log import RunLog

#: Force target [N] of the press run (TaskMotionRun's default).
PRESS_FORCE_N = 10.0


@dataclass(frozen=True)
class WrittenReport:
    """A report on disk and what went into it."""

    path: Path
    runs: dict[str, RunLog]
    metrics: dict[str, Metrics]
    model: RobotModel


@pytest.fixture(scope="session")
def comparison_report(tmp_path_factory: pytest.TempPathFactory) -> WrittenReport:
    """Two joint-space runs and one press run on the Panda: every kind of plot appears."""
    model = load_robot("panda")
    runs = {
        "PD + gravity": JointMotionRun(controller="pd_gravity", duration=1.5).run(),
        "computed torque": JointMotionRun(controller="computed_torque", duration=1.5).run(),
        "hybrid press": TaskMotionRun(
            controller="hybrid", task=TaskKind.PRESS, duration=2.0, force_n=PRESS_FORCE_N
        ).run()[0],
    }
    metrics = {name: compute_metrics(log, model) for name, log in runs.items()}
    metrics["hybrid press"] = compute_metrics(
        runs["hybrid press"],
        model,
        target_force=PRESS_FORCE_N,
        surface_normal=np.array([0.0, 0.0, 1.0]),
    )
    out = tmp_path_factory.mktemp("report")
    path = write_report(out, runs, model, title="Panda <comparison>", metrics=metrics)
    return WrittenReport(path=path, runs=runs, metrics=metrics, model=model)
