"""``roboctl tune``'s entry points: a study's specification from flags and a ``[tune]`` table.

:func:`build_spec` validates everything a study needs before anything long runs (one line per
problem); :func:`tune_command` is what the CLI calls: it reads the scenario file and its
``[tune]`` table, runs the study (:func:`roboctl.experiments.tune.tune`), compares the tuned
law with its defaults on held-out draws and writes the fragment and the report.
"""

from __future__ import annotations

import difflib
import importlib.util
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

from roboctl.experiments.scenario import Scenario, ScenarioError, load_scenario_and_tables
from roboctl.experiments.sweep_backends import SweepBackend
from roboctl.experiments.sweep_distribution import Distribution
from roboctl.experiments.tune import (
    HeldOutComparison,
    SamplerKind,
    TuneResult,
    TuneSpec,
    compare_held_out,
    tune,
)
from roboctl.experiments.tune_objective import parse_objective
from roboctl.experiments.tune_space import DEFAULT_SPAN, gain_space, parse_range

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover - Python 3.10
    pass


#: Keys of a scenario file's ``[tune]`` table (each also a ``roboctl tune`` flag).
TUNE_KEYS = (
    "controller",
    "objective",
    "constraints",
    "ranges",
    "fields",
    "perturb",
    "draws",
    "statistic",
    "sampler",
    "seed",
    "pruning",
    "span",
    "trials",
    "held_out_draws",
)
#: The remedy shown when CMA-ES is asked for without its package.
CMAES_INSTALL_HINT = (
    "install it: pip install cmaes (or the tune extra: pip install 'roboctl[tune]')"
)
#: Monte-Carlo draws per trial when perturbations are given and no count is.
DEFAULT_DRAWS = 8


def parse_perturbation(text: str) -> tuple[str, Distribution]:
    """Read a ``--perturb`` flag: ``PATH=uniform:LOW:HIGH``, ``PATH=normal:MEAN:STD`` or
    ``PATH=choice:A:B:...`` (e.g. ``plant.payload_kg=uniform:0:2``,
    ``plant.actuation_delay_ticks=choice:0:1:2``, ``plant.friction=choice:true:false``).

    Raises:
        ScenarioError: One line, for text not of that form or a bad distribution.
    """
    path, sep, rest = text.partition("=")
    kind, colon, values = rest.partition(":")
    if not sep or not colon or not path.strip():
        raise ScenarioError(
            [
                f"tune.perturb: expected PATH=KIND:ARGS such as plant.payload_kg=uniform:0:2, "
                f"got {text!r}"
            ]
        )
    parsed = [_scalar(v) for v in values.split(":")]
    distribution, problems = Distribution.parse({kind: parsed}, f"tune.perturb.{path.strip()!r}")
    if distribution is None:
        raise ScenarioError(problems)
    return path.strip(), distribution


