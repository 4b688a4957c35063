"""``roboctl tune``: search a law's gains for the best objective under hard constraints.

A study (:func:`tune`) runs Optuna over the law's gain space
(:mod:`~roboctl.experiments.tune_space`) to minimise an objective built from the metrics
vocabulary under hard constraints (:mod:`~roboctl.experiments.tune_objective`):

* **Samplers**: TPE (default; constraints handled by Optuna's constrained TPE) or CMA-ES for
  the continuous gains (Optuna's CMA-ES has no constraint handling: an infeasible trial is
  told its objective inflated by its violations, ``J·(1 + 10 Σv) + Σv``).
* **Robust objective**: each trial runs the scenario on the same ``draws`` Monte-Carlo draws
  of the plant perturbations (common random numbers: trials are compared on identical plants),
  drawn exactly as a sweep's ``[random]`` table is
  (:class:`~roboctl.experiments.sweep.Sweep`), and summarised by the study's statistic (mean,
  p90, worst). Constraints hold on every draw.
* **Pruning**: a trial stops as soon as a draw diverges (pruned, the error recorded) or breaks
  a constraint (the trial is infeasible whatever the other draws do: told as such, so the
  sampler learns the boundary); with one objective and ``pruning``, Optuna's median rule also
  stops a trial whose running objective is worse than the median of earlier trials at the
  same draw (after :data:`PRUNER_STARTUP_TRIALS` trials).
* **Runs** go through the sweep's machinery: each draw of each trial is a
  :class:`~roboctl.experiments.sweep_point.SweepPoint` run by
  :func:`~roboctl.experiments.sweep_backends.execute_point` — in this process with one worker
  (so pruning can stop a trial between draws), else a batch of ``workers`` trials at a time
  on a :class:`~roboctl.experiments.sweep_backends.SweepBackend` (local pool or Ray; Optuna's
  constant-liar TPE keeps a batch's trials apart). Every run's record is appended, fsync'd,
  to the study folder's ``results.jsonl``
  (:class:`~roboctl.experiments.sweep_results.SweepResultsFile`).

The study folder holds:

* ``study.journal`` — Optuna's JournalStorage (file backend): every trial, its parameters,
  values and attributes;
* ``results.jsonl`` — every run of every trial (gains, draw, metrics or error);
* ``tune.json`` — the study's specification, so a resume checks it continues the same study;
* ``trials.json`` — every trial's outcome, written when the study ends.

**Resume** (``resume=True``) after a kill continues the study: finished trials are kept, a
trial cut off mid-run is marked failed and asked again, its finished runs read back from
``results.jsonl``. Each trial's sampler is seeded by ``(seed, trial index)``, the index
counting the study's finished trials, so a resumed study asks the same gains as an
uninterrupted one and ends with the same best trial (exactly so with one worker; with a
batch, a kill between a batch's results may reorder what the next batch sees).

Optuna is imported inside the functions that need it (it is not needed to import this module's
callers).
"""

from __future__ import annotations

import dataclasses
import enum
import json
import logging
import math
import multiprocessing
import os
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, NamedTuple

from roboctl.errors import RoboctlError
from roboctl.experiments.metrics import METRIC_LABELS
from roboctl.experiments.output_folder import replace_file
from roboctl.experiments.scenario import Scenario, ScenarioError
from roboctl.experiments.sweep import Sweep
from roboctl.experiments.sweep_backends import (
    SweepBackend,
    execute_point,
    exit_with_parent,
    import_ray,
)
from roboctl.experiments.sweep_distribution import Distribution
from roboctl.experiments.sweep_point import SweepPoint, run_id
from roboctl.experiments.sweep_record import RunRecord
from roboctl.experiments.sweep_results import SweepResultsFile
from roboctl.experiments.tune_objective import Objective, check_applicable
from roboctl.experiments.tune_space import GainSpace

