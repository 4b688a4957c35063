"""RobotInterface: the same guarded controller runs in-process and over the UDP link."""

from __future__ import annotations

import numpy as np

from roboctl.controllers import ComputedTorqueController, ComputedTorqueGains
from roboctl.models import load_robot, robot_description
from roboctl.plants import MujocoPlant, RigidBodyPlant
from roboctl.runtime.remote_run import run_over_link
from roboctl.runtime.robot_interface import RobotInterface
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.udp_link import UdpRobotLink
from roboctl.trajectories import QuinticTrajectory

from .robot_server_fixture import robot_server_fixture  # noqa: F401 - the fixture

PANDA = load_robot("panda")


def test_plants_are_robot_interfaces():
    assert isinstance(MujocoPlant(robot_description("panda")), RobotInterface)
    assert isinstance(RigidBodyPlant(PANDA), RobotInterface)


def test_one_controller_runs_in_process_and_over_udp(robot_server):
    trajectory = QuinticTrajectory(PANDA.home, PANDA.home + 0.1, 0.3)

    def guarded():
        inner = ComputedTorqueController(PANDA, ComputedTorqueGains.defaults(PANDA))
        return SafetyController(inner, PANDA)

    local, completed = run_over_link(
        MujocoPlant(robot_description("panda")), guarded(), trajectory, duration=0.4,
        period=1e-3,
    )  # fmt: skip
    assert completed
    with UdpRobotLink(robot_server.address) as link:
        assert isinstance(link, RobotInterface)
        assert link.dof == 7
        assert link.timestep == 1e-3
        assert not link.measures_wrench
        remote, completed = run_over_link(
            link, guarded(), trajectory, duration=0.4, period=link.timestep
        )
    assert completed
    assert remote.trips == ()
    assert local.trips == ()
    # Both settle on the goal: ω = 20 rad/s computed torque, 0.1 s after a 0.3 s move.
    # The remote run may hold a command or extrapolate a state now and then; the local
    # one never does. Tolerance: a few per cent of the 0.1 rad move.
    goal = PANDA.home + 0.1
    assert np.abs(local.q[-1] - goal).max() < 5e-3
    assert np.abs(remote.q[-1] - goal).max() < 5e-3
    np.testing.assert_allclose(remote.q[-1], local.q[-1], atol=5e-3)
