"""simulate() and RunLog."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.controllers import PDGains, PDGravityController
from roboctl.errors import DimensionMismatch, RoboctlError
from roboctl.models import Payload, load_robot, robot_description
from roboctl.plants import MujocoPlant, RigidBodyPlant
from roboctl.runtime import RunLog, simulate, substeps_per_tick
from roboctl.trajectories import QuinticTrajectory, Setpoint


def panda_loop(control_period: float = 1e-3, timestep: float = 1e-3):
    description = robot_description("panda")
    model = description.build_model()
    plant = MujocoPlant(description, timestep=timestep)
    controller = PDGravityController(model, PDGains.critically_damped(model))
    reference = QuinticTrajectory(model.home, model.home + 0.1, duration=0.5)
    return plant, controller, reference


def test_control_period_must_be_a_multiple_of_the_plant_step():
    plant, controller, reference = panda_loop(timestep=1e-3)
    with pytest.raises(ValueError, match="not an integer multiple"):
        simulate(plant, controller, reference, duration=1.0, control_period=1.5e-3)
    with pytest.raises(ValueError, match="not an integer multiple"):
        simulate(plant, controller, reference, duration=1.0, control_period=0.5e-3)
    assert substeps_per_tick(2e-3, 1e-3) == 2
    assert substeps_per_tick(1e-3, 1e-4) == 10  # despite 1e-3 / 1e-4 = 9.999999999999998


def test_torque_is_held_over_the_substeps_of_a_tick():
    plant, controller, reference = panda_loop(timestep=5e-4)
    log = simulate(plant, controller, reference, duration=0.2, control_period=2e-3)
    assert log.steps == 100
    np.testing.assert_allclose(np.diff(log.t), 2e-3)
    assert plant.time == pytest.approx(0.2)


def test_log_records_what_happened(tmp_path):
    plant, controller, reference = panda_loop()
    log = simulate(plant, controller, reference, duration=0.3, metadata={"note": "x"})
    assert log.q.shape == (300, 7)
    np.testing.assert_array_equal(log.q_ref[0], reference.sample(0.0).q)
    np.testing.assert_allclose(log.q_ref[150], reference.sample(0.15).q)
    np.testing.assert_array_equal(log.tau, log.tau_applied)  # nothing was clipped
    assert (log.compute_time > 0).all()
    assert log.metadata["note"] == "x"
    assert log.metadata["realtime_factor"] > 0
    path = log.save(tmp_path / "run")
    assert path.suffix == ".npz"
    assert RunLog.load(path) == log


def test_loading_something_that_is_not_a_run_log_fails_clearly(tmp_path):
    with pytest.raises(RoboctlError, match="does not exist"):
        RunLog.load(tmp_path / "missing.npz")
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(RoboctlError, match="not a roboctl run log"):
        RunLog.load(other)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file")
    with pytest.raises(RoboctlError, match="cannot read run log"):
        RunLog.load(garbage)


def test_mismatched_components_are_refused_before_running():
    plant, controller, _ = panda_loop()
    with pytest.raises(DimensionMismatch, match="motion layer joints"):
        simulate(plant, controller, Setpoint(np.zeros(6)), duration=0.1)
    ur5 = load_robot("ur5")
    other = PDGravityController(ur5, PDGains.critically_damped(ur5))
    with pytest.raises(DimensionMismatch, match="servo layer joints"):
        simulate(plant, other, Setpoint(np.zeros(7)), duration=0.1)


def test_non_finite_command_never_reaches_the_plant():
    class Broken:
        requires = PDGravityController.requires
        dof = 2

        def reset(self, state):
            pass

        def compute(self, state, ref):
            from roboctl.types import TorqueCommand

            return TorqueCommand(np.array([0.0, np.inf]))

    plant = RigidBodyPlant(load_robot("planar2"))
    with pytest.raises(RoboctlError, match=r"tau has non-finite entries at indices \[1\]"):
        simulate(plant, Broken(), Setpoint(np.zeros(2)), duration=0.1)
    assert plant.time == 0.0


def test_controller_series_are_logged_and_saved(tmp_path):
    # The adaptive law logs its parameter estimate, one row per tick, through diagnostics().
    from roboctl.controllers import AdaptedParameters, AdaptiveController, AdaptiveGains

    description = robot_description("panda")
    model = description.build_model()
    controller = AdaptiveController(
        model, AdaptiveGains.defaults(model), control_period=1e-3,
        adapted=AdaptedParameters.PAYLOAD,
    )  # fmt: skip
    plant = MujocoPlant(description, payload=Payload(mass=1.0))
    reference = QuinticTrajectory(model.home, model.home + 0.1, duration=0.5)
    log = simulate(plant, controller, reference, duration=0.3)
    estimate = log.extras["parameter_estimate"]
    assert estimate.shape == (300, 10)
    assert estimate[-1, 0] > estimate[0, 0]  # the payload mass estimate has started to rise
    assert RunLog.load(log.save(tmp_path / "adaptive")) == log