#: File names inside a study folder.
JOURNAL_FILE = "study.journal"
RESULTS_FILE = "results.jsonl"
MANIFEST_FILE = "tune.json"
TRIALS_FILE = "trials.json"
#: Optuna's name of the study inside its journal.
STUDY_NAME = "roboctl-tune"
#: Trials that finish before the median pruner may prune (it needs a median to compare with).
PRUNER_STARTUP_TRIALS = 5
#: Random trials TPE starts with (Optuna's default is 10: too many for a budget of 20-30).
TPE_STARTUP_TRIALS = 8
#: Held-out draws come from the generator seeded ``seed + HELD_OUT_SEED_OFFSET``: never the
#: tuning draws.
HELD_OUT_SEED_OFFSET = 1_000_003
#: Weight of the relative violations in the objective told to CMA-ES for an infeasible trial.
CMA_PENALTY = 10.0

_log = logging.getLogger(__name__)


class SamplerKind(enum.Enum):
    """Which Optuna sampler searches the gains.

    Members:
        TPE: Tree-structured Parzen estimator (multivariate, constant liar), with Optuna's
            constraint handling; works for one or several objectives.
        CMAES: CMA-ES on the continuous gains (one objective only), after TPE-free random
            start-up; constraints by penalty.
    """

    TPE = "tpe"
    CMAES = "cmaes"


class TuneInfeasible(RoboctlError):
    """No trial of a study met every constraint.

    Attributes:
        result: The study's result (every trial infeasible), for its report.
    """

    def __init__(self, message: str, result: TuneResult) -> None:
        super().__init__(message)
        self.result = result


@dataclasses.dataclass(frozen=True, kw_only=True)
class TuneSpec:
    """What a study tunes, against what, on which plants.

    Attributes:
        scenario: The nominal scenario (its ``controller.name`` is the law tuned; its
            ``controller.gains`` are kept fixed unless searched).
        space: The searched gains.
        objective: The objective(s), constraints and the statistic over draws.
        perturbations: Dotted scenario path -> distribution (a sweep's ``[random]`` table),
            e.g. ``plant.payload_kg`` uniform; empty tunes on the nominal plant.
        draws: Monte-Carlo draws per trial (1 without perturbations).
        seed: Seed of the draws' generator and of the sampler.
        sampler: The Optuna sampler.
        pruning: Let Optuna's median rule stop losing trials (one objective only; divergence
            and broken constraints stop a trial regardless).
    """

    scenario: Scenario
    space: GainSpace
    objective: Objective
    perturbations: Mapping[str, Distribution] = dataclasses.field(default_factory=dict)
    draws: int = 1
    seed: int = 0
    sampler: SamplerKind = SamplerKind.TPE
    pruning: bool = True

    def __post_init__(self) -> None:
        problems = []
        if self.scenario.law != self.space.law:
            problems.append(
                f"tune.controller: the space is {self.space.law!r}'s but the scenario runs "
                f"{self.scenario.law!r}"
            )
        if isinstance(self.draws, bool) or not isinstance(self.draws, int) or self.draws < 1:
            problems.append(f"tune.draws: must be a positive integer, got {self.draws!r}")
        elif not self.perturbations and self.draws != 1:
            problems.append(
                "tune.draws: there are no perturbations to draw; add --perturb or use 1 draw"
            )
        if self.sampler is SamplerKind.CMAES and self.objective.multi:
            problems.append("tune.sampler: CMA-ES has one objective; use tpe for a Pareto front")
        if problems:
            raise ScenarioError(problems)

    def draw_overrides(
        self, *, held_out: bool = False, draws: int | None = None
    ) -> list[dict[str, Any]]:
        """The Monte-Carlo draws as scenario overrides (``[{}]``: the nominal plant).

        Args:
            held_out: Draws from the held-out generator instead of the tuning one.
            draws: How many (default: :attr:`draws`).
        """
        if not self.perturbations:
            return [{}]
        sweep = Sweep(
            base=self.scenario,
            random=self.perturbations,
            draws=draws or self.draws,
            generator_seed=self.seed + (HELD_OUT_SEED_OFFSET if held_out else 0),
        )
        return [dict(point.overrides) for point in sweep.points]

    def to_dict(self) -> dict[str, Any]:
        """Plain data (the study's manifest)."""
        data: dict[str, Any] = json.loads(
            json.dumps(
                {
                    "scenario": self.scenario.to_dict(),
                    "space": self.space.to_dict(),
                    "objective": self.objective.to_dict(),
                    "perturbations": {p: d.to_dict() for p, d in self.perturbations.items()},
                    "draws": self.draws,
                    "seed": self.seed,
                    "sampler": self.sampler.value,
                    "pruning": self.pruning,
                }
            )
        )
        return data


