"""Control-strategy selection: from what is known about a setup to a measured recommendation.

The rules (the textbook's strategy-selection logic) say what theory expects to work:

* interaction with the environment (a contact task) → impedance or hybrid force/position;
* free-space tool motion → operational space or Cartesian impedance;
* no usable model → model-free laws (PID) — iterative learning control here runs on
  PD + gravity, so it needs the model too;
* an uncertain model (unknown payload, mass error) → adaptive control;
* unmodelled disturbances → robust control (sliding mode, H∞); at the tool of a task-space
  run, compliance (impedance, admittance);
* a known model → computed torque.

The rules only explain; the recommendation is measured: every registered law that applies to
the scenario runs on it (:func:`~roboctl.experiments.compare.compare`'s setups) and the best by
the task's own metric is recommended. Each law that does not apply is listed with the reason.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

from roboctl.capability import Capability
from roboctl.errors import RoboctlError
from roboctl.experiments.compare import Comparison, rank, run_setups, scenario_kind, variant
from roboctl.experiments.metrics import ranking_metric
from roboctl.experiments.progress import Progress, SilentProgress
from roboctl.experiments.registry import CONTROLLERS
from roboctl.experiments.scenario import ModelKnowledge, Scenario, ScenarioError, TaskKind
from roboctl.experiments.setup import Setup, build_setup


class Rule(NamedTuple):
    """A fired selection rule.

    Attributes:
        fact: The fact that fired it, in words.
        candidates: The laws it nominates.
    """

    fact: str
    candidates: tuple[str, ...]


class Skipped(NamedTuple):
    """A registered law that was not measured.

    Attributes:
        controller: Registry name.
        reason: Why, in one line.
    """

    controller: str
    reason: str


class Advice(NamedTuple):
    """The outcome of ``roboctl advise``.

    Attributes:
        rules: The rules that fired, in order.
        comparison: Every applicable law, measured and ranked by the task's metric.
        skipped: The laws that do not apply, each with its reason.
        tuning: With ``advise --tune``, how each measured law's gains were chosen (``tuned in
            N trials``, or why its defaults were kept); empty otherwise.
    """

    rules: tuple[Rule, ...]
    comparison: Comparison
    skipped: tuple[Skipped, ...] = ()
    tuning: tuple[Skipped, ...] = ()

    @property
    def recommendation(self) -> str:
        """The best-measured law."""
        return self.comparison.best.controller

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: rules, ranked evidence, skipped laws and the recommendation."""
        return {
            "rules": [{"fact": r.fact, "candidates": list(r.candidates)} for r in self.rules],
            **self.comparison.to_dict(),
            "skipped": [{"controller": s.controller, "reason": s.reason} for s in self.skipped],
            "tuning": {s.controller: s.reason for s in self.tuning},
            "recommendation": self.recommendation,
        }


def model_knowledge(scenario: Scenario) -> ModelKnowledge:
    """The declared model knowledge, or the inferred one: uncertain when the plant carries a
    payload or a mass error the controller does not know about."""
    declared = scenario.facts.model
    if declared is not ModelKnowledge.INFERRED:
        return declared
    perturbed = scenario.plant.payload_kg > 0 or scenario.plant.mass_scale != 1.0
    return ModelKnowledge.UNCERTAIN if perturbed else ModelKnowledge.KNOWN


def select_rules(scenario: Scenario) -> tuple[Rule, ...]:
    """The rules that fire for ``scenario`` (see the module docstring)."""
    task = scenario.reference.task
    disturbed = scenario.facts.disturbances
    if isinstance(task, TaskKind):
        if task is TaskKind.PRESS:
            rules = [
                Rule("the task involves contact", ("hybrid", "impedance", "cartesian_impedance"))
            ]
        else:
            rules = [Rule("a free-space tool motion", ("osc", "cartesian_impedance"))]
        if disturbed:
            # Compliance bounds the force a disturbance produces instead of fighting it.
            rules.append(Rule("unmodelled disturbances at the tool", ("impedance", "admittance")))
        return tuple(rules)
    rules = []
    knowledge = model_knowledge(scenario)
    if knowledge is ModelKnowledge.NONE:
        rules.append(Rule("no usable model", ("pid",)))
    elif knowledge is ModelKnowledge.UNCERTAIN:
        payload, scale = scenario.plant.payload_kg, scenario.plant.mass_scale
        rules.append(
            Rule(
                f"an uncertain model (payload {payload:g} kg, mass scale {scale:g})",
                ("adaptive", "computed_torque"),
            )
        )
    else:
        rules.append(Rule("a known model", ("computed_torque", "pd_gravity")))
    if disturbed:
        rules.append(Rule("unmodelled disturbances", ("sliding_mode", "hinf")))
    return tuple(rules)


