"""The Plant protocol is the robot boundary: simulators and the UDP link are all Plants, and
the same guarded controller runs on the engine in-process and over the link."""

from __future__ import annotations

import numpy as np

from roboctl.capability import Capability
from roboctl.controllers import ComputedTorqueController
from roboctl.models import load_robot, robot_description
from roboctl.plants import MujocoPlant, RigidBodyPlant
from roboctl.plants.plant import Plant, SimulatedPlant
from roboctl.runtime import RunLog, control_loop
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.runtime.udp_link import UdpRobotLink
from roboctl.trajectories import QuinticTrajectory

from .robot_server_fixture import robot_server_fixture  # noqa: F401 - the fixture

PANDA = load_robot("panda")


def test_simulators_are_simulated_plants():
    for plant in (MujocoPlant(robot_description("panda")), RigidBodyPlant(PANDA)):
        assert isinstance(plant, Plant)
        assert isinstance(plant, SimulatedPlant)
        assert plant.provides is Capability.NONE  # no F/T sensor fitted


def guarded() -> SafetyController:
    # The stale-sensor watchdog as run_remote sets it for the link (20 ticks): a loaded
    # machine may stall the server for a few ticks, which is no fault of the law's.
    inner = ComputedTorqueController(PANDA, ComputedTorqueController.default_gains(PANDA))
    limits = SafetyLimits.from_model(PANDA, stale_sensor_ticks=20)
    return SafetyController(inner, PANDA, limits=limits)


def run(plant: Plant, controller: SafetyController, trajectory, duration: float) -> RunLog:
    """The one engine, whatever the plant; the run must complete without a fault."""
    engine = control_loop(plant, controller, trajectory, control_period=plant.timestep)
    result = engine.run(duration, q0=trajectory.sample(0.0).q)
    assert result.fault is None
    assert result.log is not None
    return result.log


def test_one_controller_runs_in_process_and_over_udp(robot_server):
    trajectory = QuinticTrajectory(PANDA.home, PANDA.home + 0.1, 0.3)
    local_controller = guarded()
    local = run(MujocoPlant(robot_description("panda")), local_controller, trajectory, 0.4)
    remote_controller = guarded()
    with UdpRobotLink(robot_server.address) as link:
        assert isinstance(link, Plant)
        # A robot behind a link gives readings only: no exact state for the log.
        assert not isinstance(link, SimulatedPlant)
        assert link.dof == 7
        assert link.timestep == 1e-3
        assert link.provides is Capability.NONE
        remote = run(link, remote_controller, trajectory, 0.4)
    assert remote.steps == local.steps == 400
    assert np.isnan(remote.q).all()
    assert remote_controller.trips == ()
    assert local_controller.trips == ()
    # Both settle on the goal: ω = 20 rad/s computed torque, 0.1 s after a 0.3 s move.
    # The remote run may hold a command or extrapolate a state now and then; the local
    # one never does. Tolerance: a few per cent of the 0.1 rad move.
    goal = PANDA.home + 0.1
    assert np.abs(local.q_measured[-1] - goal).max() < 5e-3
    assert np.abs(remote.q_measured[-1] - goal).max() < 5e-3
    np.testing.assert_allclose(remote.q_measured[-1], local.q_measured[-1], atol=5e-3)
