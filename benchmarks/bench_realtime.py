"""Real-time benchmark: the multi-rate executor paced by the wall clock, and bare pacing loops.

Run: python benchmarks/bench_realtime.py [--duration S] [--repeats N] [--pacing P]
     [--fifo-priority P] [--no-fifo] [--json]

Sections:

(a) computed torque on the panda MuJoCo plant (published friction) at 1 kHz, in real time for
    ``--duration`` s, through ``real_time_run`` (the ``roboctl rt`` path: the registry's
    ``computed_torque`` is ``ComputedTorqueController(model,
    ComputedTorqueController.default_gains(model), friction=...)``, behind the safety layer;
    a 500 Hz motion layer feeds it): deadline misses, period error p50/p99/max, compute p99;
(b) a bare loop (no work) at 1 kHz for ``--duration`` s under each pacing: BUSY_WAIT, SLEEP,
    HYBRID, then BUSY_WAIT and HYBRID under SCHED_FIFO (skipped with ``--no-fifo``; needs root
    or CAP_SYS_NICE; the busy-waiting one holds a core at 95 % for the run) — ``--repeats`` runs
    each, interleaved, figures are medians over them;
(c) PD + gravity at 10 kHz on the panda MuJoCo plant (0.1 ms step) for ``min(duration, 3)`` s:
    overrun percentage, plus the same run in simulated time for its compute budget;
(d) the per-tick cost of ``simulate`` against the executor it wraps, in simulated time.

The machine is shared: quote medians, and rerun when the load is high (printed at the top).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable

import numpy as np
from rich.console import Console
from rich.table import Table

from roboctl.controllers import PDGains, PDGravityController
from roboctl.experiments.realtime import real_time_run
from roboctl.models import robot_description
from roboctl.plants import MujocoPlant
from roboctl.runtime import simulate
from roboctl.runtime.executor import (
    ControllerLayer,
    Handover,
    LayerRole,
    MultiRateExecutor,
    ScheduledLayer,
    TrajectoryLayer,
)
from roboctl.runtime.pacing import (
    Pacer,
    PacingStrategy,
    RealTimeOptions,
    real_time_process,
    rt_throttling_share,
)
from roboctl.trajectories import QuinticTrajectory

FIFO_PRIORITY = 10


def per_call_us(function: Callable[[], object], calls: int) -> tuple[float, float]:
    """Median and p99 [µs] of ``calls`` individually timed calls (after a warm-up)."""
    for _ in range(min(calls, 100)):
        function()
    clock = time.perf_counter_ns
    samples = np.empty(calls)
    for i in range(calls):
        start = clock()
        function()
        samples[i] = clock() - start
    return float(np.median(samples) / 1e3), float(np.percentile(samples, 99) / 1e3)


def bare_loop(
    strategy: PacingStrategy, duration: float, fifo: int | None, rate_hz: float = 1000.0
) -> dict[str, float]:
    """A loop that only waits for its deadlines (skipping the ones it missed), like the
    executor's with no layers: misses, period error and wake-up latency [µs]."""
    period = round(1e9 / rate_hz)
    ticks = round(duration * rate_hz)
    pacer = Pacer(strategy)
    clock = time.perf_counter_ns
    wake = np.zeros(ticks, dtype=np.int64)
    ran = np.zeros(ticks, dtype=bool)
    with real_time_process(RealTimeOptions(pacing=strategy, fifo_priority=fifo)) as applied:
        t0 = clock() + period
        k = misses = 0
        while k < ticks:
            wake[k] = pacer.wait_until(t0 + k * period)
            ran[k] = True
            end = clock()
            k += 1
            while k < ticks and t0 + k * period < end:
                k += 1
                misses += 1
    woke = wake[ran]
    error_us = np.abs(np.diff(woke) - period) / 1e3
    latency_us = (woke - (t0 + np.flatnonzero(ran) * period)) / 1e3
    return {
        "fifo_applied": float(applied.fifo_priority is not None),
        "deadline_misses": float(misses),
        "period_error_us_p50": float(np.median(error_us)),
        "period_error_us_p99": float(np.percentile(error_us, 99)),
        "period_error_us_max": float(error_us.max()),
        "latency_us_p50": float(np.median(latency_us)),
        "latency_us_p99": float(np.percentile(latency_us, 99)),
    }


