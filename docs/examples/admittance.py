"""Admittance: a compliant reference shaped from the F/T reading, tracked by a stiff inner loop."""

from roboctl import RunLog, simulate
from roboctl.controllers.task_space import (
    AdmittanceController,
    AdmittanceGains,
    CartesianImpedanceController,
    CartesianImpedanceGains,
    CoriolisCompensation,
)
from roboctl.experiments.task_motion import TaskKind, TaskMotionRun

PLOTS = ("force", "cartesian_error")


def run() -> dict[str, RunLog]:
    setup = TaskMotionRun(task=TaskKind.PRESS, duration=3.0)
    model, plant, reference = setup.build()
    inner = CartesianImpedanceController(  # ≈ 10× stiffer than the admittance
        model,
        CartesianImpedanceGains.critically_damped(
            model, translational_stiffness=2e4, rotational_stiffness=1e3
        ),
        coriolis=CoriolisCompensation.CORIOLIS,
    )
    controller = AdmittanceController(inner, AdmittanceGains.defaults(model), 1e-3)
    log = simulate(plant, controller, reference, duration=3.0)
    return {"admittance (K_d = 500 N/m)": log}


if __name__ == "__main__":
    log = run()["admittance (K_d = 500 N/m)"]
    print(f"final normal force {log.wrench[-1, 2]:.1f} N")