def build_spec(
    scenario: Scenario,
    *,
    objective: str | Sequence[str],
    controller: str | None = None,
    constraints: Sequence[str] = (),
    ranges: Mapping[str, Sequence[float]] | None = None,
    fields: Sequence[str] | None = None,
    perturbations: Mapping[str, Distribution] | None = None,
    draws: int | None = None,
    statistic: str = "mean",
    sampler: str | SamplerKind = SamplerKind.TPE,
    seed: int = 0,
    pruning: bool = True,
    span: float = DEFAULT_SPAN,
) -> TuneSpec:
    """Validate every part of a study before anything long runs (one line per problem).

    Args:
        scenario: The nominal scenario.
        objective: Metric name(s) to minimise; several (``a,b``) give a Pareto front.
        controller: The law to tune (default: the scenario's).
        constraints: ``METRIC<=BOUND`` / ``METRIC>=BOUND`` (bound: number, ``limit``,
            ``F*limit``).
        ranges: Field -> ``(low, high)`` in the field's unit (else factors on the defaults).
        fields: Fields to search as factors (default: every non-zero numeric field).
        perturbations: Scenario path -> distribution, drawn per trial.
        draws: Draws per trial (default :data:`DEFAULT_DRAWS` with perturbations, else 1).
        statistic: ``mean``, ``p90`` or ``worst`` over draws.
        sampler: ``tpe`` or ``cmaes``.
        seed: Seed of the draws and the sampler.
        pruning: Median pruning of losing trials (one objective, several draws).
        span: Factor range ``[1/span, span]`` of fields searched around their defaults.

    Raises:
        ScenarioError: For an unknown controller, metric, gain field, sampler or statistic,
            an empty range, a constraint that can never be met, a perturbation path that is
            not a scenario field.
    """
    from roboctl.experiments.setup import build_setup

    if controller and controller != scenario.law:
        # The scenario's gains belong to its own law: another law starts from its defaults.
        data = scenario.to_dict()
        data["controller"] = {**data["controller"], "name": controller, "gains": {}}
        scenario = Scenario.from_dict(data)
    try:
        chosen = sampler if isinstance(sampler, SamplerKind) else SamplerKind(sampler)
    except ValueError:
        known = ", ".join(s.value for s in SamplerKind)
        raise ScenarioError(
            [f"tune.sampler: unknown sampler {sampler!r} (known: {known})"]
        ) from None
    # Optuna's CMA-ES runs on the cmaes package, which Optuna does not require.
    if chosen is SamplerKind.CMAES and importlib.util.find_spec("cmaes") is None:
        raise ScenarioError([f"tune.sampler: CMA-ES needs the cmaes package; {CMAES_INSTALL_HINT}"])
    setup = build_setup(scenario)
    space = gain_space(
        scenario.law,
        setup.gains,
        ranges=ranges,
        fields=fields,
        fixed=scenario.controller.gains,
        span=span,
    )
    parsed = parse_objective(objective, constraints, statistic=statistic, model=setup.model)
    perturbations = dict(perturbations or {})
    spec = TuneSpec(
        scenario=scenario,
        space=space,
        objective=parsed,
        perturbations=perturbations,
        draws=draws if draws is not None else (DEFAULT_DRAWS if perturbations else 1),
        seed=seed,
        sampler=chosen,
        pruning=pruning,
    )
    spec.draw_overrides()  # every draw a valid scenario, checked now
    return spec


def tune_command(
    scenario_file: str | Path,
    *,
    out_dir: str | Path,
    controller: str | None = None,
    objective: str | None = None,
    constraints: Sequence[str] = (),
    ranges: Sequence[str] = (),
    perturb: Sequence[str] = (),
    draws: int | None = None,
    statistic: str | None = None,
    sampler: str | None = None,
    trials: int | None = None,
    seed: int | None = None,
    pruning: bool | None = None,
    held_out_draws: int | None = None,
    workers: int = 1,
    backend: str = "local",
    address: str | None = None,
    resume: bool = False,
    report: bool = True,
) -> TuneOutcome:
    """``roboctl tune SCENARIO.toml --objective METRIC[,METRIC] [--controller NAME]
    [--constraint C]... [--range F=LO:HI]... [--perturb P=KIND:ARGS]... [--draws N]
    [--statistic mean|p90|worst] [--sampler tpe|cmaes] [--trials N] [--seed S] [--no-pruning]
    [--held-out-draws N] [--workers N] [--backend local|ray] [--address A] --out DIR
    [--resume] [--no-report]``.

    The scenario file may hold a ``[tune]`` table with the same settings (keys
    :data:`TUNE_KEYS`; ``constraints`` a list, ``ranges`` a table of ``[low, high]``,
    ``perturb`` a table like a sweep's ``[random]``); a flag overrides its key, and flags
    that repeat (constraints, ranges, perturbations) add to the table's.

    Writes into ``out_dir``: the study files (see the module docstring), ``tuned.toml`` (the
    scenario with the best gains, ready for ``roboctl run``), ``gains.toml`` (the
    ``[controller]`` fragment), and unless ``report=False`` the report (``report.html`` and
    its PNGs) with the tuned law against its defaults on held-out draws.

    Raises:
        ScenarioError: Before any run, for any bad setting (one line each).
        TuneInfeasible: When no trial met every constraint (names the ones never met).
    """
    from roboctl.experiments import tune_report

    scenario, table = load_tune_scenario(scenario_file)
    settings = {**table}
    for key, value in {
        "controller": controller,
        "objective": objective,
        "draws": draws,
        "statistic": statistic,
        "sampler": sampler,
        "trials": trials,
        "seed": seed,
        "pruning": pruning,
        "held_out_draws": held_out_draws,
    }.items():
        if value is not None:
            settings[key] = value
    if "objective" not in settings:
        raise ScenarioError(
            ["tune.objective: name the metric to minimise, e.g. --objective rms_joint_error_rad"]
        )
    range_table = _range_table(settings.get("ranges", {}))
    range_table.update(dict(parse_range(text) for text in ranges))
    perturbations = _perturbation_table(settings.get("perturb", {}))
    perturbations.update(dict(parse_perturbation(text) for text in perturb))
    try:
        chosen_backend = SweepBackend(backend)
    except ValueError:
        known = ", ".join(b.value for b in SweepBackend)
        raise ScenarioError([f"backend: unknown backend {backend!r} (known: {known})"]) from None
    spec = build_spec(
        scenario,
        objective=settings["objective"],
        controller=settings.get("controller"),
        constraints=[*settings.get("constraints", []), *constraints],
        ranges=range_table,
        fields=settings.get("fields"),
        perturbations=perturbations,
        draws=settings.get("draws"),
        statistic=settings.get("statistic", "mean"),
        sampler=settings.get("sampler", "tpe"),
        seed=settings.get("seed", 0),
        pruning=settings.get("pruning", True),
        span=settings.get("span", DEFAULT_SPAN),
    )
    try:
        result = tune(
            spec,
            out_dir=out_dir,
            trials=settings.get("trials", 30),
            resume=resume,
            workers=workers,
            backend=chosen_backend,
            address=address,
        )
    except ImportError as e:
        raise ScenarioError([f"backend: {e}"]) from e
    assert result.best is not None  # tune raises TuneInfeasible otherwise
    comparison = compare_held_out(
        spec,
        result.best.gains,
        draws=settings.get("held_out_draws"),
        out_dir=out_dir,
        workers=workers,
        backend=chosen_backend,
        address=address,
    )
    files = tune_report.write_outputs(result, comparison, report=report)
    return TuneOutcome(result, comparison, files)


