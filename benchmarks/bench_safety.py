"""Safety benchmark: the safety wrapper's per-tick overhead, and a 1 kHz loop over UDP.

Run: python benchmarks/bench_safety.py [--duration 3] [--no-udp] [--json]

Overhead: median and p99 of individually timed ``compute`` calls on panda, guarded minus bare,
for a constant-torque law (the wrapper's own cost) and for computed torque — with the default
limits, and timed against a 1 ms deadline as ``rt`` does — and per tick in the closed loop
(``simulate`` on the MuJoCo Panda, the servo's compute time per tick from the run log, bare
and guarded in the same process, interleaved). The UDP loop runs
``ComputedTorqueController`` behind the safety layer against ``robot_server`` (MuJoCo at
1 kHz in wall-clock time, another process) and reports what the client sees: deadline
misses, the period error between states, and packets lost or late. The machine is shared:
quote medians, and expect the tails to reflect the load.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import ClassVar

import numpy as np
from rich.console import Console
from rich.table import Table

from roboctl.capability import Capability
from roboctl.controllers import ComputedTorqueController
from roboctl.models import load_robot, robot_description
from roboctl.plants import MujocoPlant
from roboctl.runtime import simulate
from roboctl.runtime.remote_run import run_remote
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.trajectories import QuinticTrajectory
from roboctl.types import JointReference, Reference, RobotState, TorqueCommand

sys.path.insert(0, str(Path(__file__).parent))
from bench_foundation import per_call_us


class ConstantTorque:
    """The cheapest possible law: the wrapper's cost stands out."""

    requires: ClassVar[Capability] = Capability.MODEL

    def __init__(self, tau: np.ndarray) -> None:
        self.command = TorqueCommand(tau)
        self.dof = tau.size

    def reset(self, state: RobotState) -> None:
        """Nothing to clear."""

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """The same torque every tick."""
        return self.command


def overhead_rows() -> dict[str, tuple[float, float]]:
    model = load_robot("panda")
    rng = np.random.default_rng(0)
    q = model.home + rng.uniform(-0.2, 0.2, 7)
    v = rng.uniform(-0.5, 0.5, 7)
    ref = JointReference(t=0.0, q=model.home, v=np.zeros(7), a=np.zeros(7))
    rows: dict[str, tuple[float, float]] = {}
    computed_torque = ComputedTorqueController(model, ComputedTorqueController.default_gains(model))
    timed = SafetyLimits.from_model(model, compute_deadline=1e-3)
    for name, inner in (
        ("constant torque", ConstantTorque(model.gravity(q))),
        ("computed torque", computed_torque),
    ):
        tick = [0]

        def run(controller=inner, tick=tick) -> None:
            # A fresh timestamp every call, so the sensor watchdog sees new readings.
            tick[0] += 1
            controller.compute(RobotState(t=tick[0] * 1e-3, q=q, v=v), ref)

        bare = per_call_us(run)
        rows[f"{name}: bare"] = bare
        for variant, limits in (("guarded", None), ("guarded, timed (rt)", timed)):
            guarded = SafetyController(inner, model, limits)
            guarded.reset(RobotState(t=0.0, q=q, v=v))
            wrapped = per_call_us(lambda g=guarded: run(g))
            assert guarded.trips == (), guarded.trips
            rows[f"{name}: {variant}"] = wrapped
            rows[f"{name}: {variant} overhead"] = (wrapped[0] - bare[0], wrapped[1] - bare[1])
    return rows


def loop_rows(runs: int = 3, duration: float = 1.0) -> dict[str, tuple[float, float]]:
    """Per-tick servo compute time [µs] in the closed loop, bare and guarded, interleaved."""
    description = robot_description("panda")
    model = description.build_model()
    trajectory = QuinticTrajectory(model.home, model.home + 0.3, duration)
    samples: dict[str, list[np.ndarray]] = {"bare": [], "guarded": []}
    for _ in range(runs):
        for name in samples:
            law = ComputedTorqueController(model, ComputedTorqueController.default_gains(model))
            controller = law if name == "bare" else SafetyController(law, model)
            log = simulate(MujocoPlant(description), controller, trajectory, duration=duration)
            assert not log.metadata.get("safety_trips"), log.metadata
            samples[name].append(log.compute_time * 1e6)
    rows: dict[str, tuple[float, float]] = {}
    for name, times in samples.items():
        values = np.concatenate(times)
        rows[f"computed torque in the loop: {name}"] = (
            float(np.median(values)),
            float(np.percentile(values, 99)),
        )
    bare, guarded = (
        rows["computed torque in the loop: bare"],
        rows["computed torque in the loop: guarded"],
    )
    rows["computed torque in the loop: overhead"] = (guarded[0] - bare[0], guarded[1] - bare[1])
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=3.0, help="UDP loop length [s]")
    parser.add_argument("--no-udp", action="store_true", help="skip the UDP loop")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    rows = {**overhead_rows(), **loop_rows()}
    if args.no_udp:
        if args.json:
            print(json.dumps({"per_call_us": rows}))
        else:
            _print_rows(rows)
        return
    model = load_robot("panda")
    controller = ComputedTorqueController(model, ComputedTorqueController.default_gains(model))
    goal = model.home + 0.3
    trajectory = QuinticTrajectory(model.home, goal, max(args.duration - 0.5, 0.5))
    result = run_remote("panda", controller, trajectory, duration=args.duration)
    p50, p99, worst = result.period_error_percentiles_us()
    udp = {
        "ticks": result.ticks,
        "deadline_misses": result.link.deadline_misses,
        "period_error_p50_us": p50,
        "period_error_p99_us": p99,
        "period_error_max_us": worst,
        "states_lost": result.link.states_lost,
        "states_late": result.link.states_late,
        "ticks_extrapolated": result.link.ticks_extrapolated,
        "commands_missed_at_server": None
        if result.server is None
        else result.server.commands_missed,
        "server_overruns": None if result.server is None else result.server.overruns,
        "trips": len(result.trips),
        "fault": result.fault,
    }
    if args.json:
        print(json.dumps({"per_call_us": rows, "udp_loop": udp}))
        return
    console = _print_rows(rows)
    loop = Table(title=f"Computed torque over UDP at 1 kHz, {args.duration:g} s (client view)")
    loop.add_column("")
    loop.add_column("value", justify="right")
    for name, value in udp.items():
        loop.add_row(name, f"{value:.1f}" if isinstance(value, float) else str(value))
    console.print(loop)


def _print_rows(rows: dict[str, tuple[float, float]]) -> Console:
    console = Console()
    table = Table(title="Safety wrapper on panda (per compute call / per tick)")
    table.add_column("")
    table.add_column("median [µs]", justify="right")
    table.add_column("p99 [µs]", justify="right")
    for name, (median, p99_us) in rows.items():
        table.add_row(name, f"{median:.2f}", f"{p99_us:.2f}")
    console.print(table)
    return console


if __name__ == "__main__":
    main()