class TrialOutcome(NamedTuple):
    """One trial of a study.

    Attributes:
        position: Position among the study's finished trials (what seeds its sampler).
        number: Optuna's trial number in the journal.
        state: ``complete``, ``pruned`` (losing or diverged) or ``failed`` (cut off by a
            kill and asked again).
        params: Trial parameters (``kp`` or ``kp/default``, see the space).
        gains: The scenario gains it ran (``controller.gains``).
        values: Objective values (the statistic over its draws); empty unless complete.
        worst: Each constraint's metric on its worst draw; empty unless complete.
        feasible: Complete and every constraint met on every draw.
        runs: Draws it ran.
        reason: Why a trial is not feasible (a diverged draw, the broken constraints).
        started_s: When it was asked, since the study's first trial was [s] (wall clock).
        wall_s: From asked to told [s] (wall clock; NaN for a trial cut off by a kill).
    """

    position: int
    number: int
    state: str
    params: dict[str, float]
    gains: dict[str, Any]
    values: tuple[float, ...]
    worst: tuple[float, ...]
    feasible: bool
    runs: int
    reason: str | None = None
    started_s: float = math.nan
    wall_s: float = math.nan

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (non-finite values as strings)."""
        data = self._asdict()
        data["values"] = [_finite_or_text(v) for v in self.values]
        data["worst"] = [_finite_or_text(v) for v in self.worst]
        return data


class TuneResult(NamedTuple):
    """What a study found.

    Attributes:
        spec: The study's specification.
        folder: The study folder.
        trials: Every trial, in the order asked.
        best: The best feasible trial (lowest objective; ties: the earliest); for several
            objectives, the front's best on the first objective. ``None`` if none is feasible.
        pareto: The feasible trials no other feasible trial beats on every objective (one
            objective: just ``best``).
        ran: Runs executed by this call.
        reused: Runs read back from the folder (a resumed study).
    """

    spec: TuneSpec
    folder: Path
    trials: tuple[TrialOutcome, ...]
    best: TrialOutcome | None
    pareto: tuple[TrialOutcome, ...]
    ran: int
    reused: int


class HeldOutComparison(NamedTuple):
    """The tuned gains against the law's defaults on draws the study never saw.

    Attributes:
        draws: Held-out draws (each a scenario override set).
        default_runs: The defaults' metrics, one dict per draw (empty dict: that run failed).
        tuned_runs: The tuned gains' metrics, one per draw.
        default_values: The objective values of the defaults (the study's statistic).
        tuned_values: The objective values of the tuned gains.
        default_worst: Each constraint's metric on the defaults' worst draw.
        tuned_worst: Each constraint's metric on the tuned gains' worst draw.
    """

    draws: tuple[dict[str, Any], ...]
    default_runs: tuple[dict[str, Any], ...]
    tuned_runs: tuple[dict[str, Any], ...]
    default_values: tuple[float, ...]
    tuned_values: tuple[float, ...]
    default_worst: tuple[float, ...]
    tuned_worst: tuple[float, ...]


def tune(
    spec: TuneSpec,
    *,
    out_dir: str | Path,
    trials: int = 30,
    resume: bool = False,
    workers: int = 1,
    backend: SweepBackend = SweepBackend.LOCAL,
    address: str | None = None,
) -> TuneResult:
    """Run (or resume) a study until it holds ``trials`` finished trials.

    Args:
        spec: The study (validated at construction).
        out_dir: The study folder (created if missing).
        trials: Finished trials (complete or pruned) the study ends with.
        resume: Continue the study recorded in ``out_dir``; without it a folder holding a
            study is an error (nothing is overwritten).
        workers: Parallel runs; 1 runs in this process (with pruning between draws), more
            fan each batch of ``workers`` trials out to ``backend``.
        backend: Where parallel runs execute.
        address: Ray cluster address (``RAY`` only).

    Raises:
        ScenarioError: Before any run, for a bad budget, a folder that cannot take the study,
            or a metric that does not apply to the scenario's runs.
        TuneInfeasible: When the study ends with no feasible trial; its message names the
            constraints no trial met.
    """
    import optuna

    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ScenarioError([f"tune.trials: must be a positive integer, got {trials!r}"])
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ScenarioError([f"tune.workers: must be a positive integer, got {workers!r}"])
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    _claim(folder, spec, resume)
    runner = _Runner(folder, resume, workers, backend, address)
    draws = spec.draw_overrides()
    verbosity = optuna.logging.get_verbosity()
    # Optuna logs every trial to stderr by default; the CLI owns the terminal.
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        study = _study(spec, folder, runner, draws, trials, workers)
    finally:
        optuna.logging.set_verbosity(verbosity)
    result = _result(spec, folder, study, runner)
    _write_json(folder / TRIALS_FILE, [t.to_dict() for t in result.trials])
    if result.best is None:
        raise TuneInfeasible(_infeasible_message(spec, result), result)
    return result


def _study(
    spec: TuneSpec,
    folder: Path,
    runner: _Runner,
    draws: Sequence[Mapping[str, Any]],
    trials: int,
    workers: int,
) -> Any:
    """Open (or reopen) the study's journal and run trials until ``trials`` have finished."""
    import optuna
    from optuna.storages.journal import JournalFileBackend

    with runner:
        _check_first_run(spec, runner, draws[0])
        storage = optuna.storages.JournalStorage(JournalFileBackend(str(folder / JOURNAL_FILE)))
        study = optuna.create_study(
            study_name=STUDY_NAME,
            storage=storage,
            directions=["minimize"] * len(spec.objective.metrics),
            load_if_exists=True,
        )
        # A trial cut off by a kill: failed, then asked again (same index, same seed).
        for stale in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
            study.tell(stale.number, state=optuna.trial.TrialState.FAIL)
        finished = _finished(study)
        waiting = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.WAITING,))
        if finished == 0 and not waiting:
            # The law's defaults are the first trial: the study starts from what a user has
            # already, and the best trial is never worse than it on the tuning draws.
            study.enqueue_trial(spec.space.default_params())
        while finished < trials:
            batch = 1 if workers == 1 else min(workers, trials - finished)
            if batch == 1:
                _run_trial(study, spec, runner, draws, finished)
            else:
                _run_batch(study, spec, runner, draws, finished, batch)
            finished = _finished(study)
    return study


