"""Objectives and hard constraints of ``roboctl tune``, over the one metrics vocabulary.

An objective is one metric name, or two or more separated by commas for a Pareto front
(``rms_tool_position_error_mm,rms_torque_nm``); every objective is minimised (every metric of
:class:`~roboctl.experiments.metrics.Metrics` that makes sense to optimise is "lower is
better"). A constraint is ``METRIC <= BOUND`` or ``METRIC >= BOUND`` with ``BOUND`` a number,
``limit`` or ``FACTOR*limit``: ``limit`` is the robot's own limit for that metric. For the
peak torque it is each joint's own: ``max_abs_torque_nm<=0.8*limit`` keeps every joint below
80 % of its torque limit (it is judged as ``max_torque_limit_fraction<=0.8``). For the other
torque metrics (RMS, rates) it is the smallest joint limit [N·m, N·m/s], which is
conservative for the stronger joints.

Over Monte-Carlo draws an objective takes the study's statistic (:class:`Statistic`), and a
constraint always its worst draw: a hard limit must hold on every plant the tuning saw.

A metric a run does not report counts as ``+inf``: the only metric that goes missing on
runs it applies to is the settling time of a run that never settles (JSON has no infinity),
and that is indeed as bad as it gets. Whether a metric applies at all is checked on the
study's first run (:func:`check_applicable`), before the search.
"""

from __future__ import annotations

import difflib
import enum
import math
import re
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

from roboctl.errors import UnknownName
from roboctl.experiments.metrics import METRIC_LABELS
from roboctl.experiments.scenario import ScenarioError
from roboctl.experiments.sweep_record import WALL_CLOCK_METRIC_PREFIXES
from roboctl.models.robot_model import RobotModel

#: Metrics whose ``limit`` bound is judged joint by joint: the metric it becomes (a fraction
#: of each joint's own limit).
PER_JOINT_LIMITED = {"max_abs_torque_nm": "max_torque_limit_fraction"}
#: Metrics whose bound ``limit`` means the robot's smallest joint limit, and which limit.
LIMITED_METRICS = {
    "max_abs_torque_nm": "torque_max",
    "rms_torque_nm": "torque_max",
    "max_torque_rate_nm_s": "torque_rate_max",
    "rms_torque_rate_nm_s": "torque_rate_max",
}
#: Metrics that cannot be negative (all of the vocabulary but none here yet is signed).
_NON_NEGATIVE = frozenset(METRIC_LABELS)
#: A metric missing from a run that reports the key beside it is infinite, not inapplicable.
_INFINITE_WHEN_MISSING = {"settling_time_s": "overshoot_percent"}
_NOT_OBJECTIVES = frozenset({"compute_exceeds_period", "steps", "duration_s", "learning_trials"})
_CONSTRAINT = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(<=|>=)\s*(.+?)\s*$")
_BOUND = re.compile(r"^(?:([0-9.eE+-]+)\s*\*\s*)?limit$|^([0-9.eE+-]+)$")


class Statistic(enum.Enum):
    """How an objective is summarised over Monte-Carlo draws.

    Members:
        MEAN: The mean over draws.
        P90: The 90th percentile (an order statistic: the value of some draw).
        WORST: The largest value (worst case).
    """

    MEAN = "mean"
    P90 = "p90"
    WORST = "worst"

    def of(self, values: Sequence[float]) -> float:
        """The statistic of ``values`` (``inf`` entries allowed; empty -> ``inf``)."""
        if not len(values):
            return math.inf
        array = np.asarray(values, dtype=float)
        if self is Statistic.MEAN:
            return float(np.mean(array))
        if self is Statistic.P90:
            return float(np.quantile(array, 0.9, method="inverted_cdf"))
        return float(np.max(array))


class Constraint(NamedTuple):
    """A hard limit on one metric, over every draw.

    Attributes:
        metric: Metric name.
        upper: ``metric <= bound`` if true, else ``metric >= bound``.
        bound: The bound in the metric's unit (``limit`` resolved).
        text: The constraint as written, for messages.
    """

    metric: str
    upper: bool
    bound: float
    text: str

    def violation(self, value: float) -> float:
        """How far ``value`` is beyond the bound, relative to it (0 when met; > 0 when not;
        ``inf`` for an infinite value). Relative, so constraints of different units add."""
        excess = value - self.bound if self.upper else self.bound - value
        if excess <= 0:
            return 0.0
        return excess / max(abs(self.bound), 1e-12)


