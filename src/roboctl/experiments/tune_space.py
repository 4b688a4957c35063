"""The gain search space of ``roboctl tune``: which gain fields vary, over which range.

The space comes from the law's own gain set (the frozen dataclass its registry entry builds,
with its defaults for the scenario's robot), so every name is a field the law validates:

* **By default** every numeric field whose default is not all zero is searched as a factor on
  its default, ``field = f × default`` with ``f`` log-uniform in ``[1/span, span]``
  (``span`` = :data:`DEFAULT_SPAN`). A factor keeps a per-joint or per-axis profile (the
  inertia scaling of PID, the shape of a damping matrix) and gains are multiplicative: a
  decade above and below matters as much as the step from 100 to 110. The trial parameter is
  named ``"kp/default"``.
* **User bounds** ``kp=10:1000`` search the field as one value for every joint (axis), in the
  field's own unit, log-uniform for a positive lower bound and uniform from 0. The trial
  parameter is named ``"kp"``.

Bounds are checked against the gain set before anything runs: a range's two ends must build
(the gain set's ``__post_init__`` accepts them), so an unknown field, an empty or reversed
range, a negative bound or one the law rejects is a one-line error.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

from roboctl.errors import InvalidGains, UnknownName
from roboctl.experiments.registry import GainValue, gain_values, with_overrides
from roboctl.experiments.scenario import ScenarioError

#: A default range spans this factor below and above the default gain [×].
DEFAULT_SPAN = 10.0
#: Suffix of a trial parameter that is a factor on the field's default.
FACTOR_SUFFIX = "/default"


class GainParameter(NamedTuple):
    """One searched gain field.

    Attributes:
        field: Field of the law's gain set (``kp``, ``stiffness``, ...).
        low: Lower bound: the factor on the default, or the value in the field's unit.
        high: Upper bound, ``> low``.
        log: Sample log-uniformly (multiplicative); else uniformly.
        default: The law's default value of the field (scenario form: number, per-joint list
            or matrix); ``None`` for a field searched in absolute units.
    """

    field: str
    low: float
    high: float
    log: bool
    default: GainValue | None = None

    @property
    def relative(self) -> bool:
        """Whether the parameter is a factor on the default rather than a value."""
        return self.default is not None

    @property
    def name(self) -> str:
        """The trial parameter's name: the field, or ``field/default`` for a factor."""
        return self.field + FACTOR_SUFFIX if self.relative else self.field

    def gain(self, value: float) -> GainValue:
        """The scenario gain value for the trial parameter ``value``."""
        if self.default is None:
            return float(value)
        scaled = (np.asarray(self.default, dtype=float) * value).tolist()
        return float(scaled) if isinstance(scaled, float) else scaled

    def to_dict(self) -> dict[str, Any]:
        """Plain data for the study's manifest."""
        return {
            "field": self.field,
            "low": self.low,
            "high": self.high,
            "log": self.log,
            "default": self.default,
        }


@dataclasses.dataclass(frozen=True, kw_only=True)
class GainSpace:
    """The searched fields of one law, and its default gains.

    Attributes:
        law: Registry name of the law.
        parameters: The searched fields, in the gain set's field order.
        defaults: Every numeric field's default (scenario form), tuned or not.
        fixed: Gain overrides every trial keeps (the scenario's own ``controller.gains``
            minus the searched fields).
    """

    law: str
    parameters: tuple[GainParameter, ...]
    defaults: Mapping[str, GainValue]
    fixed: Mapping[str, GainValue] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.parameters:
            raise ScenarioError(
                [
                    f"tune.ranges: {self.law!r} has no gain to search (every default is zero "
                    "or fixed); give a range such as --range kp=10:1000"
                ]
            )

    def gains(self, params: Mapping[str, float]) -> dict[str, GainValue]:
        """The scenario gains (``controller.gains``) of one trial's parameter values."""
        gains = dict(self.fixed)
        for p in self.parameters:
            gains[p.field] = p.gain(params[p.name])
        return gains

    def default_params(self) -> dict[str, float]:
        """The trial parameters of the law's defaults: factor 1 on every relative field;
        absolute fields are left to the sampler (a per-joint default has no one value)."""
        return {p.name: 1.0 for p in self.parameters if p.relative}

    def to_dict(self) -> dict[str, Any]:
        """Plain data for the study's manifest."""
        return {
            "law": self.law,
            "parameters": [p.to_dict() for p in self.parameters],
            "fixed": dict(self.fixed),
        }


