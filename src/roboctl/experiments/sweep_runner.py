"""Run a sweep: fan its points out to a backend, record each run as it finishes, summarise.

The output folder holds three files:

* ``results.jsonl`` — one line per finished run (its id, overrides, metrics or error), each
  forced to disk as the run finishes (see :mod:`roboctl.experiments.sweep_results`);
* ``sweep.json`` — the sweep definition, so a resume can check it continues the same base
  scenario (axes may grow: runs are matched by id, and ids depend only on the overrides);
* ``summary.json`` — the per-controller metric quantiles, written when the sweep completes.

An interrupted sweep (Ctrl-C, ``kill -9``, a lost machine) continues with ``resume=True``:
finished runs are read back and skipped, a torn last line is dropped and that run redone.

One sweep at a time writes a folder: it holds an exclusive lock on ``.sweep.lock`` there
(released by the operating system when the process ends, however it ends), and a second
sweep into the same folder is refused at once instead of running every point again.
"""

from __future__ import annotations

import fcntl
import json
import logging
import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from roboctl.experiments.output_folder import prepare_output_folder, replace_file
from roboctl.experiments.scenario import ScenarioError
from roboctl.experiments.sweep import Sweep, load_sweep
from roboctl.experiments.sweep_backends import SweepBackend
from roboctl.experiments.sweep_record import RunRecord
from roboctl.experiments.sweep_results import SweepResultsFile
from roboctl.experiments.sweep_summary import SweepSummary

#: File names inside a sweep's output folder.
RESULTS_FILE = "results.jsonl"
MANIFEST_FILE = "sweep.json"
SUMMARY_FILE = "summary.json"
LOCK_FILE = ".sweep.lock"

_log = logging.getLogger(__name__)


class SweepResult(NamedTuple):
    """What a sweep produced.

    Attributes:
        records: One record per point of the sweep, in the sweep's expansion order.
        summary: Metric quantiles per controller.
        results_path: The JSONL results file.
        ran: Runs executed by this call.
        reused: Runs read back from an earlier, interrupted call (``resume=True``).
        fell_back: Runs of this call that the batch backend ran one by one instead of batched
            (each record's ``fallback`` says why); 0 on the other backends.
    """

    records: tuple[RunRecord, ...]
    summary: SweepSummary
    results_path: Path
    ran: int
    reused: int
    fell_back: int = 0


def run_sweep(
    sweep: Sweep,
    *,
    backend: SweepBackend = SweepBackend.LOCAL,
    workers: int | None = None,
    out_dir: str | Path,
    resume: bool = False,
    progress: bool = True,
    address: str | None = None,
    console: Console | None = None,
) -> SweepResult:
    """Run every point of ``sweep`` not yet finished in ``out_dir``, then summarise.

    Args:
        sweep: The validated sweep (every point is validated before anything runs).
        backend: Where runs execute.
        workers: Parallel runs; None for the backend's default (local: ``os.cpu_count()``).
        out_dir: Output folder (created if missing).
        resume: Continue the sweep recorded in ``out_dir``; without it, a folder that already
            holds results is an error (nothing is overwritten).
        progress: Show a progress bar with ETA and print the summary table.
        address: Ray cluster address (``RAY`` only).
        console: Where the bar and the table go (default: a new stdout console).

    Raises:
        ScenarioError: For invalid points, an ``out_dir`` holding results without ``resume``,
            or results of a sweep with a different base scenario.
        ValueError: For ``workers`` or ``address`` the backend cannot take
            (:meth:`SweepBackend.check_request`), before anything is written.
    """
    backend.check_request(workers=workers, address=address)
    out = prepare_output_folder(out_dir)
    with _only_sweep_in(out):
        return _run_claimed(sweep, out, backend, workers, resume, progress, address, console)


