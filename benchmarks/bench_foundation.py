"""Foundation benchmark: per-call cost of the dynamics terms and of one control tick, on panda.

Run: python benchmarks/bench_foundation.py [--json]

Every figure is the median and the 99th percentile of many individually timed calls (the
machine is shared and noisy; quote medians). The closed-loop figures time whole runs of
``simulate`` on the MuJoCo plant at 1 kHz, logging included.
"""

from __future__ import annotations

import argparse
import json
import platform

import numpy as np
from rich.console import Console
from rich.table import Table

from _timing import per_call_us
from roboctl import (
    MujocoPlant,
    PDGains,
    PDGravityController,
    QuinticTrajectory,
    RobotState,
    robot_description,
    simulate,
)
from roboctl.types import JointReference


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    description = robot_description("panda")
    model = description.build_model()
    rng = np.random.default_rng(0)
    q = model.home + rng.uniform(-0.2, 0.2, 7)
    v = rng.uniform(-1, 1, 7)
    a = rng.uniform(-1, 1, 7)
    controller = PDGravityController(model, PDGains.critically_damped(model))
    state = RobotState(t=0.0, q=q, v=v)
    reference = JointReference(t=0.0, q=model.home, v=np.zeros(7), a=np.zeros(7))

    rows: dict[str, tuple[float, float]] = {
        "M (CRBA)": per_call_us(lambda: model.mass_matrix(q)),
        "h = C v + g": per_call_us(lambda: model.nonlinear_effects(q, v)),
        "g": per_call_us(lambda: model.gravity(q)),
        "J tool, world-aligned": per_call_us(lambda: model.frame_jacobian_world(q)),
        "RNEA": per_call_us(lambda: model.inverse_dynamics(q, v, a)),
        "ABA": per_call_us(lambda: model.forward_dynamics(q, v, a)),
        "at(q, v): M, h, g, J, Λ, μ, p": per_call_us(
            lambda: model.at(q, v).operational_space(), calls=5000
        ),
        "PD+gravity tick (controller only)": per_call_us(
            lambda: controller.compute(state, reference)
        ),
    }

    # Closed loop: MuJoCo at 1 kHz with Gaz friction, logging included; one tick = one
    # controller call + one plant step + the log writes. Ten 2 s runs.
    plant = MujocoPlant(description, friction=description.friction)
    trajectory = QuinticTrajectory(model.home, model.home + 0.25, duration=1.0)
    tick_us, factors = [], []
    for _ in range(10):
        log = simulate(plant, controller, trajectory, duration=2.0)
        wall = log.metadata["wall_time"]
        tick_us.append(wall / log.steps * 1e6)
        factors.append(log.metadata["realtime_factor"])
    rows["closed-loop tick, MuJoCo 1 kHz (mean per run)"] = (
        float(np.median(tick_us)),
        float(np.percentile(tick_us, 99)),
    )
    realtime = (float(np.median(factors)), float(np.percentile(factors, 1)))

    if args.json:
        result = {name: {"median_us": m, "p99_us": p} for name, (m, p) in rows.items()}
        result["realtime_factor"] = {"median": realtime[0], "p1": realtime[1]}
        print(json.dumps(result, indent=2))
        return
    table = Table(
        title=f"roboctl foundation on panda ({platform.processor() or platform.machine()})"
    )
    table.add_column("call")
    table.add_column("median [µs]", justify="right")
    table.add_column("p99 [µs]", justify="right")
    for name, (median, p99) in rows.items():
        table.add_row(name, f"{median:.2f}", f"{p99:.2f}")
    table.add_row("real-time factor, MuJoCo 1 kHz (median / p1)", f"{realtime[0]:.1f}×",
                  f"{realtime[1]:.1f}×")  # fmt: skip
    Console().print(table)


if __name__ == "__main__":
    main()