def compare_held_out(
    spec: TuneSpec,
    gains: Mapping[str, Any],
    *,
    draws: int | None = None,
    out_dir: str | Path | None = None,
    workers: int = 1,
    backend: SweepBackend = SweepBackend.LOCAL,
    address: str | None = None,
) -> HeldOutComparison:
    """Run the law's defaults and ``gains`` on the same held-out draws (the generator seeded
    ``seed + HELD_OUT_SEED_OFFSET``; the nominal plant when the study has no perturbations).

    Args:
        spec: The study.
        gains: The tuned scenario gains (e.g. ``result.best.gains``).
        draws: Held-out draws (default: twice the study's, at least 4; 1 when nominal).
        out_dir: The study folder, whose ``results.jsonl`` takes these runs too (and gives
            them back on a second call); ``None`` keeps them in memory.
        workers: Parallel runs (1: in this process).
        backend: Where parallel runs execute.
        address: Ray cluster address (``RAY`` only).
    """
    count = draws or max(4, 2 * spec.draws)
    held_out = spec.draw_overrides(held_out=True, draws=count)
    runner = _Runner(Path(out_dir) if out_dir else None, True, workers, backend, address)
    with runner:
        default_points = [_point(spec, {}, d, i) for i, d in enumerate(held_out)]
        tuned_points = [_point(spec, gains, d, i) for i, d in enumerate(held_out)]
        records = runner.run([*default_points, *tuned_points])
    defaults = [r.metrics for r in records[: len(held_out)]]
    tuned = [r.metrics for r in records[len(held_out) :]]
    objective = spec.objective
    return HeldOutComparison(
        draws=tuple(held_out),
        default_runs=tuple(defaults),
        tuned_runs=tuple(tuned),
        default_values=objective.values(defaults),
        tuned_values=objective.values(tuned),
        default_worst=objective.worst(defaults),
        tuned_worst=objective.worst(tuned),
    )


