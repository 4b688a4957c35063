"""Cartesian impedance without a force sensor: a 15 cm line at two tool stiffnesses."""

from roboctl import RunLog, simulate
from roboctl.controllers.task_space import CartesianImpedanceController, CartesianImpedanceGains
from roboctl.experiments.task_motion import TaskKind, TaskMotionRun

PLOTS = ("cartesian_error",)


def run() -> dict[str, RunLog]:
    setup = TaskMotionRun(robot="panda", task=TaskKind.LINE, duration=2.0)
    runs = {}
    for stiffness in (1000.0, 4000.0):  # [N/m]
        model, plant, reference = setup.build()  # a fresh plant for every run
        gains = CartesianImpedanceGains.critically_damped(
            model, translational_stiffness=stiffness, rotational_stiffness=100.0
        )
        controller = CartesianImpedanceController(model, gains)
        runs[f"K = {stiffness:g} N/m"] = simulate(plant, controller, reference, duration=2.0)
    return runs


if __name__ == "__main__":
    for label, log in run().items():
        print(label, log.steps, "ticks")
