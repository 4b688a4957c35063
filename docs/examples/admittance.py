"""Admittance: a compliant reference shaped from the F/T reading, tracked by a stiff inner loop."""

from roboctl import RunLog, simulate
from roboctl.controllers.task_space import (
    AdmittanceController,
    AdmittanceGains,
    CartesianImpedanceController,
    CartesianImpedanceGains,
    CoriolisCompensation,
)
from roboctl.experiments.scenario import Scenario
from roboctl.experiments.setup import build_setup

PLOTS = ("force", "cartesian_error")


def run() -> dict[str, RunLog]:
    # The press task: a table 5 mm below the tool, a wrist F/T sensor, press, slide 20 cm.
    setup = build_setup(Scenario().with_overrides({"reference.task": "press", "duration": 3.0}))
    model = setup.model
    inner = CartesianImpedanceController(  # ≈ 10× stiffer than the admittance
        model,
        CartesianImpedanceGains.critically_damped(
            model, translational_stiffness=2e4, rotational_stiffness=1e3
        ),
        coriolis=CoriolisCompensation.CORIOLIS,
    )
    controller = AdmittanceController(inner, AdmittanceGains.defaults(model), 1e-3)
    log = simulate(setup.plant, controller, setup.trajectory, duration=3.0)
    return {"admittance (K_d = 500 N/m)": log}


if __name__ == "__main__":
    log = run()["admittance (K_d = 500 N/m)"]
    print(f"final normal force {log.wrench[-1, 2]:.1f} N")
