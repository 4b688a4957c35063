"""One real comparison report, written once for the report tests (plain and browser)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

from roboctl.experiments.metrics import Metrics, summarize
from roboctl.experiments.report import write_report
from roboctl.experiments.scenario import Scenario, run_scenario
from roboctl.models import RobotModel, load_robot
from roboctl.runtime.run_log import RunLog

#: Force target [N] of the press run (the scenario's default).
PRESS_FORCE_N = 10.0


def run(**overrides: object) -> RunLog:
    """The log of the default scenario with ``overrides`` (dotted paths)."""
    return run_scenario(Scenario().with_overrides(overrides)).log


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
        "PD + gravity": run(**{"controller.name": "pd_gravity", "duration": 1.5}),
        "computed torque": run(**{"controller.name": "computed_torque", "duration": 1.5}),
        "hybrid press": run(
            **{
                "controller.name": "hybrid",
                "reference.task": "press",
                "duration": 2.0,
                "reference.force_n": PRESS_FORCE_N,
            }
        ),
    }
    metrics = {name: summarize(log, model) for name, log in runs.items()}
    out = tmp_path_factory.mktemp("report")
    path = write_report(out, runs, model, title="Panda <comparison>", metrics=metrics)
    return WrittenReport(path=path, runs=runs, metrics=metrics, model=model)
