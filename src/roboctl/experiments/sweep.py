"""Sweep files: one base scenario and the axes that vary it (grids, Monte-Carlo draws, seeds).

Example (``robustness.toml``)::

    base = "pd_gravity.toml"          # relative to this file; or an inline [scenario] table
    seeds = 3                         # replicates: the scenario's seed = 0, 1, 2

    [grid]                            # every combination of these lists
    "controller.name" = ["pd_gravity", "computed_torque"]
    "plant.mass_scale" = [0.7, 1.0, 1.3]

    [random]                          # `draws` joint draws of these distributions
    draws = 20
    generator_seed = 0                # seed of the numpy generator (default 0)
    "plant.payload_kg" = { uniform = [0, 3] }
    "sensors.encoder_noise_rad" = { normal = [1e-4, 2e-5] }

The sweep is the product grid × draws × seeds (2 · 3 · 20 · 3 = 360 runs here), expanded in
that order. The same draws are used at every grid point (common random numbers), so
controllers are compared on identical perturbations. Every expanded point is validated with
:meth:`Scenario.with_overrides` before anything runs; problems are one line each, naming the
field, and unknown keys are errors.
"""

from __future__ import annotations

import difflib
import itertools
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from roboctl.experiments.scenario import Scenario, ScenarioError, load_scenario
from roboctl.experiments.sweep_distribution import Distribution
from roboctl.experiments.sweep_point import SweepPoint, run_id

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

#: At most this many problems are listed (a bad distribution can break hundreds of draws).
MAX_PROBLEMS = 10

_TOP_KEYS = ("base", "scenario", "seeds", "grid", "random")
_RANDOM_SETTINGS = ("draws", "generator_seed")


@dataclass(frozen=True, kw_only=True)
class Sweep:
    """A validated sweep definition (see the module docstring).

    Attributes:
        base: The scenario every point starts from.
        grid: Dotted scenario path -> the values to try (all combinations are run).
        random: Dotted scenario path -> the distribution it is drawn from.
        draws: Number of joint draws of ``random`` (0 when ``random`` is empty).
        generator_seed: Seed of the numpy generator the draws come from.
        seeds: Replicates per point, with the scenario's ``seed`` set to ``0 .. seeds-1``;
            None keeps the base scenario's seed.

    Raises:
        ScenarioError: At construction, for inconsistent axes; on first use of
            :attr:`points`, for any point that is not a valid scenario.
    """

    base: Scenario
    grid: Mapping[str, Sequence[Any]] = field(default_factory=dict)
    random: Mapping[str, Distribution] = field(default_factory=dict)
    draws: int = 0
    generator_seed: int = 0
    seeds: int | None = None

    def __post_init__(self) -> None:
        # Own copies, so that a caller's later edit of its dict cannot change the sweep.
        object.__setattr__(self, "grid", {k: tuple(v) for k, v in self.grid.items()})
        object.__setattr__(self, "random", dict(self.random))
        problems = [f"grid.{p!r}: needs at least one value" for p, v in self.grid.items() if not v]
        if self.random and self.draws < 1:
            problems.append(f"random.draws: must be a positive integer, got {self.draws}")
        if not self.random and self.draws:
            problems.append("random.draws: there are no distributions to draw from in [random]")
        if self.seeds is not None and self.seeds < 1:
            problems.append(f"seeds: must be a positive integer, got {self.seeds}")
        for path in sorted(set(self.grid) & set(self.random)):
            problems.append(f"random.{path!r}: also in [grid]; vary a field in one axis only")
        if self.seeds is not None and "seed" in {*self.grid, *self.random}:
            problems.append("seeds: the 'seed' field is also an axis; drop one of them")
        if problems:
            raise ScenarioError(problems)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, root: str | Path = ".") -> Sweep:
        """Build a sweep from parsed TOML and validate every point.

        Args:
            data: The sweep file's contents.
            root: Folder that a ``base = "..."`` path is relative to (the sweep file's).

        Raises:
            ScenarioError: Listing the problems, one per line, each naming its field.
        """
        problems = [_unknown(key, _TOP_KEYS) for key in data if key not in _TOP_KEYS]
        base = _base(data, Path(root), problems)
        seeds = _integer(data, "seeds", "seeds", None, problems)
        grid: dict[str, list[Any]] = {}
        for path, values in _table(data, "grid", problems).items():
            if not isinstance(values, list):
                problems.append(f"grid.{path!r}: expected a list of values, got {values!r}")
            else:
                grid[path] = values
        random_table = _table(data, "random", problems)
        draws = _integer(random_table, "draws", "random.draws", 0, problems)
        generator_seed = _integer(
            random_table, "generator_seed", "random.generator_seed", 0, problems
        )
        random: dict[str, Distribution] = {}
        for path, spec in random_table.items():
            if path in _RANDOM_SETTINGS:
                continue
            distribution, found = Distribution.parse(spec, f"random.{path!r}")
            problems += found
            if distribution is not None:
                random[path] = distribution
        if problems or base is None:
            raise ScenarioError(_capped(problems))
        sweep = cls(
            base=base,
            grid=grid,
            random=random,
            draws=draws or 0,
            generator_seed=generator_seed or 0,
            seeds=seeds,
        )
        sweep.points  # noqa: B018 - validates every point now, before anything runs
        return sweep

    @cached_property
    def points(self) -> tuple[SweepPoint, ...]:
        """Every run of the sweep, validated, in expansion order (grid, draws, seeds).

        Raises:
            ScenarioError: For any axis value or point that is not a valid scenario.
        """
        self._check_axes()
        paths = list(self.grid)
        rng = np.random.default_rng(self.generator_seed)
        # Draw-major, one scalar at a time: growing `draws` keeps the earlier draws.
        draws = [
            {path: distribution.sample(rng) for path, distribution in self.random.items()}
            for _ in range(self.draws)
        ] or [{}]
        replicates = [{"seed": s} for s in range(self.seeds)] if self.seeds else [{}]
        points: list[SweepPoint] = []
        problems: list[str] = []
        seen: dict[str, int] = {}
        combos = itertools.product(*self.grid.values())
        expansion = itertools.product(combos, draws, replicates)
        for index, (combo, draw, replicate) in enumerate(expansion):
            overrides = {**dict(zip(paths, combo, strict=True)), **draw, **replicate}
            try:
                scenario = self.base.with_overrides(overrides)
            except ScenarioError as e:
                problems += [f"point {index} {_describe(overrides)}: {p}" for p in e.problems]
                continue
            canonical = _canonical(scenario, overrides)
            identity = run_id(canonical)
            if identity in seen:
                problems.append(
                    f"point {index} {_describe(canonical)}: same scenario as point "
                    f"{seen[identity]}; remove the duplicate axis value"
                )
                continue
            seen[identity] = index
            points.append(SweepPoint(index, identity, canonical, scenario))
        if problems:
            raise ScenarioError(_capped(problems))
        return tuple(points)

    def to_dict(self) -> dict[str, Any]:
        """The sweep as plain data (the base scenario inline), the inverse of :meth:`from_dict`."""
        data: dict[str, Any] = {"scenario": self.base.to_dict()}
        if self.seeds is not None:
            data["seeds"] = self.seeds
        if self.grid:
            data["grid"] = {path: list(values) for path, values in self.grid.items()}
        if self.random:
            data["random"] = {"draws": self.draws, "generator_seed": self.generator_seed}
            data["random"].update({p: d.to_dict() for p, d in self.random.items()})
        return data

    def _check_axes(self) -> None:
        """Each axis value on its own, so a bad value is named once, not in every point."""
        problems: list[str] = []
        for path, values in self.grid.items():
            for i, value in enumerate(values):
                problems += _override_problems(self.base, path, value, f"grid.{path!r}[{i}]")
        for path, distribution in self.random.items():
            problems += _override_problems(
                self.base, path, distribution.typical(), f"random.{path!r}"
            )
        if problems:
            raise ScenarioError(_capped(problems))


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep TOML file (a ``base`` path is relative to its folder).

    Raises:
        ScenarioError: For a missing file, bad TOML, unknown keys or invalid points.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError([f"sweep file {str(path)!r} does not exist"])
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError([f"{path}: not valid TOML: {e}"]) from e
    return Sweep.from_dict(data, root=path.parent)