def _run_claimed(
    sweep: Sweep,
    out: Path,
    backend: SweepBackend,
    workers: int | None,
    resume: bool,
    progress: bool,
    address: str | None,
    console: Console | None,
) -> SweepResult:
    points = sweep.points
    store = SweepResultsFile(out / RESULTS_FILE)
    _claim(out, sweep, resume)
    finished = store.recover() if resume else {}
    wanted = {p.run_id for p in points}
    stale = len(set(finished) - wanted)
    if stale:
        _log.info("%s: %d recorded runs are not in this sweep; left as they are", out, stale)
    todo = [p for p in points if p.run_id not in finished]
    reused = len(points) - len(todo)
    _log.info("sweep: %d runs, %d already finished, %d to run", len(points), reused, len(todo))
    console = console or Console()
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    )
    failed = 0
    fallbacks: dict[str, int] = {}
    with (
        store,
        Progress(*columns, console=console, disable=not progress) as bar,
    ):
        task = bar.add_task("sweep", total=len(points), completed=reused)
        for record in backend.execute(todo, workers=workers, address=address):
            store.append(record)
            finished[record.run_id] = record
            if record.fallback is not None:
                fallbacks[record.fallback] = fallbacks.get(record.fallback, 0) + 1
            if record.failed:
                failed += 1
                _log.warning("run %s %s failed: %s", record.run_id, record.overrides, record.error)
                bar.update(task, description=f"sweep ({failed} failed)")
            bar.advance(task)
    records = tuple(finished[p.run_id] for p in points)
    groups: dict[str, list[RunRecord]] = {}
    for point, record in zip(points, records, strict=True):
        groups.setdefault(point.controller, []).append(record)
    summary = SweepSummary.from_groups(groups)
    _write_json(out / SUMMARY_FILE, summary.to_dict())
    fell_back = sum(fallbacks.values())
    if fell_back:
        why = "; ".join(f"{count} × {reason}" for reason, count in fallbacks.items())
        line = f"batch: {fell_back} of {len(todo)} runs ran one by one, not batched ({why})"
        _log.info("%s", line)
    if progress:
        console.print(summary.table())
        if fell_back:
            console.print(line, markup=False, highlight=False)
    return SweepResult(records, summary, store.path, len(todo), reused, fell_back)


def sweep_command(
    sweep_file: str | Path,
    *,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    out_dir: str | Path,
    resume: bool = False,
    console: Console | None = None,
) -> SweepResult:
    """``roboctl sweep SWEEP.toml --backend local|ray|batch [--workers N] [--address A] --out
    DIR [--resume]``: load, validate and run a sweep with a progress bar and a summary table.

    Raises:
        ScenarioError: For a bad sweep file, an unknown backend, a missing Ray install or an
            output folder that cannot be used (one line per problem).
        ValueError: For ``workers < 1``, ``address`` with the local or batch backend, or
            ``workers`` with the batch backend.
    """
    try:
        chosen = SweepBackend(backend)
    except ValueError as e:
        known = ", ".join(b.value for b in SweepBackend)
        raise ScenarioError([f"backend: unknown backend {backend!r} (known: {known})"]) from e
    sweep = load_sweep(sweep_file)
    try:
        return run_sweep(
            sweep,
            backend=chosen,
            workers=workers,
            out_dir=out_dir,
            resume=resume,
            address=address,
            console=console,
        )
    except ImportError as e:
        raise ScenarioError([f"backend: {e}"]) from e


# ----------------------------------------------------------------------------- internals


@contextmanager
def _only_sweep_in(out: Path) -> Iterator[None]:
    """Hold the folder's sweep lock, or refuse at once if another sweep holds it."""
    fd = os.open(out / LOCK_FILE, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ScenarioError(
                [
                    f"out: another sweep is writing to {out}; wait for it to end or choose "
                    "another folder"
                ]
            ) from None
        yield
    finally:
        os.close(fd)  # closing releases the lock


def _claim(out: Path, sweep: Sweep, resume: bool) -> None:
    """Check ``out`` may take this sweep's results, then record the sweep definition there."""
    results = out / RESULTS_FILE
    manifest = out / MANIFEST_FILE
    for own in (results, manifest, out / SUMMARY_FILE):
        if own.is_dir():
            raise ScenarioError(
                [f"out: {own} is a folder; remove it (the sweep writes a file there)"]
            )
    holds_results = results.exists() and results.stat().st_size > 0
    if not resume and holds_results:
        raise ScenarioError(
            [f"out: {out} already holds sweep results; resume it or choose an empty folder"]
        )
    if resume and holds_results and not manifest.exists():
        raise ScenarioError(
            [
                f"out: {out} holds results but not {MANIFEST_FILE}, the definition that shows "
                "they belong to this sweep; restore it or choose an empty folder"
            ]
        )
    definition = _json_ready(sweep.to_dict())
    if resume and manifest.exists():
        try:
            recorded = json.loads(manifest.read_text())
        except (OSError, ValueError) as e:
            raise ScenarioError([f"out: {manifest} is unreadable ({e}); remove it"]) from e
        if recorded.get("scenario") != definition["scenario"]:
            raise ScenarioError(
                [
                    f"out: {out} holds runs of a sweep with a different base scenario; resume "
                    "with the same base or choose an empty folder"
                ]
            )
    _write_json(manifest, definition)


def _json_ready(data: Mapping[str, Any]) -> Any:
    return json.loads(json.dumps(data))  # tuples -> lists, as a reloaded manifest holds them


def _write_json(path: Path, data: Any) -> None:
    """Write atomically: a crash leaves the old file or the new one, never half of one."""
    replace_file(path, (json.dumps(data, indent=2) + "\n").encode())
