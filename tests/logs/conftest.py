"""Two real short runs, shared by the log-format tests: a press with an F/T sensor and task
references (panda), and a joint run without a sensor (planar2)."""

from __future__ import annotations

from typing import NamedTuple

import pytest

from roboctl.experiments.scenario import Scenario, run_scenario
from roboctl.models.builtin import robot_description
from roboctl.models.robot_model import RobotModel
from roboctl.runtime.run_log import RunLog


class Run(NamedTuple):
    log: RunLog
    model: RobotModel


def _run(overrides: dict[str, object]) -> Run:
    log = run_scenario(Scenario().with_overrides(overrides)).log
    return Run(log, robot_description(log.metadata["robot"]).build_model())


@pytest.fixture(scope="session")
def press_run() -> Run:
    """A 0.2 s press on the panda: F/T sensor, tool pose and orientation targets."""
    return _run({"duration": 0.2, "reference.task": "press"})


@pytest.fixture(scope="session")
def joint_run() -> Run:
    """A 0.2 s joint run on planar2: no sensor, no task reference."""
    return _run({"duration": 0.2, "robot": "planar2"})