class Objective(NamedTuple):
    """What a study minimises and the limits it must respect.

    Attributes:
        metrics: The objective metrics (two or more: a Pareto front).
        constraints: Hard limits.
        statistic: How each objective is summarised over draws.
    """

    metrics: tuple[str, ...]
    constraints: tuple[Constraint, ...] = ()
    statistic: Statistic = Statistic.MEAN

    @property
    def multi(self) -> bool:
        """Whether the study has several objectives (a Pareto front, no single best)."""
        return len(self.metrics) > 1

    def values(self, runs: Sequence[Mapping[str, Any]]) -> tuple[float, ...]:
        """The objective values (the statistic over the runs' metrics)."""
        return tuple(self.statistic.of([metric_value(r, m) for r in runs]) for m in self.metrics)

    def worst(self, runs: Sequence[Mapping[str, Any]]) -> tuple[float, ...]:
        """Each constraint's metric on its worst run (largest for ``<=``, smallest for ``>=``)."""
        worst = []
        for c in self.constraints:
            values = [metric_value(r, c.metric) for r in runs]
            worst.append(max(values) if c.upper else min(values))
        return tuple(worst)

    def violations(self, runs: Sequence[Mapping[str, Any]]) -> tuple[float, ...]:
        """Each constraint's relative violation on its worst run (0 when met)."""
        return tuple(
            c.violation(v) for c, v in zip(self.constraints, self.worst(runs), strict=True)
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data for the study's manifest."""
        return {
            "metrics": list(self.metrics),
            "constraints": [[c.metric, c.upper, c.bound, c.text] for c in self.constraints],
            "statistic": self.statistic.value,
        }


def metric_value(metrics: Mapping[str, Any], name: str) -> float:
    """A run's metric as a float; ``inf`` when the run does not report it (see the module
    docstring)."""
    value = metrics.get(name)
    if value is None or isinstance(value, bool):
        return math.inf
    return float(value)


def parse_objective(
    objective: str | Sequence[str],
    constraints: Sequence[str] = (),
    *,
    statistic: str | Statistic = Statistic.MEAN,
    model: RobotModel | None = None,
) -> Objective:
    """Read ``--objective`` (``a`` or ``a,b``), ``--constraint`` flags and ``--statistic``.

    Args:
        objective: Metric names, comma-separated or as a sequence.
        constraints: ``METRIC<=BOUND`` / ``METRIC>=BOUND`` texts.
        statistic: ``mean``, ``p90`` or ``worst``.
        model: The robot model, to resolve ``limit`` (needed only if a bound uses it).

    Raises:
        ScenarioError: One line per problem: an unknown metric (with a did-you-mean), a
            wall-clock metric, a malformed constraint, ``limit`` on a metric without one, a
            bound no run can meet (a negative upper bound on a non-negative metric).
    """
    names = objective.split(",") if isinstance(objective, str) else list(objective)
    names = [n.strip() for n in names if n.strip()]
    problems: list[str] = []
    if not names:
        problems.append("tune.objective: name at least one metric, e.g. rms_joint_error_rad")
    for name in names:
        problem = _metric_problem(name, "tune.objective")
        if problem is None and name in _NOT_OBJECTIVES:
            problem = f"tune.objective: {name!r} describes the run, it is not a figure of merit"
        if problem:
            problems.append(problem)
    if len(set(names)) != len(names):
        problems.append(f"tune.objective: a metric is named twice in {','.join(names)!r}")
    try:
        chosen = statistic if isinstance(statistic, Statistic) else Statistic(statistic)
    except ValueError:
        known = ", ".join(s.value for s in Statistic)
        problems.append(f"tune.statistic: unknown statistic {statistic!r} (known: {known})")
        chosen = Statistic.MEAN
    parsed = [_constraint(text, model, problems) for text in constraints]
    if problems:
        raise ScenarioError(problems)
    return Objective(tuple(names), tuple(c for c in parsed if c is not None), chosen)


def check_applicable(objective: Objective, metrics: Mapping[str, Any], kind: str) -> None:
    """ScenarioError unless every metric of ``objective`` applies to runs like ``metrics``
    (the study's first run), before the search spends its budget.

    Args:
        objective: The parsed objective.
        metrics: One run's metrics.
        kind: The run's kind in words (``joint``, ``free space``, ``contact``), for messages.
    """
    problems = []
    wanted = [("tune.objective", m) for m in objective.metrics]
    wanted += [("tune.constraints", c.metric) for c in objective.constraints]
    for where, name in wanted:
        sibling = _INFINITE_WHEN_MISSING.get(name)
        if name in metrics or (sibling is not None and sibling in metrics):
            continue
        reported = ", ".join(m for m in metrics if m in METRIC_LABELS and m not in _NOT_OBJECTIVES)
        problems.append(
            f"{where}: {name!r} does not apply to a {kind} run; pick one it reports: {reported}"
        )
    if problems:
        raise ScenarioError(problems)


def _metric_problem(name: str, where: str) -> str | None:
    if name not in METRIC_LABELS:
        close = difflib.get_close_matches(name, METRIC_LABELS, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        return f"{where}: {hint}{UnknownName('metric', name, METRIC_LABELS)}"
    if name.startswith(WALL_CLOCK_METRIC_PREFIXES):
        return (
            f"{where}: {name!r} is measured on the wall clock (it changes with the machine's "
            "load); tune a metric of the run itself"
        )
    return None


def _constraint(text: str, model: RobotModel | None, problems: list[str]) -> Constraint | None:
    match = _CONSTRAINT.match(text)
    if match is None:
        problems.append(
            f"tune.constraints: expected METRIC<=BOUND or METRIC>=BOUND such as "
            f"'max_abs_torque_nm<=0.8*limit', got {text!r}"
        )
        return None
    name, op, bound_text = match.groups()
    problem = _metric_problem(name, "tune.constraints")
    if problem:
        problems.append(problem)
        return None
    bound_match = _BOUND.match(bound_text.replace(" ", ""))
    if bound_match is None:
        problems.append(
            f"tune.constraints: {text!r}: the bound must be a number, 'limit' or "
            f"'FACTOR*limit', got {bound_text!r}"
        )
        return None
    factor_text, number_text = bound_match.groups()
    try:
        if number_text is not None:
            bound = float(number_text)
        elif name in PER_JOINT_LIMITED:
            factor = float(factor_text) if factor_text else 1.0
            if math.isnan(_limit(name, model, text, problems)):  # no finite limit at all
                return None
            name, bound = PER_JOINT_LIMITED[name], factor
        else:
            factor = float(factor_text) if factor_text else 1.0
            bound = factor * _limit(name, model, text, problems)
            if math.isnan(bound):  # no limit for this metric: already a problem
                return None
    except ValueError:
        problems.append(f"tune.constraints: {text!r}: {bound_text!r} is not a number")
        return None
    if not math.isfinite(bound):
        problems.append(f"tune.constraints: {text!r}: the bound must be finite")
        return None
    upper = op == "<="
    if upper and bound < 0 and name in _NON_NEGATIVE:
        problems.append(
            f"tune.constraints: {text!r} can never be met: {name} is never negative; give a "
            "bound >= 0"
        )
        return None
    return Constraint(name, upper, bound, text.strip())


def _limit(name: str, model: RobotModel | None, text: str, problems: list[str]) -> float:
    attribute = LIMITED_METRICS.get(name)
    if attribute is None:
        problems.append(
            f"tune.constraints: {text!r}: {name} has no robot limit; 'limit' works with "
            f"{', '.join(LIMITED_METRICS)}; give a number instead"
        )
        return math.nan
    if model is None:
        raise ValueError("a bound with 'limit' needs the robot model")  # a caller's bug
    limit = float(np.min(getattr(model.limits, attribute)))
    if not math.isfinite(limit):
        problems.append(
            f"tune.constraints: {text!r}: robot {model.name!r} publishes no finite "
            f"{attribute} limit; give a number instead"
        )
        return math.nan
    return limit
