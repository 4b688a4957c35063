"""Compare control laws on one identical setup, and rank them by measurement."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

from roboctl.errors import RoboctlError
from roboctl.experiments.metrics import RunKind, ranking_metric, summarize
from roboctl.experiments.progress import Progress, SilentProgress
from roboctl.experiments.registry import CONTROLLERS
from roboctl.experiments.scenario import Scenario, ScenarioError, TaskKind
from roboctl.experiments.setup import Setup, build_setup
from roboctl.runtime.run_log import RunLog


class Entry(NamedTuple):
    """One law's run in a comparison.

    Attributes:
        controller: Registry name.
        metrics: Its flat metrics (the one vocabulary).
        log: Its run log (the last trial's, for a law that learns over trials).
        score: The ranking metric's value (lower is better).
        trials: Trials the law ran (1 unless it learns over trials: then the score is the
            last trial's, after ``trials − 1`` rehearsals of the same motion).
        gains: The gains it used, as scenario values.
    """

    controller: str
    metrics: dict[str, Any]
    log: RunLog
    score: float
    trials: int = 1
    gains: dict[str, Any] = {}  # noqa: RUF012 (NamedTuple default, never mutated)

    @property
    def label(self) -> str:
        """The name as rankings show it: a law that rehearsed says so."""
        return self.controller if self.trials == 1 else f"{self.controller} (trial {self.trials})"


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
        """JSON-ready summary: the metric and, per law in rank order, its metrics (a law that
        learns over trials carries ``learning_trials``)."""
        return {
            "metric": self.metric,
            "ranking": [
                {"controller": e.controller, "trials": e.trials, **e.metrics} for e in self.ranking
            ],
        }


def scenario_kind(scenario: Scenario) -> RunKind:
    """What kind of run the scenario is: joint motion, free-space tool motion, or contact."""
    task = scenario.reference.task
    if task is TaskKind.PRESS:
        return RunKind.CONTACT
    if isinstance(task, TaskKind):
        return RunKind.FREE_SPACE
    return RunKind.JOINT


def variant(scenario: Scenario, name: str) -> Scenario:
    """``scenario`` with law ``name``: the scenario's gains apply to its own law only (every
    other law runs with its defaults), and a law that learns over trials gets its trials."""
    data = scenario.to_dict()
    own = name == scenario.law
    controller = data["controller"]
    controller["name"] = name
    if not own:
        controller["gains"] = {}
        controller["policy"] = ""
    entry = CONTROLLERS[name]
    trials = scenario.controller.trials if scenario.controller.trials > 1 else entry.default_trials
    controller["trials"] = trials if entry.learns else 1
    return Scenario.from_dict(data)


def compare(
    scenario: Scenario,
    controllers: Sequence[str],
    *,
    progress: Progress | None = None,
    trust_policy_code: bool = False,
) -> Comparison:
    """Run each of ``controllers`` on ``scenario`` (same plant, reference, seed) and rank
    them by the run kind's metric (:func:`~roboctl.experiments.metrics.ranking_metric`).

    Every law's setup is built before any runs, so a law that does not fit fails at once.
    ``progress`` (by default silent) is told of each run as it begins: ``"running pid"``,
    one step per law. ``trust_policy_code`` is passed to
    :func:`~roboctl.experiments.setup.build_setup`.

    Raises:
        ScenarioError: Listing every law that does not fit the scenario, one per line.
    """
    if not controllers:
        raise ScenarioError(["compare needs at least one controller name"])
    setups: list[tuple[str, Setup]] = []
    problems: list[str] = []
    for name in controllers:
        try:
            setups.append(
                (name, build_setup(variant(scenario, name), trust_policy_code=trust_policy_code))
            )
        except ScenarioError as e:
            problems += [f"{name}: {p}" for p in e.problems]
        except RoboctlError as e:
            problems.append(f"{name}: {e}")
    if problems:
        raise ScenarioError(problems)
    metric = ranking_metric(scenario_kind(scenario))
    progress = progress or SilentProgress()
    progress.start(len(setups), "compare")
    try:
        entries = run_setups(setups, metric, progress=progress)
    finally:
        progress.done()
    return Comparison(scenario, metric, tuple(rank(entries)))


def run_setups(
    setups: Sequence[tuple[str, Setup]], metric: str, *, progress: Progress | None = None
) -> list[Entry]:
    """Run each setup and score it by ``metric`` (a missing metric scores ``inf``); each run
    is one ``progress.step("running <law>")`` (the caller starts and ends the batch)."""
    entries = []
    for name, setup in setups:
        if progress is not None:
            progress.step(f"running {name}")
        result = setup.run()
        metrics = summarize(result.log, setup.model).to_dict()
        score = float(metrics.get(metric, math.inf))
        entries.append(Entry(name, metrics, result.log, score, setup.trials, setup.gain_values()))
    return entries


def rank(entries: Sequence[Entry]) -> list[Entry]:
    """Best first (lowest score; NaN last)."""
    return sorted(entries, key=lambda e: (math.isnan(e.score), e.score))