def median_of(runs: list[dict[str, float]]) -> dict[str, float]:
    """Each figure's median over repeated runs."""
    return {key: float(np.median([run[key] for run in runs])) for key in runs[0]}


def servo_10khz(duration: float, pacing: PacingStrategy, fifo: int | None) -> dict[str, object]:
    """PD + gravity at 10 kHz on MuJoCo (0.1 ms step), in real time and in simulated time."""
    description = robot_description("panda")
    model = description.build_model()
    plant = MujocoPlant(description, timestep=1e-4, friction=description.friction)
    controller = PDGravityController(model, PDGains.critically_damped(model))
    trajectory = QuinticTrajectory(model.home, model.home + 0.2, duration / 2)
    executor = MultiRateExecutor(
        plant,
        [
            ScheduledLayer(LayerRole.MOTION, TrajectoryLayer(trajectory, lead_s=2e-3), 500.0),
            ScheduledLayer(LayerRole.SERVO, ControllerLayer(controller), 10_000.0, Handover.LINEAR),
        ],
    )
    options = RealTimeOptions(pacing=pacing, fifo_priority=fifo)
    real = executor.run(duration, q0=model.home, real_time=options)
    simulated = executor.run(duration, q0=model.home)
    overall = real.timing.overall
    scheduled = overall.ticks + overall.deadline_misses
    return {
        "real_time": real.to_dict(),
        "simulated": simulated.to_dict(),
        "missed_percent": 100.0 * overall.deadline_misses / scheduled,
        "overrun_percent": 100.0 * overall.overruns / max(overall.ticks, 1),
    }