class TuneOutcome(NamedTuple):
    """What ``roboctl tune`` produced.

    Attributes:
        result: The study.
        comparison: The tuned gains against the defaults on held-out draws.
        files: The files written besides the study's own (``tuned.toml``, ``gains.toml``,
            the report), by role.
    """

    result: TuneResult
    comparison: HeldOutComparison
    files: dict[str, Path]


def load_tune_scenario(path: str | Path) -> tuple[Scenario, dict[str, Any]]:
    """A scenario file and its ``[tune]`` table (empty if it has none).

    Raises:
        ScenarioError: For a missing file, bad TOML, an invalid scenario or unknown ``[tune]``
            keys.
    """
    scenario, others = load_scenario_and_tables(path, ("tune",))
    table = others.get("tune", {})
    if not isinstance(table, Mapping):
        raise ScenarioError([f"tune: expected a table [tune], got {table!r}"])
    problems = [_unknown_key(key) for key in table if key not in TUNE_KEYS]
    if problems:
        raise ScenarioError(problems)
    return scenario, dict(table)


def _unknown_key(key: str) -> str:
    close = difflib.get_close_matches(key, TUNE_KEYS, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"tune.{key}: unknown key {key!r}{hint} (known: {', '.join(TUNE_KEYS)})"


def _range_table(table: Any) -> dict[str, tuple[float, float]]:
    if not isinstance(table, Mapping):
        raise ScenarioError(
            [f"tune.ranges: expected a table of FIELD = [low, high], got {table!r}"]
        )
    ranges: dict[str, tuple[float, float]] = {}
    for name, bounds in table.items():
        if isinstance(bounds, str):
            ranges.update([parse_range(f"{name}={bounds}")])
        elif isinstance(bounds, list) and len(bounds) == 2:
            ranges[name] = (bounds[0], bounds[1])
        else:
            raise ScenarioError(
                [f'tune.ranges.{name}: expected [low, high] or "low:high", got {bounds!r}']
            )
    return ranges


def _perturbation_table(table: Any) -> dict[str, Distribution]:
    if not isinstance(table, Mapping):
        raise ScenarioError(
            [f"tune.perturb: expected a table like a sweep's [random], got {table!r}"]
        )
    found: dict[str, Distribution] = {}
    problems: list[str] = []
    for path, spec in table.items():
        distribution, errors = Distribution.parse(spec, f"tune.perturb.{path!r}")
        problems += errors
        if distribution is not None:
            found[path] = distribution
    if problems:
        raise ScenarioError(problems)
    return found


def _scalar(text: str) -> Any:
    """A ``--perturb`` value: a boolean, an integer, a number or else the text itself."""
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text.strip()
