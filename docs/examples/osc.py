"""Operational space control on a 5 cm circle, with and without the null-space posture task."""

from roboctl import RunLog, simulate
from roboctl.controllers.task_space import OperationalSpaceController, OperationalSpaceGains
from roboctl.experiments.task_motion import TaskKind, TaskMotionRun

PLOTS = ("cartesian_error", "joint_error")


def run() -> dict[str, RunLog]:
    setup = TaskMotionRun(task=TaskKind.CIRCLE, duration=2.5)
    gains = OperationalSpaceGains.from_natural_frequency(20.0)  # Kp = ω², Kd = 2ω
    runs = {}
    for label, tasks in (("with posture task", None), ("no null-space task", ())):
        model, plant, reference = setup.build()
        controller = OperationalSpaceController(model, gains, null_space_tasks=tasks)
        runs[label] = simulate(plant, controller, reference, duration=2.5)
    return runs


if __name__ == "__main__":
    for label, log in run().items():
        print(label, log.steps, "ticks")
