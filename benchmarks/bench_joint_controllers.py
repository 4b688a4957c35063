"""Joint-controller benchmark: per-tick compute cost of the joint-space laws on panda.

Run: python benchmarks/bench_joint_controllers.py [--json]

Every figure is the median and the 99th percentile of many individually timed
``compute(state, reference)`` calls (the machine is shared and noisy; quote medians). The state
and reference change every call, cycling through a few hundred pre-drawn samples, so no
law profits from repeated identical inputs. Targets: PID, PD+gravity and computed torque under
10 µs median, sliding mode under 15 µs, p99 within 3× the median.
"""

from __future__ import annotations

import argparse
import gc
import json
import platform
import time
from collections.abc import Callable

import numpy as np
from rich.console import Console
from rich.table import Table

from roboctl import PDGains, PDGravityController, RobotState, robot_description
from roboctl.controllers.controller import Controller
from roboctl.controllers.joint.computed_torque import ComputedTorqueController
from roboctl.controllers.joint.pd_gravity import FrictionVelocity
from roboctl.controllers.joint.pid import AntiWindup, PIDController, PIDGains
from roboctl.controllers.joint.sliding_mode import (
    SlidingModeController,
    SlidingModeGains,
    SwitchingFunction,
)
from roboctl.types import JointReference

CALLS = 20_000
SAMPLES = 256

#: Median targets [µs] from the issue.
TARGETS = {"sliding mode": 15.0}
DEFAULT_TARGET = 10.0


def per_call_us(function: Callable[[], object], calls: int = CALLS) -> tuple[float, float]:
    """Median and p99 [µs] of ``calls`` individually timed calls (after a warm-up)."""
    for _ in range(1000):
        function()
    clock = time.perf_counter_ns
    samples = np.empty(calls)
    # The collector's pauses are not the law's cost; they would only land in the p99.
    gc.disable()
    try:
        for i in range(calls):
            start = clock()
            function()
            samples[i] = clock() - start
    finally:
        gc.enable()
    return float(np.median(samples) / 1e3), float(np.percentile(samples, 99) / 1e3)


def tick(
    controller: Controller, inputs: list[tuple[RobotState, JointReference]]
) -> Callable[[], object]:
    """A zero-argument call of ``controller.compute`` on the next pre-drawn input."""
    controller.reset(inputs[0][0])
    count = len(inputs)
    index = [0]

    def call() -> object:
        k = index[0] = (index[0] + 1) % count
        state, reference = inputs[k]
        return controller.compute(state, reference)

    return call


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    description = robot_description("panda")
    model = description.build_model()
    rng = np.random.default_rng(0)
    inputs = [
        (
            RobotState(
                t=k * 1e-3,
                q=model.home + rng.uniform(-0.2, 0.2, 7),
                v=rng.uniform(-1, 1, 7),
            ),
            JointReference(
                t=k * 1e-3,
                q=model.home + rng.uniform(-0.2, 0.2, 7),
                v=rng.uniform(-1, 1, 7),
                a=rng.uniform(-1, 1, 7),
            ),
        )
        for k in range(SAMPLES)
    ]
    friction = description.friction
    pd = PDGains.critically_damped(model)
    computed_torque = ComputedTorqueController.default_gains(model)
    controllers: dict[str, Controller] = {
        "PID (back-calculation)": PIDController(
            model, PIDGains.defaults(model), control_period=1e-3
        ),
        "PID (clamping)": PIDController(
            model, PIDGains.defaults(model), control_period=1e-3, anti_windup=AntiWindup.CLAMPING
        ),
        "PD+gravity": PDGravityController(model, pd),
        "PD+gravity + friction τ_f(q̇_ref)": PDGravityController(model, pd, friction=friction),
        "PD+gravity + friction τ_f(q̇)": PDGravityController(
            model, pd, friction=friction, friction_velocity=FrictionVelocity.MEASURED
        ),
        "computed torque": ComputedTorqueController(model, computed_torque),
        "computed torque + friction τ_f(q̇_ref)": ComputedTorqueController(
            model, computed_torque, friction=friction
        ),
        "sliding mode (boundary layer)": SlidingModeController(
            model, SlidingModeGains.defaults(model)
        ),
        "sliding mode (sign)": SlidingModeController(
            model, SlidingModeGains.defaults(model), switching=SwitchingFunction.SIGN
        ),
    }
    rows = {name: per_call_us(tick(c, inputs)) for name, c in controllers.items()}

    def target(name: str) -> float:
        return next((t for key, t in TARGETS.items() if name.startswith(key)), DEFAULT_TARGET)

    if args.json:
        result = {
            name: {"median_us": m, "p99_us": p, "target_median_us": target(name)}
            for name, (m, p) in rows.items()
        }
        print(json.dumps(result, indent=2))
        return
    table = Table(
        title=f"roboctl joint controllers on panda ({platform.processor() or platform.machine()})"
    )
    table.add_column("compute() per tick")
    table.add_column("median [µs]", justify="right")
    table.add_column("p99 [µs]", justify="right")
    table.add_column("p99 / median", justify="right")
    table.add_column("target median [µs]", justify="right")
    for name, (median, p99) in rows.items():
        ok = median < target(name) and p99 <= 3.0 * median
        ratio = f"{p99 / median:.1f}×"
        table.add_row(
            name,
            f"{median:.2f}",
            f"{p99:.2f}",
            ratio if ok else f"[red]{ratio}[/red]",
            f"< {target(name):g}",
        )
    Console(width=120).print(table)


if __name__ == "__main__":
    main()
