"""Adaptive-control benchmark: per-tick cost of the Slotine–Li law on panda.

Run: python benchmarks/bench_adaptive.py [--json]

Every figure is the median and the 99th percentile of many individually timed calls (the
machine is shared and noisy; quote medians). The controller is timed alone (no plant), at a
random state and reference; the estimate history is off so the buffer growth is not timed
(one row write costs well under a microsecond when on).
"""

from __future__ import annotations

import argparse
import json
import platform
from collections.abc import Callable

import numpy as np
from rich.console import Console
from rich.table import Table

from _timing import per_call_us
from roboctl.controllers.joint.adaptive import (
    AdaptedParameters,
    AdaptiveController,
    AdaptiveGains,
    slotine_li_regressor,
)
from roboctl.models import load_robot
from roboctl.types import JointReference, RobotState


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    model = load_robot("panda")
    rng = np.random.default_rng(0)
    q = model.home + rng.uniform(-0.2, 0.2, 7)
    v, v_r, a_r = rng.uniform(-1, 1, (3, 7))
    state = RobotState(t=0.0, q=q, v=v)
    reference = JointReference(t=0.0, q=model.home, v=v_r, a=a_r)
    gains = AdaptiveGains.defaults(model)

    def tick(adapted: AdaptedParameters, **options: float) -> Callable[[], object]:
        controller = AdaptiveController(
            model, gains, control_period=1e-3, adapted=adapted, keep_history=False, **options
        )
        controller.reset(state)
        return lambda: controller.compute(state, reference)

    rows: dict[str, tuple[float, float]] = {
        "Pinocchio torque regressor Y_p (one call)": per_call_us(
            lambda: model.torque_regressor(q, v, a_r)
        ),
        "Slotine–Li regressor (validated, 3 Y_p)": per_call_us(
            lambda: slotine_li_regressor(model, q, v, v_r, a_r)
        ),
        "tick, all 70 parameters": per_call_us(tick(AdaptedParameters.ALL)),
        "tick, all 70, σ-mod + box projection": per_call_us(
            tick(AdaptedParameters.ALL, leakage=0.1, lower_bound=-1e3, upper_bound=1e3)
        ),
        "tick, payload only (10 parameters)": per_call_us(tick(AdaptedParameters.PAYLOAD)),
    }  # fmt: skip

    if args.json:
        result = {name: {"median_us": m, "p99_us": p} for name, (m, p) in rows.items()}
        print(json.dumps(result, indent=2))
        return
    table = Table(
        title=f"Slotine–Li adaptive control on panda ({platform.processor() or platform.machine()})"
    )
    table.add_column("call")
    table.add_column("median [µs]", justify="right")
    table.add_column("p99 [µs]", justify="right")
    for name, (median, p99) in rows.items():
        table.add_row(name, f"{median:.2f}", f"{p99:.2f}")
    Console().print(table)


if __name__ == "__main__":
    main()
