"""Task-space benchmark: per-tick compute cost of the impedance and admittance laws on panda.

Run: python benchmarks/bench_task_space.py [--json]

Median and 99th percentile of many individually timed ``compute`` calls (the machine is
shared and noisy; quote medians). Target: Cartesian impedance < 15 µs median.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform

import numpy as np
import pinocchio as pin
from rich.console import Console
from rich.table import Table

from _timing import per_call_us
from roboctl.controllers.joint.joint_impedance import (
    JointImpedanceController,
    JointImpedanceFeedforward,
    JointImpedanceGains,
)
from roboctl.controllers.task_space import (
    AdmittanceController,
    AdmittanceGains,
    CartesianImpedanceController,
    CartesianImpedanceGains,
    CoriolisCompensation,
    ImpedanceController,
    ImpedanceGains,
)
from roboctl.controllers.task_space.hybrid_force_position import (
    HybridForcePositionController,
    HybridGains,
)
from roboctl.models import load_robot
from roboctl.types import JointReference, RobotState, TaskReference


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    model = load_robot("panda")
    rng = np.random.default_rng(0)
    q = model.home + rng.uniform(-0.2, 0.2, 7)
    v = rng.uniform(-1, 1, 7)
    pose = model.frame_pose(q)
    target = pin.SE3(pin.exp3(rng.uniform(-0.05, 0.05, 3)) @ pose.rotation,
                     pose.translation + rng.uniform(-0.02, 0.02, 3))  # fmt: skip
    ref = TaskReference(
        t=0.0, pose=target, twist=rng.uniform(-0.1, 0.1, 6),
        acceleration=rng.uniform(-1, 1, 6), posture=model.home,
    )  # fmt: skip
    # Hybrid control regulates the force the reference asks for, along its normal: 10 N
    # pressing on a horizontal surface.
    up = np.array([0.0, 0.0, 1.0])
    contact_ref = dataclasses.replace(ref, wrench=np.concatenate([10.0 * up, np.zeros(3)]),
                                      normal=up)  # fmt: skip
    joint_ref = JointReference(0.0, model.home, rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7))
    state = RobotState(0.0, q, v, rng.uniform(-5, 5, 6))

    gains = CartesianImpedanceGains.defaults(model)
    no_posture = CartesianImpedanceGains(
        stiffness=gains.stiffness, damping=gains.damping, nullspace_stiffness=0.0,
        nullspace_damping=0.0,
    )  # fmt: skip
    laws = {
        "Cartesian impedance (K, D, g)": (
            CartesianImpedanceController(model, no_posture), ref),
        "Cartesian impedance + C q̇": (CartesianImpedanceController(
            model, no_posture, coriolis=CoriolisCompensation.CORIOLIS), ref),
        "Cartesian impedance + null-space posture (default)": (
            CartesianImpedanceController(model, gains), ref),
        "impedance, full model + F/T": (
            ImpedanceController(model, ImpedanceGains.defaults(model)), ref),
        "admittance shaper + Cartesian impedance": (AdmittanceController(
            CartesianImpedanceController(model, no_posture), AdmittanceGains.defaults(model),
            1e-3), ref),
        "joint impedance, PD+ (default)": (
            JointImpedanceController(model, JointImpedanceGains.defaults(model)), joint_ref),
        "joint impedance, gravity only": (JointImpedanceController(
            model, JointImpedanceGains.defaults(model),
            feedforward=JointImpedanceFeedforward.GRAVITY), joint_ref),
        "hybrid force/position (default, null-space posture)": (
            HybridForcePositionController(model, HybridGains.defaults(model),
                                          control_period=1e-3), contact_ref),
    }  # fmt: skip
    rows: dict[str, tuple[float, float]] = {}
    for name, (controller, reference) in laws.items():
        controller.reset(state)

        def tick(c=controller, r=reference) -> object:  # type: ignore[no-untyped-def]
            return c.compute(state, r)

        rows[name] = per_call_us(tick)

    if args.json:
        print(json.dumps({n: {"median_us": m, "p99_us": p} for n, (m, p) in rows.items()},
                         indent=2))  # fmt: skip
        return
    table = Table(
        title=f"roboctl task-space laws on panda ({platform.processor() or platform.machine()})"
    )
    table.add_column("compute() per tick")
    table.add_column("median [µs]", justify="right")
    table.add_column("p99 [µs]", justify="right")
    for name, (median, p99) in rows.items():
        table.add_row(name, f"{median:.2f}", f"{p99:.2f}")
    Console().print(table)


if __name__ == "__main__":
    main()
