"""Joint-trajectory benchmark: per-sample cost of every joint trajectory on panda (7 joints).

Run: python benchmarks/bench_trajectories.py [--json]

``sample(t)`` runs every control tick, so each row is the median and the 99th percentile of
many individually timed calls at times spread over the motion (the machine is shared and
noisy; quote medians). For comparison, the last row asks scipy's ``CubicSpline`` for q, q̇ and
q̈ at one time, which ``SplineTrajectory`` avoids by evaluating the cubics itself. The
build column times building each trajectory with the panda's limits checked.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Callable

import numpy as np
from rich.console import Console
from rich.table import Table
from scipy.interpolate import CubicSpline

from roboctl.models import load_robot
from roboctl.trajectories.cubic import CubicTrajectory
from roboctl.trajectories.fourier import FourierTrajectory
from roboctl.trajectories.minimum_jerk import MinimumJerkTrajectory
from roboctl.trajectories.quintic import QuinticTrajectory
from roboctl.trajectories.sinusoid import SinusoidTrajectory
from roboctl.trajectories.spline import SplineTrajectory
from roboctl.trajectories.trajectory import Trajectory
from roboctl.trajectories.trapezoidal import TrapezoidalTrajectory

CALLS = 20_000


def per_call_us(function: Callable[[float], object], times: np.ndarray) -> tuple[float, float]:
    """Median and p99 [µs] of one timed call per entry of ``times`` (after a warm-up)."""
    for t in times[:1000]:
        function(t)
    clock = time.perf_counter_ns
    samples = np.empty(times.size)
    for i, t in enumerate(times.tolist()):
        start = clock()
        function(t)
        samples[i] = clock() - start
    return float(np.median(samples) / 1e3), float(np.percentile(samples, 99) / 1e3)


def construction_ms(build: Callable[[], Trajectory], repeats: int = 20) -> float:
    """Median time [ms] to build a trajectory (limit check included)."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        build()
        samples.append(time.perf_counter() - start)
    return float(np.median(samples) * 1e3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    panda = load_robot("panda")
    home, limits = panda.home, panda.limits
    rng = np.random.default_rng(0)
    goal = home + rng.uniform(-0.4, 0.4, 7)
    via_times = np.linspace(0.0, 10.0, 11)
    via_points = home + rng.uniform(-0.2, 0.2, (11, 7))
    via_points[0], via_points[-1] = home, goal
    builders: dict[str, Callable[[], Trajectory]] = {
        "CubicTrajectory": lambda: CubicTrajectory(
            home, goal, 2.0, v_start=0.1, v_goal=-0.1, limits=limits
        ),
        "QuinticTrajectory": lambda: QuinticTrajectory(
            home, goal, 2.0, v_start=0.1, a_goal=0.2, limits=limits
        ),
        "MinimumJerkTrajectory": lambda: MinimumJerkTrajectory.within_limits(home, goal, limits),
        "TrapezoidalTrajectory": lambda: TrapezoidalTrajectory.within_limits(home, goal, limits),
        "SplineTrajectory (10 segments)": lambda: SplineTrajectory(
            via_times, via_points, limits=limits
        ),
        "SinusoidTrajectory": lambda: SinusoidTrajectory(home, 0.1, 0.5, limits=limits),
        "FourierTrajectory (5 harmonics)": lambda: FourierTrajectory.random_within_limits(
            limits, 5, 0.1, 0
        ),
    }
    rows: dict[str, tuple[float, float, float]] = {}
    for name, build in builders.items():
        trajectory = build()
        end = trajectory.duration if np.isfinite(trajectory.duration) else 10.0
        times = rng.uniform(0.0, end, CALLS)
        median, p99 = per_call_us(trajectory.sample, times)
        rows[name] = (median, p99, construction_ms(build))

    spline = CubicSpline(via_times, via_points, axis=0, bc_type="clamped")
    median, p99 = per_call_us(
        lambda t: (spline(t), spline(t, 1), spline(t, 2)), rng.uniform(0.0, 10.0, CALLS)
    )
    rows["scipy CubicSpline q, q̇, q̈ (baseline)"] = (median, p99, float("nan"))

    if args.json:
        result = {
            name: {"median_us": m, "p99_us": p, "construction_ms": c}
            for name, (m, p, c) in rows.items()
        }
        print(json.dumps(result, indent=2))
        return
    table = Table(
        title=f"joint trajectories, panda, sample(t) ({platform.processor() or platform.machine()})"
    )
    table.add_column("trajectory")
    table.add_column("median [µs]", justify="right")
    table.add_column("p99 [µs]", justify="right")
    # "[ms]" would be read as rich markup; escape the bracket.
    table.add_column("build \\[ms]", justify="right")
    for name, (median, p99, build_ms) in rows.items():
        table.add_row(
            name, f"{median:.2f}", f"{p99:.2f}", "" if np.isnan(build_ms) else f"{build_ms:.2f}"
        )
    Console().print(table)


if __name__ == "__main__":
    main()