# ----------------------------------------------------------------------------- internals


class _Runner:
    """Runs points once: finished runs come back from the study folder's results file.

    Parallel runs share one pool for the whole study: the sweep backends start a pool per
    call (a second or more of worker start-up and imports), which a study calling once per
    batch would pay every batch. The local pool is built as the local backend builds its own
    (``forkserver``/``spawn``, workers that exit with this process) and runs the same
    :func:`~roboctl.experiments.sweep_backends.execute_point`; Ray is initialised once and
    the Ray backend reuses that session.
    """

    def __init__(
        self,
        folder: Path | None,
        resume: bool,
        workers: int,
        backend: SweepBackend,
        address: str | None,
    ) -> None:
        self.store = _MemoryStore() if folder is None else SweepResultsFile(folder / RESULTS_FILE)
        self.finished: dict[str, RunRecord] = self.store.recover() if resume else {}
        self.workers = workers
        self.backend = backend
        self.address = address
        self.ran = 0
        self.reused = 0
        self._pool: ProcessPoolExecutor | None = None
        self._ray: Any = None

    def __enter__(self) -> _Runner:
        if self.workers > 1 and self.backend is SweepBackend.RAY:
            ray = import_ray()
            if not ray.is_initialized():
                ray.init(address=self.address)
                self._ray = ray  # ours to shut down
        elif self.address is not None and self.backend is SweepBackend.LOCAL:
            raise ScenarioError([f"address: {self.address!r} needs the ray backend, not local"])
        return self

    def __exit__(self, *exc: object) -> None:
        self.store.close()
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._ray is not None:
            self._ray.shutdown()
            self._ray = None

    def run(self, points: Sequence[SweepPoint]) -> list[RunRecord]:
        todo = {p.run_id: p for p in points if p.run_id not in self.finished}
        self.reused += len(points) - len(todo)
        records: Iterable[RunRecord]
        if self.workers == 1 or len(todo) <= 1:
            records = map(execute_point, todo.values())
        elif self.backend is SweepBackend.RAY:
            # The session opened in __enter__ (or the caller's): the backend leaves it up.
            records = self.backend.execute(list(todo.values()), workers=self.workers)
        else:
            pool = self._local_pool()
            futures = [pool.submit(execute_point, p) for p in todo.values()]
            records = (f.result() for f in as_completed(futures))
        for record in records:
            self.store.append(record)
            self.finished[record.run_id] = record
            self.ran += 1
        return [self.finished[p.run_id] for p in points]

    def _local_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            methods = multiprocessing.get_all_start_methods()
            method = "forkserver" if "forkserver" in methods else "spawn"
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=multiprocessing.get_context(method),
                initializer=exit_with_parent,
                initargs=(os.getpid(),),
            )
        return self._pool


