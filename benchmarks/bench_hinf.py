"""H∞ joint control benchmark on panda: synthesis time and per-tick compute cost.

Run: python benchmarks/bench_hinf.py [--json]

Synthesis is timed uncached (python-control's hinfsyn for γ_opt, then SLICOT's suboptimal
central controller, then Tustin), once per distinct design; the tick figures are the median and
the 99th percentile of many individually timed ``compute`` calls (the machine is shared and
noisy; quote medians). OpenBLAS threads make the synthesis time swing by 10× on a loaded
machine; set ``OPENBLAS_NUM_THREADS=1`` for a steady figure.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
from rich.console import Console
from rich.table import Table

from _timing import per_call_us
from roboctl.controllers.joint.hinf import HInfinityController, HInfinityDesign
from roboctl.models import load_robot
from roboctl.types import JointReference, RobotState


def synthesis_ms(repeats: int = 5) -> tuple[float, float]:
    """Median and worst [ms] of ``repeats`` uncached syntheses (distinct bandwidths)."""
    samples = []
    for k in range(repeats):
        # A new bandwidth each time: equal designs hit the synthesis cache.
        design = HInfinityDesign.defaults(load_robot("panda"), bandwidth=20.0 + 1e-6 * (k + 1))
        start = time.perf_counter()
        design.synthesize()
        samples.append((time.perf_counter() - start) * 1e3)
    return float(np.median(samples)), float(np.max(samples))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    model = load_robot("panda")
    rng = np.random.default_rng(0)
    design = HInfinityDesign.defaults(model)
    start = time.perf_counter()
    controller = HInfinityController(model, design, control_period=1e-3)
    build_ms = (time.perf_counter() - start) * 1e3
    state = RobotState(t=0.0, q=model.home + rng.uniform(-0.2, 0.2, 7), v=rng.uniform(-1, 1, 7))
    reference = JointReference(t=0.0, q=model.home, v=np.zeros(7), a=rng.uniform(-1, 1, 7))
    controller.reset(state)
    q, v, a = state.q, state.v, reference.a

    synth = synthesis_ms()
    rows: dict[str, tuple[float, float]] = {
        "H∞ tick: e → K(z) + PD → RNEA (7 joints)": per_call_us(
            lambda: controller.compute(state, reference)
        ),
        "RNEA alone (RobotModel.inverse_dynamics)": per_call_us(
            lambda: model.inverse_dynamics(q, v, a)
        ),
    }
    s = controller.synthesis
    info = {
        "gamma": s.gamma,
        "gamma_optimal": s.gamma_optimal,
        "controller_order": controller.controller_order,
        "crossover_rad_s": s.crossover_frequency,
        "first_build_ms": build_ms,
        "synthesis_ms_median": synth[0],
        "synthesis_ms_max": synth[1],
    }

    if args.json:
        result: dict[str, object] = {
            name: {"median_us": m, "p99_us": p} for name, (m, p) in rows.items()
        }
        result.update(info)
        print(json.dumps(result, indent=2))
        return
    table = Table(
        title=f"H∞ joint control on panda ({platform.processor() or platform.machine()}): "
        f"γ={s.gamma:.4g} (opt {s.gamma_optimal:.4g}), order {controller.controller_order}, "
        f"crossover {s.crossover_frequency:.1f} rad/s"
    )
    table.add_column("call")
    table.add_column("median", justify="right")
    table.add_column("p99 / max", justify="right")
    for name, (median, p99) in rows.items():
        table.add_row(name, f"{median:.2f} µs", f"{p99:.2f} µs")
    table.add_row("synthesis, uncached (5 designs)", f"{synth[0]:.1f} ms", f"{synth[1]:.1f} ms")
    table.add_row("first controller build (synthesis + c2d)", f"{build_ms:.1f} ms", "")
    Console().print(table)


if __name__ == "__main__":
    main()
