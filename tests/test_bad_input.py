"""Bad input gets a one-line error that says what was wrong and how to fix it."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.errors import (
    DimensionMismatch,
    NonFiniteValue,
    RoboctlError,
    RobotDescriptionError,
    UnknownName,
)
from roboctl.models import load_robot, robot_description
from roboctl.plants import MujocoPlant, RigidBodyPlant


def one_line(error: BaseException) -> str:
    text = str(error)
    assert "\n" not in text, f"multi-line error message: {text!r}"
    return text


def test_unknown_robot_lists_the_known_ones():
    with pytest.raises(UnknownName) as info:
        load_robot("pnda")
    assert one_line(info.value) == "unknown robot 'pnda'; known: iiwa14, panda, planar2, ur5"
    assert isinstance(info.value, KeyError)


def test_unknown_frame_lists_the_known_ones(panda):
    with pytest.raises(UnknownName, match=r"unknown frame 'flange'; known: .*tool") as info:
        panda.frame_pose(panda.home, "flange")
    one_line(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(RobotDescriptionError, match="does not exist") as info:
        load_robot(tmp_path / "arm.urdf")
    one_line(info.value)


def test_unsupported_suffix(tmp_path):
    path = tmp_path / "arm.sdf"
    path.write_text("<sdf/>")
    with pytest.raises(RobotDescriptionError, match=r"suffix '\.sdf'.*MJCF.*URDF") as info:
        load_robot(path)
    one_line(info.value)


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("broken.xml", "<mujoco><worldbody>", "not valid XML"),
        ("broken.urdf", "<robot name='r'><link name='a'/><joint", "not valid XML"),
        (
            "nojoint.xml",
            "<mujoco><worldbody><body>"
            "<inertial mass='1' pos='0 0 0' diaginertia='1 1 1'/></body></worldbody></mujoco>",
            "cannot build a robot from .*: MJCF parser: no body found",
        ),
        (
            "fixed.urdf",
            "<robot name='r'><link name='a'/><link name='b'/><joint name='j' type='fixed'>"
            "<parent link='a'/><child link='b'/></joint></robot>",
            "has no joints",
        ),
        (
            "badgravity.xml",
            "<mujoco><option gravity='0 0'/><worldbody><body><joint/>"
            "<inertial mass='1' pos='0 0 0' diaginertia='1 1 1'/></body></worldbody></mujoco>",
            "gravity",
        ),
        ("noturdf.urdf", "<robot name='r'><link name='a'/><joint name='j'/></robot>", "cannot"),
    ],
)
def test_malformed_file(tmp_path, name, content, message):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(RobotDescriptionError, match=message) as info:
        load_robot(path)
    one_line(info.value)


@pytest.mark.parametrize("method", ["gravity", "mass_matrix", "frame_jacobian_world"])
def test_wrong_length_q_is_a_dimension_mismatch(panda, method):
    with pytest.raises(DimensionMismatch, match=r"q has shape \(6,\), expected \(7,\)") as info:
        getattr(panda, method)(np.zeros(6))
    one_line(info.value)
    assert isinstance(info.value, ValueError)


def test_wrong_length_v_and_tau(panda):
    with pytest.raises(DimensionMismatch, match=r"^v has shape \(3,\)"):
        panda.nonlinear_effects(panda.home, np.zeros(3))
    with pytest.raises(DimensionMismatch, match=r"^tau has shape \(8,\)"):
        panda.forward_dynamics(panda.home, np.zeros(7), np.zeros(8))
    with pytest.raises(DimensionMismatch, match=r"^a has shape \(2, 7\)"):
        panda.inverse_dynamics(panda.home, np.zeros(7), np.zeros((2, 7)))


@pytest.mark.parametrize("plant_kind", ["mujoco", "rigid"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_torque_sent_to_a_plant(plant_kind, bad):
    description = robot_description("planar2")
    plant = (
        MujocoPlant(description)
        if plant_kind == "mujoco"
        else RigidBodyPlant(description.build_model())
    )
    plant.reset(np.zeros(2))
    with pytest.raises(NonFiniteValue, match=r"^tau has non-finite entries at indices \[0\]") as e:
        plant.step(np.array([bad, 0.0]))
    one_line(e.value)
    assert plant.time == 0.0


def test_every_error_is_a_roboctl_error():
    for error in (UnknownName, RobotDescriptionError, DimensionMismatch, NonFiniteValue):
        assert issubclass(error, RoboctlError)
