"""Estimator benchmark: per-sample update cost on panda (7 joints).

Run: python benchmarks/bench_estimators.py

Medians and p99 of individually timed updates; the machine is shared, so quote medians.
"""

from __future__ import annotations

import numpy as np
from rich.console import Console
from rich.table import Table

from _timing import per_call_us
from roboctl.estimators import (
    FilteredDifferenceEstimator,
    FiniteDifferenceEstimator,
    ForceTorqueConditioner,
    KalmanModel,
    KalmanVelocityEstimator,
    MomentumObserver,
)
from roboctl.models import load_robot
from roboctl.types import RobotState, SensorReading


def main() -> None:
    model = load_robot("panda")
    rng = np.random.default_rng(0)
    q = model.home + rng.uniform(-0.1, 0.1, 7)
    reading = SensorReading(t=0.0, q=q, v=np.zeros(7), tau_applied=model.gravity(q))
    state = RobotState(t=0.0, q=q, v=rng.uniform(-1, 1, 7))

    velocity = {
        "finite difference": FiniteDifferenceEstimator(1e-3),
        "finite difference + Butterworth (2nd order)": FilteredDifferenceEstimator(1e-3),
        "Kalman, constant velocity": KalmanVelocityEstimator(
            1e-3, model=KalmanModel.CONSTANT_VELOCITY
        ),
        "Kalman, constant acceleration": KalmanVelocityEstimator(1e-3),
    }
    rows = {}
    for name, estimator in velocity.items():
        estimator.reset(reading)
        rows[name] = per_call_us(lambda e=estimator: e.update(reading))
    observer = MomentumObserver(model, 50.0, 1e-3)
    observer.reset(state)
    rows["momentum observer (joint torques)"] = per_call_us(
        lambda: observer.update(state, reading.tau_applied)
    )
    rows["momentum observer wrench (after update)"] = per_call_us(observer.wrench)
    conditioner = ForceTorqueConditioner(tool_mass=0.7, tool_com=[0, 0, 0.05], cutoff_hz=50.0)
    raw, R = rng.normal(size=6), np.eye(3)
    conditioner.condition(raw, R)
    rows["F/T conditioning (bias, tool weight, low-pass)"] = per_call_us(
        lambda: conditioner.condition(raw, R)
    )

    table = Table(title="roboctl estimators on panda (7 joints), per update")
    table.add_column("estimator")
    table.add_column("median [µs]", justify="right")
    table.add_column("p99 [µs]", justify="right")
    for name, (median, p99) in rows.items():
        table.add_row(name, f"{median:.2f}", f"{p99:.2f}")
    Console().print(table)


if __name__ == "__main__":
    main()
