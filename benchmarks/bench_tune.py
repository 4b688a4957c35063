"""Tuning benchmark: trials per second, trial times, 1 vs 2 workers, and what pruning saves.

Run: python benchmarks/bench_tune.py [--trials N] [--draws D] [--duration S] [--json]

Workloads (the Panda on the MuJoCo plant, payload U(0, 2) kg drawn per run, ``--draws`` draws
per trial, ``--duration`` simulated seconds per run, TPE seed 0, every gain a factor in
[0.1, 10] on its default, ``torque_limit_ticks<=0``: no commanded torque beyond its
joint's limit):

* ``computed_torque`` — quintic joint move, objective RMS joint error;
* ``osc`` — the line task, objective RMS tool position error.

Per configuration: wall time of the study (the first-run check and, with 2 workers, the
pool's start-up included), trials/s, median and p99 trial time (asked to told), runs
executed, and the time to the stated criterion: the first trial whose best feasible
objective so far is at most 90 % of the defaults' (trial 0; "-" if the budget never gets
there). Pruning: the computed-torque study with the median rule on and off (a constraint
broken on one draw ends a trial either way), runs saved and the wall-time ratio, measured one
after the other in the same process (the machine is shared: compare ratios, not seconds).

With ``--ray``, each workload also runs with 2 workers on a local Ray cluster (started once,
before the first Ray study; its start-up is not in the study's wall time).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from roboctl.experiments.scenario import Scenario
from roboctl.experiments.sweep_backends import SweepBackend
from roboctl.experiments.tune import TuneResult, tune
from roboctl.experiments.tune_command import build_spec, parse_perturbation

#: Criterion: the best feasible objective at most this fraction of the defaults' [-].
CRITERION = 0.9


def workloads(duration: float) -> dict[str, tuple[Scenario, str]]:
    """The studies: law name -> (scenario, objective)."""
    base = {"robot": "panda", "duration": duration}
    return {
        "computed_torque": (
            Scenario.from_dict({**base, "controller": {"name": "computed_torque"}}),
            "rms_joint_error_rad",
        ),
        "osc": (
            Scenario.from_dict(
                {**base, "reference": {"task": "line"}, "controller": {"name": "osc"}}
            ),
            "rms_tool_position_error_mm",
        ),
    }


def study(
    scenario: Scenario,
    objective: str,
    *,
    trials: int,
    draws: int,
    workers: int,
    pruning: bool,
    backend: SweepBackend = SweepBackend.LOCAL,
) -> dict[str, Any]:
    """One study in a fresh folder, and its figures."""
    spec = build_spec(
        scenario,
        objective=objective,
        constraints=["torque_limit_ticks<=0"],
        perturbations=dict([parse_perturbation("plant.payload_kg=uniform:0:2")]),
        draws=draws,
        seed=0,
        pruning=pruning,
    )
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        result = tune(spec, out_dir=out, trials=trials, workers=workers, backend=backend)
        wall = time.perf_counter() - start
    walls = np.array([t.wall_s for t in result.trials if math.isfinite(t.wall_s)])
    return {
        "wall_s": wall,
        "trials_per_s": len(result.trials) / wall,
        "trial_p50_s": float(np.median(walls)),
        "trial_p99_s": float(np.percentile(walls, 99)),
        "runs": result.ran,
        "pruned": sum(t.state == "pruned" for t in result.trials),
        "to_criterion_s": to_criterion(result),
        "best_over_defaults": result.best.values[0] / result.trials[0].values[0]
        if result.best and result.trials[0].values
        else math.nan,
    }


def to_criterion(result: TuneResult) -> float:
    """Seconds from the first trial's start until a trial reaching the criterion was told."""
    first = result.trials[0]
    if not first.values:
        return math.nan
    goal = CRITERION * first.values[0]
    done = [t.started_s + t.wall_s for t in result.trials if t.feasible and t.values[0] <= goal]
    return min(done) if done else math.nan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=8)
    parser.add_argument("--draws", type=int, default=2)
    parser.add_argument("--duration", type=float, default=1.0)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--ray", action="store_true", help="also 2 workers on a local Ray")
    args = parser.parse_args()
    configurations = [(1, True, SweepBackend.LOCAL), (1, False, SweepBackend.LOCAL)]
    configurations.append((2, True, SweepBackend.LOCAL))
    if args.ray:
        import ray

        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        configurations.append((2, True, SweepBackend.RAY))
    rows: dict[str, dict[str, Any]] = {}
    for law, (scenario, objective) in workloads(args.duration).items():
        for workers, pruning, backend in configurations:
            if law == "osc" and not pruning:
                continue  # the pruning ratio is measured on one workload: keep the run short
            ray_mark = " ray" if backend is SweepBackend.RAY else ""
            key = f"{law} w{workers}{'' if pruning else ' no-prune'}{ray_mark}"
            rows[key] = study(
                scenario,
                objective,
                trials=args.trials,
                draws=args.draws,
                workers=workers,
                pruning=pruning,
                backend=backend,
            )
    ct, ct_off = rows["computed_torque w1"], rows["computed_torque w1 no-prune"]
    ratios = {
        "pruning: runs saved [-]": 1 - ct["runs"] / ct_off["runs"],
        "pruning: wall-time speed-up [x]": ct_off["wall_s"] / ct["wall_s"],
        "computed_torque: 2 workers speed-up [x]": ct["wall_s"]
        / rows["computed_torque w2"]["wall_s"],
        "osc: 2 workers speed-up [x]": rows["osc w1"]["wall_s"] / rows["osc w2"]["wall_s"],
    }
    if args.json:
        print(json.dumps({"rows": rows, "ratios": ratios}, indent=2))
        return
    table = Table(title=f"tune: {args.trials} trials x {args.draws} draws, {args.duration} s runs")
    for column in ("study", "wall [s]", "trials/s", "trial p50 [s]", "trial p99 [s]", "runs",
                   "pruned", "to criterion [s]", "best/defaults"):  # fmt: skip
        table.add_column(column, justify="right" if column != "study" else "left")
    for key, r in rows.items():
        table.add_row(
            key,
            f"{r['wall_s']:.2f}",
            f"{r['trials_per_s']:.2f}",
            f"{r['trial_p50_s']:.3f}",
            f"{r['trial_p99_s']:.3f}",
            str(r["runs"]),
            str(r["pruned"]),
            "-" if math.isnan(r["to_criterion_s"]) else f"{r['to_criterion_s']:.2f}",
            f"{r['best_over_defaults']:.3f}",
        )
    console = Console(width=140)
    console.print(table)
    for name, value in ratios.items():
        console.print(f"{name}: {value:.2f}", markup=False)


if __name__ == "__main__":
    main()
