"""DH tables: both conventions against explicit transform products, and DH-built robots
against the same robots loaded from their files."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from roboctl.models import DHConvention, DHFlange, DHLink, DHTable, RobotModel, load_robot
from roboctl.models.builtin import PANDA_DH, UR5_DH

from ..conftest import random_configuration


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def textbook_tool_pose(table: DHTable, q: np.ndarray) -> np.ndarray:
    """Tool pose as the product of the convention's elementary transforms."""
    T = np.eye(4)
    for link, qi in zip(table.links, q, strict=True):
        theta = qi + link.theta_offset
        if table.convention is DHConvention.STANDARD:
            T = T @ rot_z(theta) @ trans(0, 0, link.d) @ trans(link.a, 0, 0) @ rot_x(link.alpha)
        else:
            T = T @ rot_x(link.alpha) @ trans(link.a, 0, 0) @ rot_z(theta) @ trans(0, 0, link.d)
    f = table.flange
    if table.convention is DHConvention.STANDARD:
        return T @ rot_z(f.theta) @ trans(0, 0, f.d) @ trans(f.a, 0, 0) @ rot_x(f.alpha)
    return T @ rot_x(f.alpha) @ trans(f.a, 0, 0) @ rot_z(f.theta) @ trans(0, 0, f.d)


lengths = st.floats(-1.0, 1.0)
angles = st.floats(-np.pi, np.pi)


@st.composite
def dh_tables(draw: st.DrawFn) -> DHTable:
    n = draw(st.integers(1, 7))
    links = tuple(
        DHLink(
            a=draw(lengths),
            alpha=draw(angles),
            d=draw(lengths),
            theta_offset=draw(angles),
            mass=1.0,
            com=np.zeros(3),
            inertia=np.eye(3) * 0.01,
        )
        for _ in range(n)
    )
    flange = DHFlange(a=draw(lengths), alpha=draw(angles), d=draw(lengths), theta=draw(angles))
    return DHTable(draw(st.sampled_from(DHConvention)), links, flange)


@settings(max_examples=60, deadline=None)
@given(table=dh_tables(), data=st.data())
def test_tool_pose_is_the_product_of_the_conventions_transforms(table, data):
    q = np.array([data.draw(angles) for _ in table.links])
    model = RobotModel(table.build_pinocchio_model(), name="dh")
    np.testing.assert_allclose(
        model.frame_pose(q).homogeneous, textbook_tool_pose(table, q), atol=1e-12
    )


def test_standard_planar_two_link_matches_trigonometry():
    link = {"alpha": 0.0, "d": 0.0, "mass": 1.0, "com": np.zeros(3), "inertia": np.eye(3)}
    table = DHTable(DHConvention.STANDARD, (DHLink(a=0.7, **link), DHLink(a=0.4, **link)))
    model = RobotModel(table.build_pinocchio_model(), name="2r")
    q = np.array([0.3, 0.9])
    expected = [0.7 * np.cos(0.3) + 0.4 * np.cos(1.2), 0.7 * np.sin(0.3) + 0.4 * np.sin(1.2), 0]
    np.testing.assert_allclose(model.frame_pose(q).translation, expected, atol=1e-15)


def test_standard_dh_inertia_is_carried_from_frame_i_to_the_joint():
    # One link along x1 with its CoM at the origin of frame 1, the link's far end (a = 0.5 m).
    # With gravity along -y of the base, V = m g a sin q, so the gravity torque is m g a cos q:
    # it is only right if the inertia was moved from frame 1 back to the joint.
    link = DHLink(a=0.5, alpha=0.0, d=0.0, mass=2.0, com=np.zeros(3), inertia=np.eye(3) * 1e-3)
    table = DHTable(DHConvention.STANDARD, (link,), gravity=np.array([0.0, -9.81, 0.0]))
    model = RobotModel(table.build_pinocchio_model(), name="pendulum")
    for q in (0.0, 0.4, 2.0):
        assert model.gravity(np.array([q]))[0] == pytest.approx(2.0 * 9.81 * 0.5 * np.cos(q))


@pytest.mark.parametrize(("name", "table"), [("panda", PANDA_DH), ("ur5", UR5_DH)])
def test_robot_built_from_dh_table_equals_the_robot_loaded_from_its_file(name, table, rng):
    from_file = load_robot(name)
    from_dh = RobotModel(table.build_pinocchio_model(), name=f"{name}-dh")
    np.testing.assert_allclose(from_dh.armature, from_file.armature, atol=0)
    for _ in range(50):
        q = random_configuration(from_file, rng)
        v = rng.uniform(-2, 2, from_file.dof)
        np.testing.assert_allclose(from_dh.mass_matrix(q), from_file.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(
            from_dh.nonlinear_effects(q, v), from_file.nonlinear_effects(q, v), atol=1e-11
        )
        np.testing.assert_allclose(
            from_dh.frame_pose(q).homogeneous, from_file.frame_pose(q).homogeneous, atol=1e-12
        )
    # Same bodies in the same joint frames, not merely the same dynamics.
    np.testing.assert_allclose(
        from_dh.dynamic_parameters(), from_file.dynamic_parameters(), atol=1e-12
    )


def test_dh_link_rejects_unphysical_inertial_data():
    good = {"a": 0.0, "alpha": 0.0, "d": 0.0, "com": np.zeros(3), "inertia": np.eye(3)}
    with pytest.raises(ValueError, match="mass"):
        DHLink(mass=-1.0, **good)
    with pytest.raises(ValueError, match="positive definite"):
        DHLink(**{**good, "inertia": -np.eye(3)}, mass=1.0)
    with pytest.raises(ValueError, match="armature"):
        DHLink(**good, mass=1.0, armature=-0.1)