def applicable_setups(scenario: Scenario) -> tuple[list[tuple[str, Setup]], list[Skipped]]:
    """A setup for every registered law that applies to ``scenario``, and the others with
    the reason each does not."""
    setups: list[tuple[str, Setup]] = []
    skipped: list[Skipped] = []
    no_model = model_knowledge(scenario) is ModelKnowledge.NONE
    task_run = isinstance(scenario.reference.task, TaskKind)
    for name, entry in CONTROLLERS.items():
        if entry.task_space != task_run:
            tracks = "a tool reference" if entry.task_space else "joints"
            run = "a task-space" if task_run else "a joint-space"
            skipped.append(Skipped(name, f"tracks {tracks}; this is {run} run"))
            continue
        if entry.needs_artifact and not (name == scenario.law and scenario.controller.policy):
            skipped.append(Skipped(name, "needs a trained policy (--policy DIR)"))
            continue
        try:
            setup = build_setup(variant(scenario, name))
        except ScenarioError as e:
            skipped.append(Skipped(name, "; ".join(e.problems)))
            continue
        except RoboctlError as e:
            skipped.append(Skipped(name, str(e).splitlines()[0]))
            continue
        if no_model and setup.controller.requires & Capability.MODEL:
            skipped.append(Skipped(name, "needs a rigid-body model (facts.model = 'none')"))
            continue
        setups.append((name, setup))
    return setups, skipped


class TuneBudget(NamedTuple):
    """How ``advise --tune`` tunes each law before ranking (the same budget for every law: a
    fair comparison between laws needs each tuned equally).

    Attributes:
        out_dir: Folder of the studies, one sub-folder per law (``<out_dir>/<law>``).
        trials: Trials per law.
        seed: Seed of every study.
        constraints: Constraints every law must meet (``METRIC<=BOUND``), as ``roboctl tune``
            takes them.
        resume: Continue studies already in ``out_dir``.
    """

    out_dir: Path
    trials: int = 20
    seed: int = 0
    constraints: tuple[str, ...] = ()
    resume: bool = False


def advise(
    scenario: Scenario, *, progress: Progress | None = None, tune: TuneBudget | None = None
) -> Advice:
    """Measure every law that applies to ``scenario`` and recommend the best, with the rules
    that explain the choice and the laws left out; ``progress`` (by default silent) is told
    of each run as it begins (``"running pid"``).

    With ``tune``, each law is first tuned on the scenario (nominal plant) for the ranking
    metric under the budget's constraints (:mod:`roboctl.experiments.tune`), and ranked by
    its tuned gains; a law whose study fails (no numeric gains, no feasible trial) is ranked
    with its defaults, and :attr:`Advice.tuning` says so.

    Raises:
        ScenarioError: If no registered law applies, or for a bad tuning constraint.
    """
    setups, skipped = applicable_setups(scenario)
    tuning: list[Skipped] = []
    if tune is not None and setups:
        setups, tuning = _tuned_setups(scenario, setups, tune, progress or SilentProgress())
    if not setups:
        raise ScenarioError(
            ["no registered law applies to this scenario: " + "; ".join(
                f"{s.controller}: {s.reason}" for s in skipped
            )]
        )  # fmt: skip
    metric = ranking_metric(scenario_kind(scenario))
    progress = progress or SilentProgress()
    progress.start(len(setups), "advise")
    try:
        entries = run_setups(setups, metric, progress=progress)
    finally:
        progress.done()
    comparison = Comparison(scenario, metric, tuple(rank(entries)))
    return Advice(select_rules(scenario), comparison, tuple(skipped), tuple(tuning))


def _tuned_setups(
    scenario: Scenario, setups: list[tuple[str, Setup]], budget: TuneBudget, progress: Progress
) -> tuple[list[tuple[str, Setup]], list[Skipped]]:
    """Each law's setup with its tuned gains (or its defaults, with the reason)."""
    from roboctl.experiments.tune import TuneInfeasible
    from roboctl.experiments.tune import tune as run_study
    from roboctl.experiments.tune_command import build_spec

    metric = ranking_metric(scenario_kind(scenario))
    tuned: list[tuple[str, Setup]] = []
    notes: list[Skipped] = []
    progress.start(len(setups), "tune")
    try:
        for name, setup in setups:
            progress.step(f"tuning {name}")
            law_scenario = variant(scenario, name)
            try:
                spec = build_spec(
                    law_scenario,
                    objective=metric,
                    constraints=budget.constraints,
                    seed=budget.seed,
                )
            except ScenarioError as e:
                if any(p.startswith("tune.constraints") for p in e.problems):
                    raise  # the user's constraint, wrong for every law alike
                notes.append(Skipped(name, f"defaults kept: {e.problems[0]}"))
                tuned.append((name, setup))
                continue
            try:
                result = run_study(
                    spec,
                    out_dir=Path(budget.out_dir) / name,
                    trials=budget.trials,
                    resume=budget.resume,
                )
            except TuneInfeasible as e:
                notes.append(Skipped(name, f"defaults kept: {str(e).splitlines()[0]}"))
                tuned.append((name, setup))
                continue
            assert result.best is not None  # tune raises TuneInfeasible otherwise
            gains = {f"controller.gains.{k}": v for k, v in result.best.gains.items()}
            tuned.append((name, build_setup(law_scenario.with_overrides(gains))))
            notes.append(Skipped(name, f"tuned in {len(result.trials)} trials"))
    finally:
        progress.done()
    return tuned, notes
