"""Model-based learning benchmark: identification cost, and the per-tick cost of MPC on panda.

Run: python benchmarks/bench_model_based.py [--json]

Identification rows time whole calls (base-parameter structure, least squares on N samples,
residual fit), median and p99 of a few repetitions. MPC rows time individual
``compute(state, reference)`` calls over a 1 kHz closed-loop run on the rigid-body plant: a
re-solve tick (every ``replan_every``-th) costs the iLQR iteration, the others evaluate the
affine policy, so the median is the policy and the p99 the solve. A last table compares the
final tool error of computed torque and MPC on panda carrying an unknown 3 kg payload.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import time
from collections.abc import Callable

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # tiny matrices: threads only add noise

import numpy as np
from rich.console import Console
from rich.table import Table

from roboctl.controllers.controller import Controller
from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.computed_torque import ComputedTorqueController
from roboctl.controllers.joint.mpc import MPCController, MPCSettings
from roboctl.learning.base_parameters import BaseParameters
from roboctl.learning.identification import JointMotionSamples, identify
from roboctl.learning.residual_model import ResidualDynamicsModel
from roboctl.models import load_robot
from roboctl.models.robot_model import Payload
from roboctl.plants import RigidBodyPlant
from roboctl.runtime import simulate
from roboctl.trajectories.fourier import FourierTrajectory
from roboctl.trajectories.setpoint import Setpoint

REPEATS = 5


def per_run_ms(function: Callable[[], object], repeats: int = REPEATS) -> tuple[float, float]:
    """Median and p99 [ms] of ``repeats`` timed calls (after one warm-up)."""
    function()
    samples = np.empty(repeats)
    for i in range(repeats):
        start = time.perf_counter_ns()
        function()
        samples[i] = time.perf_counter_ns() - start
    return float(np.median(samples) / 1e6), float(np.percentile(samples, 99) / 1e6)


def tick_costs_us(controller: Controller, model, duration: float = 2.0) -> np.ndarray:
    """Per-tick compute times [µs] of ``controller`` regulating panda from a 0.1 rad offset
    (the log's own compute timing, garbage collector off)."""
    goal = model.home
    offset = 0.1 * np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0])
    gc.disable()
    try:
        log = simulate(RigidBodyPlant(model), controller, Setpoint(goal), duration=duration,
                       q0=goal + offset)  # fmt: skip
    finally:
        gc.enable()
    return np.asarray(log.compute_time[1:] * 1e6)  # the first tick is the cold solve


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    nominal = load_robot("panda")
    truth = nominal.perturbed(payload=Payload(3.0, (0.0, 0.0, 0.05)))
    trajectory = FourierTrajectory.random_within_limits(nominal.limits, 5, 0.2, 1, q0=nominal.home)
    excitation = simulate(
        RigidBodyPlant(truth),
        ComputedTorqueController(nominal, PDGains.from_natural_frequency(20)),
        trajectory,
        duration=10.0,
    )
    base = BaseParameters(nominal)
    identification: dict[str, tuple[float, float]] = {
        "base parameters (QR of 70 states)": per_run_ms(lambda: BaseParameters(nominal)),
    }
    for stride in (10, 5, 2):
        samples = JointMotionSamples.from_true_state(excitation, truth, stride=stride)
        rows = samples.q.shape[0]
        identification[f"least squares, N = {rows} samples"] = per_run_ms(
            lambda s=samples: identify(nominal, s, base=base)
        )
    samples = JointMotionSamples.from_true_state(excitation, truth, stride=5)
    identification["residual fit (200 RFF), N = 2000"] = per_run_ms(
        lambda: ResidualDynamicsModel.fit(nominal, samples)
    )
    identified = identify(nominal, samples, base=base).robot_model(nominal)

    configurations = {
        "default (H=20, Δt=10 ms, every 10 ticks, 1 it.)": MPCSettings(),
        "H=10, Δt=20 ms, every 10 ticks": MPCSettings(horizon=10, knot_period=0.02),
        "H=20, every 5 ticks": MPCSettings(replan_every=5),
        "H=20, every 10 ticks, 2 it.": MPCSettings(iterations=2),
    }
    mpc: dict[str, dict[str, float]] = {}
    for name, settings in configurations.items():
        costs = tick_costs_us(MPCController(nominal, settings, control_period=1e-3), nominal)
        solves = costs[settings.replan_every - 1 :: settings.replan_every]
        mpc[name] = {
            "median_us": float(np.median(costs)),
            "p99_us": float(np.percentile(costs, 99)),
            "mean_us": float(costs.mean()),
            "solve_median_us": float(np.median(solves)),
            "solve_max_us": float(solves.max()),
        }
    ct_costs = tick_costs_us(
        ComputedTorqueController(nominal, ComputedTorqueController.default_gains(nominal)),
        nominal,
    )

    def final_error_mm(controller: Controller) -> float:
        goal = nominal.home
        start = goal + 0.1 * np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0])
        log = simulate(RigidBodyPlant(truth), controller, Setpoint(goal), duration=1.5, q0=start)
        target = truth.frame_pose(goal).translation
        return float(1e3 * np.linalg.norm(truth.frame_pose(log.q[-1]).translation - target))

    gains = PDGains.from_natural_frequency(20.0)
    comparison = {
        "computed torque, true model": final_error_mm(ComputedTorqueController(truth, gains)),
        "computed torque, nominal model": final_error_mm(ComputedTorqueController(nominal, gains)),
        "computed torque, identified model": final_error_mm(
            ComputedTorqueController(identified, gains)
        ),
        "MPC, true model": final_error_mm(MPCController(truth, MPCSettings(), control_period=1e-3)),
        "MPC, nominal model": final_error_mm(
            MPCController(nominal, MPCSettings(), control_period=1e-3)
        ),
        "MPC, identified model": final_error_mm(
            MPCController(identified, MPCSettings(), control_period=1e-3)
        ),
    }

    if args.json:
        print(
            json.dumps(
                {
                    "machine": platform.platform(),
                    "identification_ms": identification,
                    "mpc_tick_us": mpc,
                    "computed_torque_tick_us": {
                        "median_us": float(np.median(ct_costs)),
                        "p99_us": float(np.percentile(ct_costs, 99)),
                    },
                    "final_tool_error_mm": comparison,
                }
            )
        )
        return
    console = Console(width=120)
    table = Table(title=f"identification on panda ({platform.machine()})")
    table.add_column("step")
    table.add_column("median [ms]", justify="right")
    table.add_column("p99 [ms]", justify="right")
    for name, (median, p99) in identification.items():
        table.add_row(name, f"{median:.1f}", f"{p99:.1f}")
    console.print(table)
    table = Table(title="per-tick cost on panda at 1 kHz (closed loop, 2 s)")
    for column in ("law", "median [µs]", "p99 [µs]", "mean [µs]", "solve median", "solve max"):
        table.add_column(column, justify="left" if column == "law" else "right")
    for name, row in mpc.items():
        table.add_row(
            f"MPC {name}",
            *(f"{row[k]:.0f}" for k in ("median_us", "p99_us", "mean_us")),
            f"{row['solve_median_us']:.0f}",
            f"{row['solve_max_us']:.0f}",
        )
    table.add_row(
        "computed torque",
        f"{np.median(ct_costs):.1f}",
        f"{np.percentile(ct_costs, 99):.1f}",
        f"{ct_costs.mean():.1f}",
        "",
        "",
    )
    console.print(table)
    table = Table(title="final tool error after 1.5 s, panda + unknown 3 kg payload")
    table.add_column("controller")
    table.add_column("error [mm]", justify="right")
    for name, error in comparison.items():
        table.add_row(name, f"{error:.4f}")
    console.print(table)


if __name__ == "__main__":
    main()