class _MemoryStore:
    """A results file that keeps nothing (held-out comparisons without a folder)."""

    def recover(self) -> dict[str, RunRecord]:
        return {}

    def append(self, record: RunRecord) -> None:
        del record

    def close(self) -> None:
        """Nothing to release."""


def _point(spec: TuneSpec, gains: Mapping[str, Any], draw: Mapping[str, Any], i: int) -> SweepPoint:
    overrides = _overrides(gains, draw)
    scenario = spec.scenario.with_overrides(overrides) if overrides else spec.scenario
    return SweepPoint(i, run_id(overrides), overrides, scenario)


def _check_first_run(spec: TuneSpec, runner: _Runner, draw: Mapping[str, Any]) -> None:
    """Run the defaults on the first draw: the objective's metrics must apply to the run."""
    from roboctl.experiments.metrics import RunKind

    (record,) = runner.run([_point(spec, {}, draw, 0)])
    if record.failed:
        _log.warning("the law's defaults fail on the first draw: %s", record.error)
        return
    if "rms_force_error_n" in record.metrics:
        kind = RunKind.CONTACT
    elif "rms_tool_position_error_mm" in record.metrics:
        kind = RunKind.FREE_SPACE
    else:
        kind = RunKind.JOINT
    check_applicable(spec.objective, record.metrics, kind.value)


def _sampler(spec: TuneSpec, index: int) -> Any:
    """A fresh sampler seeded by the trial index: a resumed study asks what an uninterrupted
    one would (TPE rebuilds its model from the stored trials; only its generator is state)."""
    import optuna

    seed = (spec.seed * 1_000_003 + index) % (2**32)
    if spec.sampler is SamplerKind.CMAES:
        return optuna.samplers.CmaEsSampler(
            seed=seed,
            n_startup_trials=1,
            independent_sampler=optuna.samplers.RandomSampler(seed=seed),
        )
    # Constraints reach TPE through Trial.set_constraint (see _complete).
    return optuna.samplers.TPESampler(
        seed=seed, n_startup_trials=TPE_STARTUP_TRIALS, multivariate=True, constant_liar=True
    )


def _pruner(spec: TuneSpec) -> Any:
    import optuna

    if spec.pruning and not spec.objective.multi and spec.draws > 1:
        return optuna.pruners.MedianPruner(n_startup_trials=PRUNER_STARTUP_TRIALS)
    return optuna.pruners.NopPruner()


def _ask(study: Any, spec: TuneSpec, index: int) -> tuple[Any, dict[str, Any]]:
    import optuna

    study.sampler = _sampler(spec, index)
    study.pruner = _pruner(spec)
    distributions = {
        p.name: optuna.distributions.FloatDistribution(p.low, p.high, log=p.log)
        for p in spec.space.parameters
    }
    trial = study.ask(distributions)
    gains = spec.space.gains(trial.params)
    # One journal entry per attribute, each fsync'd: the trial's facts go in two.
    trial.set_user_attr("asked", {"index": index, "gains": gains})
    return trial, gains


def _run_trial(
    study: Any, spec: TuneSpec, runner: _Runner, draws: Sequence[Mapping[str, Any]], index: int
) -> None:
    """One trial in this process, draw by draw, stopping early when it cannot win."""
    trial, gains = _ask(study, spec, index)
    runs: list[dict[str, Any]] = []
    objective = spec.objective
    for d, draw in enumerate(draws):
        (record,) = runner.run([_point(spec, gains, draw, d)])
        if record.failed:
            _prune(study, trial, f"draw {d} failed: {record.error}", d)
            return
        runs.append(record.metrics)
        if any(objective.violations(runs)):
            break  # infeasible on this draw: the others cannot make it feasible
        if isinstance(study.pruner, _median_pruner_type()):
            trial.report(objective.values(runs)[0], d)
            if trial.should_prune():
                _prune(study, trial, f"losing at draw {d} (median rule)", d)
                return
    _complete(study, spec, trial, runs)