# ----------------------------------------------------------------------------- internals


def _unknown(key: str, known: Sequence[str]) -> str:
    close = difflib.get_close_matches(key, known, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"{key}: unknown sweep key {key!r}{hint} (known: {', '.join(sorted(known))})"


def _base(data: Mapping[str, Any], root: Path, problems: list[str]) -> Scenario | None:
    if ("base" in data) == ("scenario" in data):
        problems.append(
            'base: give exactly one of base = "scenario.toml" or an inline [scenario] table'
        )
        return None
    try:
        if "scenario" in data:
            return Scenario.from_dict(data["scenario"])
        if not isinstance(data["base"], str):
            problems.append(f"base: expected a scenario file path, got {data['base']!r}")
            return None
        return load_scenario(root / data["base"])
    except ScenarioError as e:
        where = "scenario" if "scenario" in data else "base"
        problems += [f"{where}: {p}" for p in e.problems]
        return None


def _table(data: Mapping[str, Any], key: str, problems: list[str]) -> Mapping[str, Any]:
    table = data.get(key, {})
    if not isinstance(table, Mapping):
        problems.append(f"{key}: expected a table [{key}], got {table!r}")
        return {}
    return table


def _integer(
    data: Mapping[str, Any], key: str, where: str, default: int | None, problems: list[str]
) -> int | None:
    if key not in data:
        return default
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        problems.append(f"{where}: expected a non-negative integer, got {value!r}")
        return default
    return value


def _override_problems(base: Scenario, path: str, value: Any, where: str) -> list[str]:
    try:
        base.with_overrides({path: value})
    except ScenarioError as e:
        return [f"{where} = {value!r}: {p}" for p in e.problems]
    return []


def _canonical(scenario: Scenario, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Each override as the validated scenario holds it (``1`` -> ``1.0``, enum -> value)."""
    plain = scenario.to_dict()
    canonical: dict[str, Any] = {}
    for path in overrides:
        node: Any = plain
        for key in path.split("."):
            node = node[key]
        canonical[path] = node
    return canonical


def _describe(overrides: Mapping[str, Any]) -> str:
    return "(" + ", ".join(f"{k}={v!r}" for k, v in overrides.items()) + ")"


def _capped(problems: list[str]) -> list[str]:
    if len(problems) <= MAX_PROBLEMS:
        return problems
    return [*problems[:MAX_PROBLEMS], f"... and {len(problems) - MAX_PROBLEMS} more problems"]
