"""Sweep benchmark: local-backend throughput with 1 and 2 workers, and the harness's overhead;
with ``--robustness``, the batch backend against the two-worker pool instead.

Run: python benchmarks/bench_sweep.py [--runs N] [--repeats R] [--duration S] [--json]
     python benchmarks/bench_sweep.py --robustness [--repeats R] [--json]

``--robustness``: wall time of the 48-run robustness sweep (``examples/sweeps/robustness.toml``:
Panda, 2 s, four laws, Kalman estimator, encoder quantisation, safety layer) on the batch
backend and on the local pool with two workers, alternating, each ``run_sweep`` in a fresh
Python process (timed inside it, from the call to its return: both pay their cold imports,
e.g. python-control for the H∞ law, the pool once per worker); the medians of ``--repeats``
and their ratio, the batch's fallbacks, and whether every record's deterministic metrics
are equal between the two (they must be: exactly).

The workload is the Panda on the MuJoCo plant (1 kHz, Gaz friction, encoder noise), PD +
gravity and computed torque, ``--duration`` simulated seconds per run. Figures:

* per-call rows (median and p99 [µs]): ``run_scenario`` alone in this process; validating one
  sweep point; appending one record to the results file (write + flush + fsync).
* steady-state throughput [runs/s] of ``run_sweep`` on the local process pool: the parent
  time-stamps every record as it is appended, and the rate is taken between the first and
  the last completion after the first ``workers`` ones (the pool's start-up and warm-up are
  left out; they are reported on their own as the time to the first result). The end-to-end
  rate, start-up included, is shown too.
* harness overhead per run: the steady-state time per run with one worker over the time of
  ``run_scenario`` alone, measured in the same repeat (the load of that moment), and the
  parent process's CPU time per run (the part of the harness that does not depend on the
  machine's load: receiving, the fsync-ed append, bookkeeping).

The machine is shared: each figure is the median of ``--repeats`` repeats, in-process,
1 worker and 2 workers interleaved so that all three see the same load.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from roboctl.experiments.scenario import Scenario, run_scenario
from roboctl.experiments.sweep import Sweep
from roboctl.experiments.sweep_backends import SweepBackend
from roboctl.experiments.sweep_record import RunRecord
from roboctl.experiments.sweep_results import SweepResultsFile
from roboctl.experiments.sweep_runner import run_sweep


def per_call_us(function: Callable[[], object], calls: int, warmup: int = 3) -> tuple[float, float]:
    """Median and p99 [µs] of ``calls`` individually timed calls (after a warm-up)."""
    for _ in range(warmup):
        function()
    clock = time.perf_counter_ns
    samples = np.empty(calls)
    for i in range(calls):
        start = clock()
        function()
        samples[i] = clock() - start
    return float(np.median(samples) / 1e3), float(np.percentile(samples, 99) / 1e3)


def sweep_of(base: Scenario, runs: int) -> Sweep:
    """``runs`` runs: two controllers x runs/2 seeds (sensor noise makes seeds differ)."""
    return Sweep(
        base=base, grid={"controller.name": ["pd_gravity", "computed_torque"]}, seeds=runs // 2
    )


def timed_sweep(sweep: Sweep, workers: int) -> dict[str, float]:
    """One local sweep into a fresh folder, every append time-stamped (benchmark-only hook)."""
    stamps: list[float] = []
    original = SweepResultsFile.append

    def append(self: SweepResultsFile, record: RunRecord) -> None:
        original(self, record)
        stamps.append(time.perf_counter())

    SweepResultsFile.append = append  # type: ignore[method-assign]
    try:
        with tempfile.TemporaryDirectory() as out:
            start, cpu = time.perf_counter(), time.process_time()
            run_sweep(
                sweep, backend=SweepBackend.LOCAL, workers=workers, out_dir=out, progress=False
            )
            wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    finally:
        SweepResultsFile.append = original  # type: ignore[method-assign]
    steady = stamps[workers - 1 :]  # from the last of the first `workers` completions on
    return {
        "steady_runs_per_s": (len(steady) - 1) / (steady[-1] - steady[0]),
        "end_to_end_runs_per_s": len(stamps) / wall,
        "first_result_s": stamps[0] - start,
        "parent_cpu_us_per_run": cpu / len(stamps) * 1e6,
    }


ROBUSTNESS = Path(__file__).resolve().parents[1] / "examples" / "sweeps" / "robustness.toml"

#: The child that runs one sweep and reports its wall time and records (one JSON line).
CHILD = """
import json, sys, tempfile, time
from roboctl.experiments.sweep import load_sweep
from roboctl.experiments.sweep_backends import SweepBackend
from roboctl.experiments.sweep_runner import run_sweep
sweep = load_sweep(sys.argv[1])
sweep.points
workers = int(sys.argv[3]) or None
with tempfile.TemporaryDirectory() as out:
    start = time.perf_counter()
    result = run_sweep(sweep, backend=SweepBackend(sys.argv[2]), workers=workers, out_dir=out,
                       progress=False)
    wall = time.perf_counter() - start
