"""Hybrid force/position on the press task: 10 N along the table normal, a line across it."""

from roboctl import RunLog, simulate
from roboctl.controllers.task_space import HybridForcePositionController, HybridGains
from roboctl.experiments.task_motion import TaskKind, TaskMotionRun

PLOTS = ("force", "cartesian_error")
TARGET_FORCE_N = 10.0


def run() -> dict[str, RunLog]:
    setup = TaskMotionRun(task=TaskKind.PRESS, duration=3.0, force_n=TARGET_FORCE_N)
    runs = {}
    for label, integral in (("PI force loop", 20.0), ("weak integral (ki = 0.5/s)", 0.5)):
        model, plant, reference = setup.build()
        controller = HybridForcePositionController(
            model,
            HybridGains(force_integral=integral),
            control_period=1e-3,
            normal=(0.0, 0.0, 1.0),  # the table's outward normal, world frame
            target_force=TARGET_FORCE_N,
        )
        runs[label] = simulate(plant, controller, reference, duration=3.0)
    return runs


if __name__ == "__main__":
    for label, log in run().items():
        print(label, f"final normal force {log.wrench[-1, 2]:.1f} N")
