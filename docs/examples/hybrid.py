"""Hybrid force/position on the press task: 10 N along the table normal, a line across it."""

from roboctl import RunLog, simulate
from roboctl.controllers.task_space import HybridForcePositionController, HybridGains
from roboctl.experiments.scenario import Scenario
from roboctl.experiments.setup import build_setup

PLOTS = ("force", "cartesian_error")
TARGET_FORCE_N = 10.0


def run() -> dict[str, RunLog]:
    # The task reference carries the target: 10 N along the table's outward normal.
    scenario = Scenario().with_overrides(
        {"reference.task": "press", "duration": 3.0, "reference.force_n": TARGET_FORCE_N}
    )
    runs = {}
    for label, integral in (("PI force loop", 20.0), ("weak integral (ki = 0.5/s)", 0.5)):
        setup = build_setup(scenario)
        controller = HybridForcePositionController(
            setup.model, HybridGains(force_integral=integral), control_period=1e-3
        )
        runs[label] = simulate(setup.plant, controller, setup.trajectory, duration=3.0)
    return runs


if __name__ == "__main__":
    for label, log in run().items():
        print(label, f"final normal force {log.wrench[-1, 2]:.1f} N")
