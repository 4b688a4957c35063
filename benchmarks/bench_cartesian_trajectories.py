"""Cartesian and online trajectory benchmark: per-sample cost of line, circle and pose-sequence
references, and of one OnlineTrajectory (ruckig) control cycle on panda (7 joints).

Run: python benchmarks/bench_cartesian_trajectories.py [--json]

Every figure is the median and the 99th percentile of many individually timed calls (the
machine is shared and noisy; quote medians). Cartesian samples are taken at pseudo-random
times spread over the motion; online cycles advance the state by one 1 ms cycle while moving.
"""

from __future__ import annotations

import argparse
import itertools
import json
import platform
from collections.abc import Callable

import numpy as np
import pinocchio as pin
from rich.console import Console
from rich.table import Table

from _timing import per_call_us
from roboctl.models import load_robot
from roboctl.trajectories.cartesian import (
    CircleOrientation,
    CircleTrajectory,
    LineTrajectory,
    PoseSequenceTrajectory,
    QuinticScaling,
    TrapezoidalScaling,
)
from roboctl.trajectories.online import OnlineTrajectory

DT = 1e-3  # [s] control period of the online generator


def sampler(
    trajectory: LineTrajectory | CircleTrajectory | PoseSequenceTrajectory,
) -> Callable[[], object]:
    """Samples ``trajectory`` at a fixed pseudo-random sequence of times over its motion."""
    times = itertools.cycle(
        np.random.default_rng(0).uniform(0.0, trajectory.duration, 4096).tolist()
    )
    return lambda: trajectory.sample(next(times))


class OnlineCycle:
    """One control cycle of an OnlineTrajectory moving between two far-apart targets; a new
    target is set only when a motion ends (rare: one cycle in ~1000)."""

    def __init__(self, retarget_every_cycle: bool = False) -> None:
        model = load_robot("panda")
        lo, hi = model.limits.position_min, model.limits.position_max
        self.targets = [lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo)]
        self.trajectory = OnlineTrajectory(model.limits, model.home, DT)
        self.k = 0
        self.which = 0
        self.retarget_every_cycle = retarget_every_cycle
        self.rng = np.random.default_rng(1)
        self.trajectory.set_target(self.targets[0])

    def __call__(self) -> object:
        self.k += 1
        t = self.k * DT
        if self.retarget_every_cycle:
            # A streamed target (teleoperation): a fresh ruckig calculation every cycle.
            self.trajectory.set_target(self.targets[self.which] + self.rng.uniform(-0.05, 0.05, 7))
        elif t >= self.trajectory.duration:
            self.which = 1 - self.which
            self.trajectory.set_target(self.targets[self.which])
        return self.trajectory.sample(t)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    model = load_robot("panda")
    start = model.frame_pose(model.home)
    goal = pin.SE3(start.rotation @ pin.exp3(np.array([0.3, -0.5, 0.8])), start.translation + 0.2)
    rng = np.random.default_rng(2)
    waypoints = [start] + [
        pin.SE3(pin.exp3(rng.normal(size=3)), start.translation + rng.uniform(-0.2, 0.2, 3))
        for _ in range(4)
    ]
    circle = dict(
        center=start.translation, axis=[0, 0, 1], radius=0.1, start_angle=0.0,
        sweep_angle=2 * np.pi, rotation=start.rotation,
    )  # fmt: skip

    rows: dict[str, tuple[float, float]] = {
        "LineTrajectory.sample (quintic)": per_call_us(
            sampler(LineTrajectory(start, goal, QuinticScaling(2.0)))
        ),
        "LineTrajectory.sample (trapezoidal)": per_call_us(
            sampler(LineTrajectory(start, goal, TrapezoidalScaling(2.0)))
        ),
        "CircleTrajectory.sample (fixed orientation)": per_call_us(
            sampler(CircleTrajectory(**circle, scaling=QuinticScaling(2.0)))  # type: ignore[arg-type]
        ),
        "CircleTrajectory.sample (tangent orientation)": per_call_us(
            sampler(
                CircleTrajectory(
                    **circle,  # type: ignore[arg-type]
                    scaling=QuinticScaling(2.0),
                    orientation=CircleOrientation.TANGENT,
                )
            )
        ),
        "PoseSequenceTrajectory.sample (5 poses)": per_call_us(
            sampler(PoseSequenceTrajectory(waypoints, [0.5, 0.7, 0.6, 0.8]))
        ),
        "OnlineTrajectory cycle, moving (panda, 1 ms)": per_call_us(OnlineCycle()),
        "OnlineTrajectory set_target + cycle (re-plan every cycle)": per_call_us(
            OnlineCycle(retarget_every_cycle=True), calls=5000
        ),
    }

    if args.json:
        print(
            json.dumps({n: {"median_us": m, "p99_us": p} for n, (m, p) in rows.items()}, indent=2)
        )
        return
    table = Table(
        title=f"roboctl trajectories on panda ({platform.processor() or platform.machine()})"
    )
    table.add_column("call")
    table.add_column("median [µs]", justify="right")
    table.add_column("p99 [µs]", justify="right")
    for name, (median, p99) in rows.items():
        table.add_row(name, f"{median:.2f}", f"{p99:.2f}")
    Console().print(table)


if __name__ == "__main__":
    main()
