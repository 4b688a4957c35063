"""Ratio benchmark: every registered law, both plants' step and the closed loop, each as a
multiple of a bare ``pin.rnea`` call timed in the same run (panda).

Run: python benchmarks/bench_ratios.py [--calls N] [--repeats N] [--duration S] [--laws A,B]
     [--json]

Each figure is the median and 99th percentile of ``--calls`` individually timed calls
(``_timing.per_call_us``) at one fixed, generic state: home plus a random offset, random
velocities, a random tool wrench. Laws are built through the registry with its defaults
(``build_controller``), joint laws with the panda's published friction to compensate, as
``roboctl run`` builds them. A bare ``pin.rnea`` is timed right before and right after every
row, and the row's ratio is over the mean of those two: on this shared machine the load (and
with it every per-call cost) moves by 2× within a minute, so only a ratio taken at the same
moment compares. Rows are measured ``--repeats`` times, interleaved, and each figure is the
median over the repeats. Quote the ratios; the microseconds are the machine's of the moment.

Rows:

* ``pin.rnea`` and ``pin.computeAllTerms`` on a bare Pinocchio model and data;
* the panda's friction compensation (``SigmoidFriction.torque`` on a 7-vector; target < 1 µs);
* every registered law's ``compute`` (``policy`` needs a trained artifact and is left out);
  task-space laws get a TaskReference near the current tool pose (``hybrid`` one with a 10 N
  contact target on a horizontal surface);
* ``MujocoPlant.step`` and ``RigidBodyPlant.step`` (RK4, 1 ms) holding the gravity torque of
  the start, reset to it every 200 steps so the arm stays near the state;
* the closed loop: the engine's tick as ``simulate`` wires it (``control_loop``: motion layer
  and servo at 1 kHz, logged), computed torque with friction compensation on the MuJoCo plant
  for ``--duration`` s of the ``roboctl run`` reference, from its timing statistics (wake-up
  to the end of the plant step).

Targets (× rnea, issue 16): pd_gravity ≤ 2.5, computed_torque ≤ 3.5, sliding_mode ≤ 4,
joint_impedance ≤ 5, adaptive ≤ 10, cartesian_impedance ≤ 7, osc ≤ 8, hybrid ≤ 10.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from collections.abc import Callable

import numpy as np
import pinocchio as pin
from rich.console import Console
from rich.table import Table

from _timing import per_call_us
from roboctl.experiments.registry import CONTROLLERS, build_controller
from roboctl.experiments.scenario import JointTrajectoryKind
from roboctl.experiments.setup import joint_trajectory
from roboctl.models import robot_description
from roboctl.plants import MujocoPlant, RigidBodyPlant
from roboctl.runtime import control_loop
from roboctl.types import JointReference, RobotState, TaskReference

#: Issue 16's targets [× rnea] for the laws that have one.
TARGETS = {
    "pd_gravity": 2.5,
    "computed_torque": 3.5,
    "sliding_mode": 4.0,
    "joint_impedance": 5.0,
    "adaptive": 10.0,
    "cartesian_impedance": 7.0,
    "osc": 8.0,
    "hybrid": 10.0,
}
#: The panda's friction compensation on its own (issue 16: < 1 µs, an absolute target).
FRICTION_ROW = "SigmoidFriction.torque (panda)"
FRICTION_TARGET_US = 1.0
NO_FRICTION_ROW = "computed_torque, no friction compensation"
#: Registered laws that cannot be built from defaults alone.
NEEDS_ARTIFACT = {name for name, entry in CONTROLLERS.items() if entry.needs_artifact}
#: Plant steps between resets to the start state.
RESET_EVERY = 200


def run(
    calls: int, duration: float, repeats: int, only: set[str] | None = None
) -> dict[str, object]:
    description = robot_description("panda")
    model = description.build_model()
    friction = description.friction
    rng = np.random.default_rng(0)
    n = model.dof
    q = model.home + rng.uniform(-0.2, 0.2, n)
    v = rng.uniform(-1.0, 1.0, n)
    state = RobotState(0.0, q, v, rng.uniform(-5.0, 5.0, 6))
    joint_ref = JointReference(0.0, q + rng.uniform(-0.05, 0.05, n), rng.uniform(-1, 1, n),
                               rng.uniform(-1, 1, n))  # fmt: skip
    pose = model.frame_pose(q)
    target = pin.SE3(pin.exp3(rng.uniform(-0.05, 0.05, 3)) @ pose.rotation,
                     pose.translation + rng.uniform(-0.02, 0.02, 3))  # fmt: skip
    task_ref = TaskReference(t=0.0, pose=target, twist=rng.uniform(-0.1, 0.1, 6),
                             acceleration=rng.uniform(-1, 1, 6), posture=model.home)  # fmt: skip
    up = np.array([0.0, 0.0, 1.0])
    contact_ref = task_ref._replace(wrench=np.concatenate([10.0 * up, np.zeros(3)]), normal=up)

    pin_model = model.pinocchio_model
    pin_data = pin_model.createData()
    a = rng.uniform(-1.0, 1.0, n)
    items: dict[str, Callable[[], tuple[float, float]]] = {
        "pin.computeAllTerms": _timed(
            lambda: pin.computeAllTerms(pin_model, pin_data, q, v), calls
        ),
        FRICTION_ROW: _timed(lambda: friction.torque(v), calls),
    }
    for name, entry in CONTROLLERS.items():
        if name in NEEDS_ARTIFACT or (only is not None and name not in only):
            continue
        law = build_controller(name, model, friction=None if entry.task_space else friction)
        controller = law.controller
        ref = contact_ref if name == "hybrid" else task_ref if entry.task_space else joint_ref
        controller.reset(state)
        items[name] = _timed(lambda c=controller, r=ref: c.compute(state, r), calls)
    if only is None or "computed_torque" in only:
        # Friction compensation as the law pays it (fused into its kernel): the difference to
        # the computed_torque row.
        bare = build_controller("computed_torque", model, friction=None).controller
        bare.reset(state)
        items[NO_FRICTION_ROW] = _timed(lambda: bare.compute(state, joint_ref), calls)
    if only is None:  # the full table: plants and the closed loop too
        gravity = model.gravity(q)
        for label, plant in (
            ("MujocoPlant.step", MujocoPlant(description, timestep=1e-3, friction=friction)),
            ("RigidBodyPlant.step", RigidBodyPlant(model, timestep=1e-3, friction=friction)),
        ):
            step = _held(plant.step, lambda p=plant: p.reset(q), gravity)
            items[label] = _timed(step, calls)
        trajectory = joint_trajectory(JointTrajectoryKind.QUINTIC, model, duration)
        loop_plant = MujocoPlant(description, timestep=1e-3, friction=friction)
        loop_law = build_controller("computed_torque", model, friction=friction).controller
        executor = control_loop(loop_plant, loop_law, trajectory, control_period=1e-3)
        executor.run(min(duration, 0.2), q0=model.home, record_log=True)  # warm-up

        def closed_loop() -> tuple[float, float]:
            overall = executor.run(duration, q0=model.home, record_log=True).timing.overall
            return overall.compute_us_p50, overall.compute_us_p99

        items["closed loop (computed_torque, MuJoCo, 1 kHz)"] = closed_loop

    rnea = _timed(lambda: pin.rnea(pin_model, pin_data, q, v, a), calls)
    rnea_p50s: list[float] = []
    samples: dict[str, list[tuple[float, float, float]]] = {name: [] for name in items}
    for _ in range(repeats):  # interleaved, so a burst of load hits every row alike
        for name, measure in items.items():
            before = rnea()[0]
            p50, p99 = measure()
            after = rnea()[0]
            rnea_p50s += [before, after]
            samples[name].append((p50, p99, p50 / (0.5 * (before + after))))
    rows: dict[str, dict[str, float | None]] = {
        "pin.rnea": {"p50": float(np.median(rnea_p50s)), "p99": None, "ratio": 1.0}
    }
    for name, runs in samples.items():
        p50s, p99s, ratios = np.array(runs).T
        rows[name] = {
            "p50": float(np.median(p50s)),
            "p99": float(np.median(p99s)),
            "ratio": float(np.median(ratios)),
            "target": TARGETS.get(name),
        }
    return {
        "machine": platform.processor() or platform.machine(),
        "load_average_1min": os.getloadavg()[0],
        "calls": calls,
        "repeats": repeats,
        "rnea_us_p50_range": [float(min(rnea_p50s)), float(max(rnea_p50s))],
        "rows": rows,
    }


def _timed(function: Callable[[], object], calls: int) -> Callable[[], tuple[float, float]]:
    """A measurement of ``function``: median and p99 [µs] of ``calls`` timed calls."""
    return lambda: per_call_us(function, calls)


def _held(
    step: Callable[[np.ndarray], object], reset: Callable[[], object], tau: np.ndarray
) -> Callable[[], object]:
    """``step(tau)``, with a reset every RESET_EVERY calls so the arm stays near the start."""
    count = [0]

    def call() -> object:
        count[0] += 1
        if count[0] == RESET_EVERY:
            count[0] = 0
            reset()
        return step(tau)

    reset()
    return call


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=3000, help="timed calls per row")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved repeats")
    parser.add_argument("--duration", type=float, default=2.0, help="closed-loop run [s]")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--laws", default="", help="comma-separated registry names: only these laws, no plants"
    )
    args = parser.parse_args()
    only = set(args.laws.split(",")) if args.laws else None
    result = run(args.calls, args.duration, args.repeats, only)
    if args.json:
        print(json.dumps(result))
        return
    low, high = result["rnea_us_p50_range"]  # type: ignore[misc]
    table = Table(
        title=(
            f"panda, median and p99 per call, × a bare pin.rnea timed next to each row (rnea "
            f"p50 {low:.2f}–{high:.2f} µs; load {result['load_average_1min']:.1f}; medians of "
            f"{result['repeats']} interleaved repeats)"
        )
    )
    for column in ("call", "p50 [µs]", "p99 [µs]", "× rnea", "target", ""):
        table.add_column(column, justify="left" if column == "call" else "right")
    rows: dict[str, dict[str, float | None]] = result["rows"]  # type: ignore[assignment]
    for name, row in rows.items():
        target = row.get("target")
        verdict = "" if target is None else ("ok" if row["ratio"] <= target else "MISS")  # type: ignore[operator]
        table.add_row(
            name,
            f"{row['p50']:.2f}",
            "" if row["p99"] is None else f"{row['p99']:.2f}",
            f"{row['ratio']:.2f}",
            "" if target is None else f"≤ {target:g}",
            verdict,
        )
    console = Console()
    console.print(table)
    friction_us = rows[FRICTION_ROW]["p50"]
    met = "met" if friction_us is not None and friction_us < FRICTION_TARGET_US else "not met"
    console.print(f"friction compensation alone p50 {friction_us:.2f} µs (target < 1 µs: {met})")
    if NO_FRICTION_ROW in rows and "computed_torque" in rows:
        inside = rows["computed_torque"]["p50"] - rows[NO_FRICTION_ROW]["p50"]  # type: ignore[operator]
        met = "met" if inside < FRICTION_TARGET_US else "not met"
        console.print(
            f"friction compensation inside computed torque p50 {inside:.2f} µs (the law with it "
            f"minus the law without; target < 1 µs: {met})"
        )


if __name__ == "__main__":
    main()
