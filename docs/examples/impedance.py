"""Impedance with the full model and the wrist F/T sensor: pressing on a table, sliding 20 cm."""

from roboctl import RunLog, simulate
from roboctl.controllers.task_space import ImpedanceController, ImpedanceGains
from roboctl.experiments.task_motion import TaskKind, TaskMotionRun

PLOTS = ("force", "cartesian_error")


def run() -> dict[str, RunLog]:
    runs = {}
    for stiffness in (5e3, 5e4):  # table stiffness [N/m], unknown to the controller
        setup = TaskMotionRun(task=TaskKind.PRESS, duration=3.0, wall_stiffness=stiffness)
        model, plant, reference = setup.build()
        controller = ImpedanceController(model, ImpedanceGains.defaults(model))
        runs[f"table {stiffness:g} N/m"] = simulate(plant, controller, reference, duration=3.0)
    return runs


if __name__ == "__main__":
    for label, log in run().items():
        print(label, f"final normal force {log.wrench[-1, 2]:.1f} N")
