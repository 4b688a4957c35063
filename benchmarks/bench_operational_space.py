"""Operational-space control benchmark: per-tick cost of OperationalSpaceController on panda,
without and with each null-space task.

Run: python benchmarks/bench_operational_space.py [--json] [--calls N]

Every figure is the median and the 99th percentile of many individually timed
``compute(state, ref)`` calls (controller only, no plant) at a fixed state a little off home,
moving, with a tool target a few cm and degrees away. The machine is shared and noisy; quote
medians. The self-collision task is timed at a state where no pair is close (distances only)
and at one where pairs are inside the activation distance (distances plus repulsion).
"""

from __future__ import annotations

import argparse
import json
import platform

import numpy as np
import pinocchio as pin
from rich.console import Console
from rich.table import Table

from _timing import CALLS, per_call_us
from roboctl.controllers.task_space.null_space import (
    PANDA_CAPSULES,
    JointLimitAvoidance,
    NullSpaceTask,
    PostureTask,
    SelfCollisionAvoidance,
    SingularityAvoidance,
)
from roboctl.controllers.task_space.operational_space import (
    OperationalSpaceController,
    OperationalSpaceGains,
)
from roboctl.models import load_robot
from roboctl.types import RobotState, TaskReference


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--calls", type=int, default=CALLS, help="timed calls per row")
    args = parser.parse_args()

    model = load_robot("panda")
    rng = np.random.default_rng(0)
    q = model.home + rng.uniform(-0.2, 0.2, 7)
    v = rng.uniform(-0.5, 0.5, 7)
    pose = model.frame_pose(q)
    target = pin.SE3(pin.exp3(np.array([0.05, -0.03, 0.02])) @ pose.rotation,
                     pose.translation + np.array([0.03, -0.02, 0.04]))  # fmt: skip
    reference = TaskReference(
        t=0.0, pose=target, twist=rng.uniform(-0.1, 0.1, 6),
        acceleration=rng.uniform(-1, 1, 6), posture=model.home,
    )  # fmt: skip
    state = RobotState(0.0, q, v)
    # A configuration with the flange folded down towards the base: several pairs inside the
    # activation distance, so the repulsion (Jacobians per close pair) is timed too.
    folded = np.array([0.0, 1.2, 0.0, -2.9, 0.0, 1.6, 0.0])
    collision = SelfCollisionAvoidance(model, PANDA_CAPSULES)
    close_pairs = int((collision.distances(model.at(folded)).distance < collision.activation).sum())
    folded_state = RobotState(0.0, folded, v)

    gains = OperationalSpaceGains.defaults(model)
    variants: dict[str, tuple[tuple[NullSpaceTask, ...], RobotState]] = {
        "OSC, no null-space task": ((), state),
        "OSC + posture (default)": ((PostureTask(model),), state),
        "OSC + joint-limit avoidance": ((JointLimitAvoidance(model),), state),
        "OSC + posture + joint limits": ((PostureTask(model), JointLimitAvoidance(model)), state),
        "OSC + singularity avoidance": ((SingularityAvoidance(model),), state),
        "OSC + self-collision, no pair close": ((collision,), state),
        f"OSC + self-collision, {close_pairs} pairs close": ((collision,), folded_state),
        "OSC + all four tasks": (
            (
                PostureTask(model),
                JointLimitAvoidance(model),
                SingularityAvoidance(model),
                collision,
            ),
            state,
        ),
    }
    rows: dict[str, tuple[float, float]] = {}
    for name, (tasks, at_state) in variants.items():
        controller = OperationalSpaceController(model, gains, null_space_tasks=tasks)
        controller.reset(at_state)
        rows[name] = per_call_us(
            lambda c=controller, s=at_state: c.compute(s, reference), args.calls
        )
    terms = model.at(q, v)
    rows["model.at(q, v) alone"] = per_call_us(lambda: model.at(q, v), args.calls)
    rows["at(q, v).operational_space() (reference)"] = per_call_us(
        lambda: model.at(q, v).operational_space(), args.calls
    )
    rows["self-collision distances alone"] = per_call_us(
        lambda: collision.distances(terms), args.calls
    )

    if args.json:
        print(json.dumps({n: {"median_us": m, "p99_us": p} for n, (m, p) in rows.items()},
                         indent=2))  # fmt: skip
        return
    table = Table(
        title=f"operational-space control on panda ({platform.processor() or platform.machine()})"
    )
    table.add_column("per tick")
    table.add_column("median [µs]", justify="right")
    table.add_column("p99 [µs]", justify="right")
    for name, (median, p99) in rows.items():
        table.add_row(name, f"{median:.2f}", f"{p99:.2f}")
    Console().print(table)


if __name__ == "__main__":
    main()