def executor_overhead(duration: float = 1.0) -> dict[str, tuple[float, float]]:
    """Per-tick wall time [µs] (median and p99 over 20 runs) of simulate vs the executor."""
    description = robot_description("panda")
    model = description.build_model()
    plant = MujocoPlant(description)
    controller = PDGravityController(model, PDGains.critically_damped(model))
    trajectory = QuinticTrajectory(model.home, model.home + 0.2, duration / 2)
    executor = MultiRateExecutor(
        plant,
        [
            ScheduledLayer(LayerRole.MOTION, TrajectoryLayer(trajectory), 1000.0),
            ScheduledLayer(LayerRole.SERVO, ControllerLayer(controller), 1000.0),
        ],
    )
    ticks = round(duration * 1000)

    def run_simulate() -> object:
        return simulate(plant, controller, trajectory, duration=duration)

    def run_executor() -> object:
        return executor.run(duration, q0=model.home)

    rows = {}
    for name, run in (("simulate()", run_simulate), ("MultiRateExecutor.run", run_executor)):
        median, p99 = per_call_us(run, calls=20)
        rows[f"tick, {name} (1 kHz, MuJoCo, logged)"] = (median / ticks, p99 / ticks)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="seconds per run (a, b)")
    parser.add_argument("--repeats", type=int, default=1, help="runs of each bare loop (b)")
    parser.add_argument(
        "--pacing",
        choices=[p.name for p in PacingStrategy],
        default=PacingStrategy.BUSY_WAIT.name,
        help="pacing of the executor runs (a, c)",
    )
    parser.add_argument("--no-fifo", action="store_true", help="skip the SCHED_FIFO loops (b)")
    parser.add_argument(
        "--fifo-priority", type=int, default=None, help="SCHED_FIFO priority of the runs (a, c)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    pacing = PacingStrategy[args.pacing]
    duration = args.duration
    load = os.getloadavg()

    computed_torque = real_time_run(
        "panda",
        "computed_torque",
        rate_hz=1000.0,
        duration_s=duration,
        pacing=pacing,
        fifo_priority=args.fifo_priority,
    )
    configurations = [
        ("BUSY_WAIT", PacingStrategy.BUSY_WAIT, None),
        ("SLEEP", PacingStrategy.SLEEP, None),
        ("HYBRID", PacingStrategy.HYBRID, None),
    ]
    if not args.no_fifo:
        configurations.append(("BUSY_WAIT + SCHED_FIFO", PacingStrategy.BUSY_WAIT, FIFO_PRIORITY))
        configurations.append(("HYBRID + SCHED_FIFO", PacingStrategy.HYBRID, FIFO_PRIORITY))
    runs: dict[str, list[dict[str, float]]] = {name: [] for name, _, _ in configurations}
    for _ in range(max(args.repeats, 1)):  # interleaved, so a burst of load hits all alike
        for name, strategy, fifo in configurations:
            runs[name].append(bare_loop(strategy, duration, fifo))
    bare = {name: median_of(samples) for name, samples in runs.items()}
    servo = servo_10khz(min(duration, 3.0), pacing, args.fifo_priority)
    overhead = executor_overhead()

    result = {
        "machine": platform.processor() or platform.machine(),
        "load_average_1min": load[0],
        "rt_throttling_share": rt_throttling_share(),
        "a_computed_torque_1khz": computed_torque,
        "b_bare_loop_1khz": bare,
        "c_pd_gravity_10khz": servo,
        "d_tick_cost_us": {
            name: {"median_us": m, "p99_us": p} for name, (m, p) in overhead.items()
        },
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return
    console = Console(width=120)
    console.print(
        f"load average {load[0]:.2f} on {os.cpu_count()} CPUs; RT throttling share "
        f"{rt_throttling_share()}; {duration:g} s runs, pacing {pacing.name}, SCHED_FIFO "
        f"{computed_torque['fifo_priority']} (a, c)"
    )
    table = Table(title="(a) computed torque, panda MuJoCo, 1 kHz real time")
    for column in ("layer", "ticks", "misses", "overruns", "period err p50 [µs]",
                   "p99 [µs]", "max [µs]", "compute p50 [µs]", "compute p99 [µs]"):  # fmt: skip
        table.add_column(column, justify="right")
    layers: dict[str, dict[str, object]] = computed_torque["layers"]  # type: ignore[assignment]
    for name, row in [("tick", computed_torque), *layers.items()]:
        table.add_row(name, *(_fmt(row[key]) for key in (
            "ticks", "deadline_misses", "overruns", "period_error_us_p50", "period_error_us_p99",
            "period_error_us_max", "compute_us_p50", "compute_us_p99")))  # fmt: skip
    console.print(table)

    table = Table(title=f"(b) bare loop at 1 kHz, median of {args.repeats} run(s)")
    for column in ("pacing", "misses", "period err p50 [µs]", "p99 [µs]", "max [µs]",
                   "latency p50 [µs]", "latency p99 [µs]"):  # fmt: skip
        table.add_column(column, justify="right")
    for name, row in bare.items():
        label = name if row["fifo_applied"] or "FIFO" not in name else name + " (refused)"
        table.add_row(label, *(_fmt(row[key]) for key in (
            "deadline_misses", "period_error_us_p50", "period_error_us_p99",
            "period_error_us_max", "latency_us_p50", "latency_us_p99")))  # fmt: skip
    console.print(table)

    table = Table(title="(c) PD + gravity, panda MuJoCo 0.1 ms, 10 kHz servo + 500 Hz motion")
    for column in ("run", "ticks", "missed", "overruns", "period err p99 [µs]",
                   "tick compute p50 [µs]", "tick compute p99 [µs]", "servo p99 [µs]"):  # fmt: skip
        table.add_column(column, justify="right")
    for name in ("real_time", "simulated"):
        row: dict[str, object] = servo[name]  # type: ignore[assignment]
        servo_row: dict[str, object] = row["layers"]["servo"]  # type: ignore[index]
        table.add_row(name, *(_fmt(row[key]) for key in (
            "ticks", "deadline_misses", "overruns", "period_error_us_p99", "compute_us_p50",
            "compute_us_p99")), _fmt(servo_row["compute_us_p99"]))  # fmt: skip
    console.print(table)
    console.print(
        f"10 kHz: {servo['missed_percent']:.1f} % of ticks missed, "
        f"{servo['overrun_percent']:.1f} % of executed ticks overran"
    )

    table = Table(title="(d) per-tick cost in simulated time")
    table.add_column("call")
    table.add_column("median [µs]", justify="right")
    table.add_column("p99 [µs]", justify="right")
    for name, (median, p99) in overhead.items():
        table.add_row(name, f"{median:.2f}", f"{p99:.2f}")
    console.print(table)


def _fmt(value: object) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


if __name__ == "__main__":
    main()
