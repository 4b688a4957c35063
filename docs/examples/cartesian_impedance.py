"""Cartesian impedance without a force sensor: a 15 cm line at two tool stiffnesses."""

from roboctl import RunLog, simulate
from roboctl.controllers.task_space import CartesianImpedanceController, CartesianImpedanceGains
from roboctl.experiments.scenario import Scenario
from roboctl.experiments.setup import build_setup

PLOTS = ("cartesian_error",)


def run() -> dict[str, RunLog]:
    scenario = Scenario().with_overrides(
        {"robot": "panda", "reference.task": "line", "duration": 2.0}
    )
    runs = {}
    for stiffness in (1000.0, 4000.0):  # [N/m]
        setup = build_setup(scenario)  # a fresh plant for every run
        gains = CartesianImpedanceGains.critically_damped(
            setup.model, translational_stiffness=stiffness, rotational_stiffness=100.0
        )
        controller = CartesianImpedanceController(setup.model, gains)
        runs[f"K = {stiffness:g} N/m"] = simulate(
            setup.plant, controller, setup.trajectory, duration=2.0
        )
    return runs


if __name__ == "__main__":
    for label, log in run().items():
        print(label, log.steps, "ticks")