def _run_batch(
    study: Any,
    spec: TuneSpec,
    runner: _Runner,
    draws: Sequence[Mapping[str, Any]],
    index: int,
    size: int,
) -> None:
    """``size`` trials at once on the backend: every draw of each runs in one fan-out."""
    asked = [_ask(study, spec, index + k) for k in range(size)]
    points = [_point(spec, gains, draw, d) for _, gains in asked for d, draw in enumerate(draws)]
    records = runner.run(points)
    for k, (trial, _) in enumerate(asked):
        mine = records[k * len(draws) : (k + 1) * len(draws)]
        failed = next((d for d, r in enumerate(mine) if r.failed), None)
        if failed is not None:
            _prune(study, trial, f"draw {failed} failed: {mine[failed].error}", failed)
        else:
            _complete(study, spec, trial, [r.metrics for r in mine])


def _median_pruner_type() -> type:
    import optuna

    return optuna.pruners.MedianPruner


def _prune(study: Any, trial: Any, reason: str, step: int) -> None:
    import optuna

    trial.set_user_attr("ended", {"runs": step + 1, "reason": reason})
    study.tell(trial, state=optuna.trial.TrialState.PRUNED)


def _complete(study: Any, spec: TuneSpec, trial: Any, runs: Sequence[Mapping[str, Any]]) -> None:
    objective = spec.objective
    values = objective.values(runs)
    violations = objective.violations(runs)
    trial.set_user_attr("ended", {"runs": len(runs)})
    if spec.sampler is SamplerKind.TPE:  # CMA-ES takes no constraints: a penalty, below
        for constraint, violation in zip(objective.constraints, violations, strict=True):
            trial.set_constraint(constraint.text, min(violation, 1e300))
    # An infinite objective (a run that never settles) is told as the largest float: the
    # samplers need finite values, and any finite value beats it.
    told = [min(v, 1e300) for v in values]
    if spec.sampler is SamplerKind.CMAES and any(violations):
        total = min(sum(violations), 1e300)
        told = [min(v * (1 + CMA_PENALTY * total) + total, 1e300) for v in told]
    study.tell(trial, told)


def _finished(study: Any) -> int:
    import optuna

    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    return len(study.get_trials(deepcopy=False, states=states))


def _result(spec: TuneSpec, folder: Path, study: Any, runner: _Runner) -> TuneResult:
    import optuna

    draws = spec.draw_overrides()
    outcomes: list[TrialOutcome] = []
    starts = [t.datetime_start for t in study.get_trials(deepcopy=False) if t.datetime_start]
    origin = min(starts) if starts else None
    for t in study.get_trials(deepcopy=False):
        if t.state is optuna.trial.TrialState.RUNNING:
            continue
        asked = t.user_attrs.get("asked", {"index": -1, "gains": {}})
        ended = t.user_attrs.get("ended", {"runs": 0})
        complete = t.state is optuna.trial.TrialState.COMPLETE
        if complete:
            # Recomputed from the runs, not read from Optuna: CMA-ES was told a penalty.
            runs = _runs_of(runner, asked["gains"], draws[: ended["runs"]])
            values = spec.objective.values(runs)
            worst = spec.objective.worst(runs)
            violations = spec.objective.violations(runs)
            feasible = not any(violations) and len(runs) == spec.draws
            broken = [
                c.text for c, v in zip(spec.objective.constraints, violations, strict=True) if v
            ]
            reason = None if feasible else "breaks " + ", ".join(broken)
            state = "complete"
        else:
            values, worst, feasible = (), (), False
            reason = ended.get("reason", "cut off (the study was killed during it)")
            state = "pruned" if "reason" in ended else "failed"
        outcomes.append(
            TrialOutcome(
                position=int(asked["index"]),
                number=t.number,
                state=state,
                params=dict(t.params),
                gains=dict(asked["gains"]),
                values=values,
                worst=worst,
                feasible=feasible,
                runs=int(ended["runs"]),
                reason=reason,
                started_s=_seconds(origin, t.datetime_start),
                wall_s=_seconds(t.datetime_start, t.datetime_complete),
            )
        )
    candidates = [t for t in outcomes if t.feasible]
    pareto = tuple(
        t
        for t in candidates
        if not any(_dominates(o.values, t.values) for o in candidates if o is not t)
    )
    pareto = tuple(sorted(pareto, key=lambda t: (t.values, t.position)))
    best = pareto[0] if pareto else None
    if not spec.objective.multi:
        pareto = pareto[:1]
    return TuneResult(spec, folder, tuple(outcomes), best, pareto, runner.ran, runner.reused)


