"""Control-strategy selection: from what is known about a setup to a measured recommendation.

The rules (the textbook's strategy-selection logic):

* interaction with the environment (a contact task) → impedance or hybrid force/position;
* free-space tool motion → operational space or Cartesian impedance;
* no usable model → model-free laws (PID, iterative learning);
* an uncertain model (unknown payload, mass error) → adaptive control;
* unmodelled disturbances → robust control (sliding mode, H∞);
* a known model → computed torque.

The rules only nominate candidates; every candidate then runs on the scenario and the
recommendation is the one that measured best (``roboctl.experiments.compare``).
"""

from __future__ import annotations

from typing import Any, NamedTuple

from roboctl.experiments.compare import Comparison, compare
from roboctl.experiments.scenario import ModelKnowledge, Scenario
from roboctl.experiments.task_motion import TaskKind


class Rule(NamedTuple):
    """A fired selection rule.

    Attributes:
        fact: The fact that fired it, in words.
        candidates: The laws it nominates.
    """

    fact: str
    candidates: tuple[str, ...]


class Advice(NamedTuple):
    """The outcome of ``roboctl advise``.

    Attributes:
        rules: The rules that fired, in order.
        comparison: The candidates' measured ranking.
    """

    rules: tuple[Rule, ...]
    comparison: Comparison

    @property
    def recommendation(self) -> str:
        """The best-measured candidate."""
        return self.comparison.best.controller

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: rules, ranked evidence and the recommendation."""
        return {
            "rules": [{"fact": r.fact, "candidates": list(r.candidates)} for r in self.rules],
            **self.comparison.to_dict(),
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
    if task is TaskKind.PRESS:
        return (Rule("the task involves contact", ("hybrid", "impedance", "cartesian_impedance")),)
    if isinstance(task, TaskKind):
        return (Rule("a free-space tool motion", ("osc", "cartesian_impedance")),)
    rules = []
    knowledge = model_knowledge(scenario)
    if knowledge is ModelKnowledge.NONE:
        rules.append(Rule("no usable model", ("pid", "ilc")))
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
    if scenario.facts.disturbances:
        rules.append(Rule("unmodelled disturbances", ("sliding_mode", "hinf")))
    return tuple(rules)


def advise(scenario: Scenario) -> Advice:
    """Nominate candidates by rule, run them all on ``scenario``, recommend the best."""
    rules = select_rules(scenario)
    candidates = list(dict.fromkeys(name for rule in rules for name in rule.candidates))
    if "ilc" in candidates and scenario.controller.trials < 2:
        scenario = scenario.with_overrides({"controller.trials": 10})
    return Advice(rules, compare(scenario, candidates))
