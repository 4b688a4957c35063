"""ILC benchmark: per-tick cost of the learned-feedforward wrapper and per-trial cost of the
learning update, on panda.

Run: python benchmarks/bench_ilc.py [--json]

Every figure is the median and the 99th percentile of many individually timed calls (the
machine is shared and noisy; quote medians). The wrapper is timed against the bare PD+gravity
tick it wraps, so the difference is its overhead. The updates work on a 1.5 s trial at 1 kHz
(1500 ticks × 7 joints), as in tests/runtime/test_trials.py.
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

from roboctl.controllers import PDGains, PDGravityController
from roboctl.controllers.joint.ilc import LearnedFeedforwardController
from roboctl.controllers.joint.ilc_update import IterativeLearningUpdate, LearningLaw
from roboctl.models import robot_description
from roboctl.plants import MujocoPlant
from roboctl.runtime import simulate
from roboctl.trajectories import QuinticTrajectory
from roboctl.types import JointReference, RobotState

CALLS = 20_000
DURATION = 1.5  # [s] per trial
PERIOD = 1e-3  # [s]


def per_call_us(function: Callable[[], object], calls: int = CALLS) -> tuple[float, float]:
    """Median and p99 [µs] of ``calls`` individually timed calls (after a warm-up)."""
    for _ in range(min(1000, calls)):
        function()
    clock = time.perf_counter_ns
    samples = np.empty(calls)
    for i in range(calls):
        start = clock()
        function()
        samples[i] = clock() - start
    return float(np.median(samples) / 1e3), float(np.percentile(samples, 99) / 1e3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    description = robot_description("panda")
    model = description.build_model()
    gains = PDGains.critically_damped(model)
    feedback = PDGravityController(model, gains)
    ticks = round(DURATION / PERIOD)
    rng = np.random.default_rng(0)
    table = rng.uniform(-1.0, 1.0, (ticks, model.dof))
    wrapped = LearnedFeedforwardController(feedback, table, PERIOD)
    q = model.home + rng.uniform(-0.2, 0.2, model.dof)
    state = RobotState(t=0.7, q=q, v=rng.uniform(-1, 1, model.dof))
    reference = JointReference(t=0.7, q=model.home, v=np.zeros(model.dof), a=np.zeros(model.dof))

    rows: dict[str, tuple[float, float]] = {
        "PD+gravity tick (bare)": per_call_us(lambda: feedback.compute(state, reference)),
        "PD+gravity + learned feedforward tick": per_call_us(
            lambda: wrapped.compute(state, reference)
        ),
    }

    # One real trial to learn from: the Panda with 20 % heavier links.
    signs = np.where(np.arange(model.dof) % 2 == 0, 1.0, -1.0)
    motion = QuinticTrajectory(model.home, model.home + 0.4 * signs, duration=1.0)
    plant = MujocoPlant(description, mass_scale=1.2)
    log = simulate(plant, feedback, motion, duration=DURATION, control_period=PERIOD)
    u = np.zeros((ticks, model.dof))
    for law in LearningLaw:
        for cutoff in (10.0, None):
            update = IterativeLearningUpdate.matched_to_pd(gains, law=law, cutoff_hz=cutoff)
            name = f"{law.name}-type update, {'Q 10 Hz' if cutoff else 'no Q'} (per trial)"
            rows[name] = per_call_us(
                lambda update=update: update.next_feedforward(u, log), calls=300
            )
    update = IterativeLearningUpdate.matched_to_pd(gains)
    rows["whole 1.5 s trial, MuJoCo 1 kHz, ILC wrapper (per trial)"] = per_call_us(
        lambda: simulate(plant, wrapped, motion, duration=DURATION, control_period=PERIOD),
        calls=10,
    )

    if args.json:
        print(json.dumps({k: {"median_us": m, "p99_us": p} for k, (m, p) in rows.items()}))
        return
    table_out = Table(title=f"roboctl ILC on panda ({platform.processor() or platform.machine()})")
    table_out.add_column("call")
    table_out.add_column("median [µs]", justify="right")
    table_out.add_column("p99 [µs]", justify="right")
    for name, (median, p99) in rows.items():
        table_out.add_row(name, f"{median:.2f}", f"{p99:.2f}")
    Console().print(table_out)


if __name__ == "__main__":
    main()
