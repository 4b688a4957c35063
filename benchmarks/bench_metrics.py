"""Metrics and report benchmark: summarize and write_report on 5000-tick Panda runs.

Run: python benchmarks/bench_metrics.py [--json]

The runs are 5 s at 1 kHz on the MuJoCo plant (``build_setup`` of the default scenario): the
default joint-space move (PD + gravity) and the free-space line task (the default task law,
Cartesian impedance). Every figure is the median and the 99th percentile of individually
timed calls (the machine is shared and noisy; quote medians). ``write_report`` includes saving
the logs, rendering the PNGs (matplotlib, Agg) and the page.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from roboctl.experiments.metrics import summarize, tool_tracking
from roboctl.experiments.report import write_report
from roboctl.experiments.scenario import Scenario
from roboctl.experiments.setup import build_setup
from roboctl.models import load_robot
from roboctl.runtime.run_log import RunLog


def per_call_us(function: Callable[[], object], calls: int, warmup: int = 2) -> tuple[float, float]:
    """Median and p99 [µs] of ``calls`` individually timed calls (after ``warmup`` calls)."""
    for _ in range(warmup):
        function()
    clock = time.perf_counter_ns
    samples = np.empty(calls)
    for i in range(calls):
        start = clock()
        function()
        samples[i] = clock() - start
    return float(np.median(samples) / 1e3), float(np.percentile(samples, 99) / 1e3)


def run(overrides: dict[str, object]) -> RunLog:
    """The log of the default Panda scenario with ``overrides``."""
    return build_setup(Scenario().with_overrides(overrides)).run().log


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    model = load_robot("panda")
    joint_log = run({"duration": 5.0})
    task_log = run({"duration": 5.0, "reference.task": "line"})
    assert joint_log.steps == task_log.steps == 5000

    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        rows: dict[str, tuple[float, float]] = {
            "summarize, joint run (no model)": per_call_us(lambda: summarize(joint_log), calls=200),
            "summarize, joint run (model: limits)": per_call_us(
                lambda: summarize(joint_log, model), calls=200
            ),
            "tool_tracking, task run (5000 × frame_pose)": per_call_us(
                lambda: tool_tracking(task_log, model), calls=20
            ),
            "summarize, task run (model)": per_call_us(
                lambda: summarize(task_log, model), calls=20
            ),
            "write_report, 1 joint run": per_call_us(
                lambda: write_report(out / "one", {"pd": joint_log}, model, title="bench"),
                calls=5,
                warmup=1,
            ),
            "write_report, joint + task run (5 plots)": per_call_us(
                lambda: write_report(
                    out / "two", {"pd": joint_log, "line": task_log}, model, title="bench"
                ),
                calls=5,
                warmup=1,
            ),
        }

    if args.json:
        result = {name: {"median_us": m, "p99_us": p} for name, (m, p) in rows.items()}
        print(json.dumps(result, indent=2))
        return
    table = Table(
        title="roboctl metrics and reports, 5000-tick Panda runs "
        f"({platform.processor() or platform.machine()})"
    )
    table.add_column("call")
    table.add_column("median [µs]", justify="right")
    table.add_column("p99 [µs]", justify="right")
    for name, (median, p99) in rows.items():
        table.add_row(name, f"{median:,.0f}", f"{p99:,.0f}")
    Console().print(table)


if __name__ == "__main__":
    main()