records = {r.run_id: [r.error, r.deterministic_metrics()] for r in result.records}
print(json.dumps({"wall_s": wall, "fell_back": result.fell_back, "records": records}))
"""


def sweep_in_child(backend: str, workers: int) -> dict[str, Any]:
    """One robustness sweep in a fresh process (``workers`` 0: the backend's default)."""
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(ROBUSTNESS), backend, str(workers)],
        capture_output=True, text=True, check=True,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1"},
    )  # fmt: skip
    result: dict[str, Any] = json.loads(done.stdout.splitlines()[-1])
    return result


def robustness(repeats: int, as_json: bool) -> None:
    """The batch backend against the two-worker local pool on the robustness sweep."""
    walls: dict[str, list[float]] = {"batch": [], "local x2": []}
    equal, fell_back, runs = [], [], 0
    for _ in range(repeats):
        batch = sweep_in_child("batch", 0)
        pool = sweep_in_child("local", 2)
        walls["batch"].append(batch["wall_s"])
        walls["local x2"].append(pool["wall_s"])
        equal.append(batch["records"] == pool["records"])
        fell_back.append(batch["fell_back"])
        runs = len(pool["records"])
    ratio = statistics.median(p / b for b, p in zip(walls["batch"], walls["local x2"], strict=True))
    results = {
        "runs": runs,
        "wall_s": walls,
        "median_wall_s": {k: statistics.median(v) for k, v in walls.items()},
        "speedup_batch_over_pool": ratio,
        "records_equal": equal,
        "batch_fell_back": fell_back,
        "cpu_count": os.cpu_count(),
        "load_average": os.getloadavg(),
    }
    if as_json:
        print(json.dumps(results))
        return
    console = Console()
    table = Table(title=f"robustness sweep ({runs} runs), wall time, medians of {repeats}")
    for column in ("backend", "median [s]", "repeats [s]"):
        table.add_column(column, justify="left" if column == "backend" else "right")
    for name, values in walls.items():
        table.add_row(
            name, f"{statistics.median(values):.2f}", " ".join(f"{v:.2f}" for v in values)
        )
    console.print(table)
    console.print(
        f"batch / two-worker pool: {ratio:.2f}× faster (median of per-repeat ratios); "
        f"records equal in every repeat: {all(equal)}; batch fallbacks: {fell_back}\n"
        f"load average after the run: {', '.join(f'{x:.2f}' for x in os.getloadavg())} "
        f"on {os.cpu_count()} cores"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=32, help="runs per sweep (even)")
    parser.add_argument("--repeats", type=int, default=3, help="repeats (medians are quoted)")
    parser.add_argument("--duration", type=float, default=2.0, help="simulated s per run")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--robustness", action="store_true", help="batch backend vs the 2-worker pool instead"
    )
    args = parser.parse_args()
    if args.robustness:
        robustness(args.repeats, args.json)
        return

    base = Scenario.from_dict(
        {"robot": "panda", "duration": args.duration, "sensors": {"encoder_noise_rad": 1e-5}}
    )
    sweep = sweep_of(base, args.runs)
    sweep.points  # noqa: B018 - validate outside the timed sweeps (timed on its own below)

    scenarios = iter([p.scenario for p in sweep.points] * 2)
    run_alone = per_call_us(lambda: run_scenario(next(scenarios)), calls=args.runs)
    validate = per_call_us(
        lambda: base.with_overrides({"controller.name": "computed_torque", "seed": 7}), calls=200
    )
    with tempfile.TemporaryDirectory() as folder:
        record = RunRecord("0" * 16, {"seed": 1}, run_scenario(base).metrics, None, 0.1)
        with SweepResultsFile(Path(folder) / "results.jsonl") as store:
            append = per_call_us(lambda: store.append(record), calls=500)

    alone_s: list[float] = []
    samples: dict[int, list[dict[str, float]]] = {1: [], 2: []}
    for _ in range(args.repeats):
        start = time.perf_counter()
        for point in sweep.points:
            run_scenario(point.scenario)
        alone_s.append((time.perf_counter() - start) / args.runs)
        for workers in samples:
            samples[workers].append(timed_sweep(sweep, workers))

    def median(workers: int, key: str) -> float:
        return statistics.median(s[key] for s in samples[workers])

    scaling = statistics.median(
        two["steady_runs_per_s"] / one["steady_runs_per_s"]
        for one, two in zip(samples[1], samples[2], strict=True)
    )
    overhead = statistics.median(
        1 / (one["steady_runs_per_s"] * alone) - 1
        for one, alone in zip(samples[1], alone_s, strict=True)
    )
    results: dict[str, Any] = {
        "run_scenario_us": run_alone,
        "validate_point_us": validate,
        "append_fsync_us": append,
        "run_scenario_alone_ms_per_repeat": [x * 1e3 for x in alone_s],
        "samples": samples,
        "scaling_2_over_1": scaling,
        "overhead_fraction": overhead,
        "cpu_count": os.cpu_count(),
        "load_average": os.getloadavg(),
    }
    if args.json:
        print(json.dumps(results))
        return
    console = Console()
    table = Table(title=f"sweep harness, per call (panda, MuJoCo, {args.duration} s per run)")
    for column in ("operation", "median [µs]", "p99 [µs]"):
        table.add_column(column, justify="left" if column == "operation" else "right")
    for name, (mid, p99) in (
        ("run_scenario alone", run_alone),
        ("validate one point (with_overrides)", validate),
        ("append one record (write+flush+fsync)", append),
    ):
        table.add_row(name, f"{mid:,.1f}", f"{p99:,.1f}")
    console.print(table)
    table = Table(title=f"local backend, {args.runs} runs, medians of {args.repeats} repeats")
    for column in (
        "workers",
        "steady [runs/s]",
        "end to end [runs/s]",
        "first result [s]",
        "parent CPU/run [µs]",
    ):
        table.add_column(column, justify="right")
    for workers in samples:
        table.add_row(
            str(workers),
            f"{median(workers, 'steady_runs_per_s'):.2f}",
            f"{median(workers, 'end_to_end_runs_per_s'):.2f}",
            f"{median(workers, 'first_result_s'):.2f}",
            f"{median(workers, 'parent_cpu_us_per_run'):,.0f}",
        )
    console.print(table)
    console.print(
        f"scaling 2 workers / 1 worker (steady state): {scaling:.2f}× (target ≥ 1.7×)\n"
        f"harness overhead per run (1 worker vs run_scenario alone, "
        f"{statistics.median(alone_s) * 1e3:.1f} ms): {100 * overhead:+.1f} % (target < 5 %)\n"
        f"load average after the run: {', '.join(f'{x:.2f}' for x in os.getloadavg())} "
        f"on {os.cpu_count()} cores"
    )


if __name__ == "__main__":
    main()
