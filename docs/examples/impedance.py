"""Impedance with the full model and the wrist F/T sensor: pressing on a table, sliding 20 cm."""

from roboctl import RunLog, simulate
from roboctl.controllers.task_space import ImpedanceController, ImpedanceGains
from roboctl.experiments.scenario import Scenario
from roboctl.experiments.setup import build_setup

PLOTS = ("force", "cartesian_error")


def run() -> dict[str, RunLog]:
    runs = {}
    for stiffness in (5e3, 5e4):  # table stiffness [N/m], unknown to the controller
        scenario = Scenario().with_overrides(
            {"reference.task": "press", "duration": 3.0,
             "environment.stiffness_n_per_m": stiffness}
        )  # fmt: skip
        setup = build_setup(scenario)
        controller = ImpedanceController(setup.model, ImpedanceGains.defaults(setup.model))
        runs[f"table {stiffness:g} N/m"] = simulate(
            setup.plant, controller, setup.trajectory, duration=3.0
        )
    return runs


if __name__ == "__main__":
    for label, log in run().items():
        print(label, f"final normal force {log.wrench[-1, 2]:.1f} N")