def _runs_of(
    runner: _Runner, gains: Mapping[str, Any], draws: Sequence[Mapping[str, Any]]
) -> list[dict[str, Any]]:
    """A trial's recorded runs, found by run id (no scenario is rebuilt)."""
    ids = [run_id(_overrides(gains, draw)) for draw in draws]
    return [runner.finished[i].metrics for i in ids]


def _overrides(gains: Mapping[str, Any], draw: Mapping[str, Any]) -> dict[str, Any]:
    return {**draw, **{f"controller.gains.{k}": v for k, v in gains.items()}}


def _seconds(start: Any, end: Any) -> float:
    if start is None or end is None:
        return math.nan
    return float((end - start).total_seconds())


def _dominates(a: Sequence[float], b: Sequence[float]) -> bool:
    return all(x <= y for x, y in zip(a, b, strict=True)) and any(
        x < y for x, y in zip(a, b, strict=True)
    )


def _infeasible_message(spec: TuneSpec, result: TuneResult) -> str:
    complete = [t for t in result.trials if t.state == "complete"]
    if not complete:
        return (
            f"no trial of {len(result.trials)} finished (every one diverged or was pruned); "
            "narrow the ranges around gains that run"
        )
    never = []
    for i, c in enumerate(spec.objective.constraints):
        values = [t.worst[i] for t in complete]
        best = min(values) if c.upper else max(values)
        if c.violation(best) > 0:
            unit = METRIC_LABELS.get(c.metric, c.metric)
            never.append(f"'{c.text}' was never met (closest: {best:.4g}, {unit})")
    if never:
        what = "; ".join(never)
    else:
        what = "each constraint was met by some trial, but never all together"
    return f"no feasible gains in {len(result.trials)} trials: {what}; relax it or widen the ranges"


def _claim(folder: Path, spec: TuneSpec, resume: bool) -> None:
    manifest = folder / MANIFEST_FILE
    journal = folder / JOURNAL_FILE
    definition = spec.to_dict()
    if not resume and journal.exists() and journal.stat().st_size:
        raise ScenarioError(
            [f"out: {folder} already holds a study; resume it or choose an empty folder"]
        )
    if resume and manifest.exists():
        try:
            recorded = json.loads(manifest.read_text())
        except (OSError, ValueError) as e:
            raise ScenarioError([f"out: {manifest} is unreadable ({e}); remove it"]) from e
        if recorded != definition:
            changed = sorted(k for k in definition if recorded.get(k) != definition[k])
            raise ScenarioError(
                [
                    f"out: {folder} holds a study with a different {', '.join(changed)}; "
                    "resume with the same specification or choose an empty folder"
                ]
            )
    _write_json(manifest, definition)


def _finite_or_text(value: float) -> float | str:
    return value if math.isfinite(value) else str(value)


def _write_json(path: Path, data: Any) -> None:
    """Atomically and never through a link, as the sweep writes its manifest."""
    replace_file(path, (json.dumps(data, indent=2) + "\n").encode())
