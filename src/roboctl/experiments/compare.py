"""Compare control laws on one identical setup, and rank them by measurement."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

from roboctl.experiments.scenario import Scenario, ScenarioError, run_scenario
from roboctl.experiments.task_motion import TaskKind
from roboctl.runtime.run_log import RunLog


class Entry(NamedTuple):
    """One law's run in a comparison.

    Attributes:
        controller: Registry name.
        metrics: Its flat metrics.
        log: Its run log.
        score: The ranking metric's value (lower is better).
    """

    controller: str
    metrics: dict[str, Any]
    log: RunLog
    score: float


class Comparison(NamedTuple):
    """Laws ranked on one scenario.

    Attributes:
        scenario: The shared setup (its controller field is overridden per entry).
        metric: The ranking metric (lower is better).
        ranking: Entries, best first.
    """

    scenario: Scenario
    metric: str
    ranking: tuple[Entry, ...]

    @property
    def best(self) -> Entry:
        """The best-ranked entry."""
        return self.ranking[0]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: the metric and, per law in rank order, its metrics."""
        return {
            "metric": self.metric,
            "ranking": [{"controller": e.controller, **e.metrics} for e in self.ranking],
        }


def ranking_metric(scenario: Scenario) -> str:
    """What "better" means for this scenario: force error for contact tasks, Cartesian error
    for free-space tasks, joint error for joint motion."""
    task = scenario.reference.task
    if task is TaskKind.PRESS:
        return "rms_force_error_n"
    if isinstance(task, TaskKind):
        return "rms_cartesian_error_mm"
    return "rms_joint_error_rad"


#: Learning trials a comparison gives iterative learning control when the scenario sets none.
LEARNING_TRIALS = 5


def _law_settings(scenario: Scenario, name: str) -> dict[str, Any]:
    """The overrides that put law ``name`` on ``scenario``: learning laws get their trials
    (the comparison then reports the last trial), the others a single run."""
    if name != "ilc":
        return {"controller.name": name, "controller.trials": 1}
    trials = scenario.controller.trials if scenario.controller.trials > 1 else LEARNING_TRIALS
    return {"controller.name": name, "controller.trials": trials}


def _without_gains(scenario: Scenario) -> Scenario:
    data = scenario.to_dict()
    data["controller"]["gains"] = {}
    return Scenario.from_dict(data)


def compare(scenario: Scenario, controllers: Sequence[str]) -> Comparison:
    """Run each of ``controllers`` on ``scenario`` (same plant, reference, seed) and rank.

    Gains in the scenario apply to its own controller only; every other law runs with its
    defaults.

    Raises:
        ScenarioError: If a law does not fit the scenario (e.g. a joint law on a task).
    """
    if not controllers:
        raise ScenarioError(["compare needs at least one controller name"])
    own = scenario.controller.name
    variants = [
        scenario.with_overrides(_law_settings(scenario, name))
        if name == own
        else _without_gains(scenario).with_overrides(_law_settings(scenario, name))
        for name in controllers
    ]
    metric = ranking_metric(scenario)
    entries = []
    for name, variant in zip(controllers, variants, strict=True):
        result = run_scenario(variant)
        score = float(result.metrics.get(metric, math.inf))  # type: ignore[arg-type]
        entries.append(Entry(name, dict(result.metrics), result.log, score))
    ranking = tuple(sorted(entries, key=lambda e: (math.isnan(e.score), e.score)))
    return Comparison(scenario, metric, ranking)
