"""Operational space control on a 5 cm circle, with and without the null-space posture task."""

from roboctl import RunLog, simulate
from roboctl.controllers.task_space import OperationalSpaceController, OperationalSpaceGains
from roboctl.experiments.scenario import Scenario
from roboctl.experiments.setup import build_setup

PLOTS = ("cartesian_error", "joint_error")


def run() -> dict[str, RunLog]:
    scenario = Scenario().with_overrides({"reference.task": "circle", "duration": 2.5})
    gains = OperationalSpaceGains.from_natural_frequency(20.0)  # Kp = ω², Kd = 2ω
    runs = {}
    for label, tasks in (("with posture task", None), ("no null-space task", ())):
        setup = build_setup(scenario)
        controller = OperationalSpaceController(setup.model, gains, null_space_tasks=tasks)
        runs[label] = simulate(setup.plant, controller, setup.trajectory, duration=2.5)
    return runs


if __name__ == "__main__":
    for label, log in run().items():
        print(label, log.steps, "ticks")