def parse_range(text: str) -> tuple[str, tuple[float, float]]:
    """Read a ``--range`` flag, ``FIELD=LOW:HIGH`` (e.g. ``kp=10:1000``).

    Raises:
        ScenarioError: One line, for text not of that form or bounds that are not numbers.
    """
    name, sep, bounds = text.partition("=")
    low_text, colon, high_text = bounds.partition(":")
    if not sep or not colon or not name.strip():
        raise ScenarioError(
            [f"tune.ranges: expected FIELD=LOW:HIGH such as kp=10:1000, got {text!r}"]
        )
    try:
        return name.strip(), (float(low_text), float(high_text))
    except ValueError:
        raise ScenarioError(
            [f"tune.ranges.{name.strip()}: bounds must be numbers such as kp=10:1000, got {text!r}"]
        ) from None


def gain_space(
    law: str,
    gains: object,
    *,
    ranges: Mapping[str, Sequence[float]] | None = None,
    fields: Sequence[str] | None = None,
    fixed: Mapping[str, GainValue] | None = None,
    span: float = DEFAULT_SPAN,
) -> GainSpace:
    """The search space of ``law`` around its gain set ``gains`` (see the module docstring).

    Args:
        law: Registry name of the law.
        gains: The gain set the scenario's law runs with (``Setup.gains``: the law's defaults
            for this robot, rate and task axes, with the scenario's overrides applied).
        ranges: Field -> ``(low, high)`` in the field's unit, searched as one value for every
            joint; these fields are searched even if ``fields`` leaves them out.
        fields: Fields to search as factors on their defaults; ``None``: every numeric field
            with a non-zero default that has no range and is not in ``fixed``.
        fixed: Gain overrides the scenario sets (``controller.gains``): kept, not searched,
            unless they have a range.
        span: Factor range of the default search, ``[1/span, span]``, > 1.

    Raises:
        ScenarioError: One line per problem: an unknown field (the known ones listed), an
            empty, reversed, non-finite or negative range, a bound the gain set rejects.
    """
    ranges = dict(ranges or {})
    fixed = dict(fixed or {})
    if not (math.isfinite(span) and span > 1.0):
        raise ScenarioError([f"tune.span: must be a finite factor > 1, got {span!r}"])
    defaults = gain_values(gains)
    if not defaults:
        raise ScenarioError([f"controller.name: {law!r} has no numeric gains to tune"])
    known = list(defaults)
    problems: list[str] = []
    for name in [*ranges, *(fields or ())]:
        if name not in defaults:
            close = difflib.get_close_matches(name, known, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            unknown = UnknownName(f"gain of {law!r}", name, known)
            problems.append(f"tune.ranges.{name}: {hint}{unknown}")
    if problems:
        raise ScenarioError(problems)
    parameters: list[GainParameter] = []
    chosen = fields if fields is not None else [n for n in known if n not in fixed]
    for name in known:
        if name in ranges:
            parameters.append(_absolute(name, ranges[name], problems))
        elif name in chosen:
            if not np.any(np.asarray(defaults[name], dtype=float)):
                if fields is not None:
                    problems.append(
                        f"tune.ranges.{name}: its default is zero, so a factor cannot search "
                        f"it; give a range such as {name}=0:10"
                    )
                continue
            parameters.append(GainParameter(name, 1.0 / span, span, True, defaults[name]))
    if problems:
        raise ScenarioError(problems)
    space = GainSpace(
        law=law,
        parameters=tuple(parameters),
        defaults=defaults,
        fixed={k: v for k, v in fixed.items() if k not in {p.field for p in parameters}},
    )
    _check_ends(space, gains)
    return space


def _absolute(name: str, bounds: Sequence[float], problems: list[str]) -> GainParameter:
    where = f"tune.ranges.{name}"
    try:
        low, high = (float(b) for b in bounds)
    except (TypeError, ValueError):
        problems.append(f"{where}: expected two numbers [low, high], got {bounds!r}")
        return GainParameter(name, 1.0, 2.0, True)
    if not (math.isfinite(low) and math.isfinite(high)):
        problems.append(f"{where}: bounds must be finite, got {low:g}:{high:g}")
    elif low < 0:
        problems.append(f"{where}: gains are non-negative; got a lower bound {low:g}")
    elif not low < high:
        problems.append(
            f"{where}: the range {low:g}:{high:g} is empty; give LOW < HIGH such as "
            f"{name}={low or 1:g}:{10 * (low or 1):g}"
        )
    # Log-uniform where the range allows it: gains act multiplicatively.
    return GainParameter(name, low, high, low > 0)


def _check_ends(space: GainSpace, gains: object) -> None:
    """Validate the gain set at each parameter's two ends (the others as they are): the gain
    dataclass's own ``__post_init__`` judges, through the registry's override path."""
    problems: list[str] = []
    for p in space.parameters:
        for end in (p.low, p.high):
            try:
                with_overrides(gains, {p.field: p.gain(end)})
            except InvalidGains as e:
                problems.append(
                    f"tune.ranges.{p.field}: the gain set rejects the end {end:g} of the range "
                    f"({str(e).splitlines()[0]}); narrow the range"
                )
                break
    if problems:
        raise ScenarioError(problems)
