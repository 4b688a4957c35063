"""DH tables: both conventions against explicit transform products, DH-built robots against
the same robots loaded from their files, tables written as data (a scenario's ``[robot.dh]``)
and their one-line errors, and the PUMA 560's published table."""

from __future__ import annotations

import copy
import dataclasses
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from roboctl.errors import RobotDescriptionError
from roboctl.models import DHConvention, DHFlange, DHLink, DHTable, RobotModel, load_robot
from roboctl.models.builtin import PANDA_DH, PUMA560_DH, UR5_DH
from roboctl.models.dh import DHTableError
from roboctl.models.well_posed import check_mass_matrix

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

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


# ------------------------------------------------------------------ links: what is legal

GOOD_LINK: dict[str, Any] = {
    "a": 0.0, "alpha": 0.0, "d": 0.0, "mass": 1.0, "com": np.zeros(3), "inertia": np.eye(3),
}  # fmt: skip


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        ({"mass": -1.0}, "DH link mass: must be >= 0 [kg], got -1"),
        ({"mass": math.nan}, "DH link mass: must be a finite number [kg], got nan"),
        ({"a": "0.3"}, "DH link a: expected a number [m], got '0.3'"),
        ({"armature": -0.1}, "DH link armature: must be >= 0 [kg·m²], got -0.1"),
        ({"com": [1.0, 2.0]}, "DH link com: expected 3 numbers [m]"),
        ({"inertia": np.eye(2)}, "DH link inertia: expected a symmetric 3x3 matrix"),
        ({"inertia": -np.eye(3)}, "DH link inertia: must be positive semi-definite"),
        (
            {"inertia": [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]},
            "got eigenvalues [-1, 1, 3]",
        ),
        ({"inertia": np.triu(np.ones((3, 3)))}, "DH link inertia: must be symmetric"),
        ({"inertia": np.diag([1.0, math.nan, 1.0])}, "DH link inertia: must be finite"),
    ],
)
def test_dh_link_refuses_unphysical_data_in_one_line_naming_the_field(change, fragment):
    with pytest.raises(RobotDescriptionError) as caught:
        DHLink(**{**GOOD_LINK, **change})
    assert isinstance(caught.value, ValueError)  # callers that catch ValueError keep working
    assert fragment in str(caught.value)
    assert "\n" not in str(caught.value)


def test_zero_mass_and_singular_inertias_are_legal_links():
    # The PUMA 560's first link as published: no mass, an inertia about one axis only.
    link = DHLink(a=0, alpha=np.pi / 2, d=0, mass=0, com=np.zeros(3), inertia=np.diag([0, 0.35, 0]))
    assert link.mass == 0.0
    # A point mass, and a rod: zero principal moments.
    DHLink(**{**GOOD_LINK, "inertia": np.zeros((3, 3))})
    DHLink(**{**GOOD_LINK, "inertia": np.diag([1.0, 1.0, 0.0])})
    # A rod turned by R: its zero moment reads as about -1e-17 after rounding, still legal.
    c, s = np.cos(0.3), np.sin(0.3)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ np.array(
        [[1, 0, 0], [0, c, -s], [0, s, c]]
    )
    rod = R @ np.diag([0.0, 1.0, 1.0]) @ R.T
    DHLink(**{**GOOD_LINK, "inertia": rod})


def test_links_keep_their_own_copies_and_compare_by_value():
    com = np.array([0.1, 0.0, 0.0])
    link = DHLink(**{**GOOD_LINK, "com": com})
    com[0] = 5.0  # the caller's array stays writable and does not reach into the link
    assert link.com[0] == 0.1
    with pytest.raises(ValueError, match="read-only"):
        link.com[0] = 1.0
    same = DHLink(**{**GOOD_LINK, "com": [0.1, 0.0, 0.0]})
    assert link == same
    assert hash(link) == hash(same)
    assert link != DHLink(**{**GOOD_LINK, "com": [0.1, 0.0, 1e-15]})
    table = DHTable(DHConvention.STANDARD, (link, same))
    assert table == DHTable(DHConvention.STANDARD, (same, link))
    assert table != DHTable(DHConvention.MODIFIED, (same, link))


# ------------------------------------------------------------- tables written as data


def _toml(value: Any) -> str:
    """A TOML value (inline tables); Python's repr of a float reads back to the same float."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, str):
        return f'"{value}"'
    assert isinstance(value, float)
    return repr(value)


@st.composite
def dh_tables_with_dynamics(draw: st.DrawFn) -> DHTable:
    n = draw(st.integers(1, 7))
    values = st.floats(0.0, 10.0)
    links = []
    for _ in range(n):
        # Any PSD inertia: A Aᵀ; sometimes a diagonal one (written back as 3 numbers).
        A = np.array(draw(st.lists(st.floats(-1, 1), min_size=9, max_size=9))).reshape(3, 3)
        inertia = A @ A.T if draw(st.booleans()) else np.diag(np.diag(A @ A.T))
        links.append(
            DHLink(
                a=draw(lengths), alpha=draw(angles), d=draw(lengths), theta_offset=draw(angles),
                mass=draw(values), com=np.array(draw(st.lists(lengths, min_size=3, max_size=3))),
                inertia=inertia, armature=draw(values),
            )
        )  # fmt: skip
    flange = DHFlange(a=draw(lengths), alpha=draw(angles), d=draw(lengths), theta=draw(angles))
    names = tuple(f"j{i}" for i in range(n)) if draw(st.booleans()) else None
    gravity = np.array(draw(st.lists(st.floats(-10, 10), min_size=3, max_size=3)))
    return DHTable(draw(st.sampled_from(DHConvention)), tuple(links), flange, gravity, names)


@settings(max_examples=60, deadline=None)
@given(table=dh_tables_with_dynamics())
def test_to_dict_is_the_exact_inverse_of_from_dict_through_toml_text(table):
    data = table.to_dict()
    assert DHTable.from_dict(data) == table
    text = "\n".join(f"{k} = {_toml(v)}" for k, v in data.items())
    assert DHTable.from_dict(tomllib.loads(text)) == table


def two_links() -> dict[str, Any]:
    row = {"a": 0.5, "alpha": 0.0, "d": 0.0, "mass": 1.0, "inertia": [0.01, 0.01, 0.01]}
    return {"convention": "standard", "links": [dict(row), dict(row)]}


def test_the_three_inertia_forms_degrees_and_defaults():
    data = two_links()
    data["links"][0]["inertia"] = [1.0, 0.1, 0.2, 2.0, 0.3, 3.0]  # Ixx, Ixy, Ixz, Iyy, Iyz, Izz
    data["links"][1]["inertia"] = [[1.0, 0.1, 0.2], [0.1, 2.0, 0.3], [0.2, 0.3, 3.0]]
    table = DHTable.from_dict(data)
    np.testing.assert_array_equal(table.links[0].inertia, table.links[1].inertia)
    np.testing.assert_array_equal(table.links[0].com, np.zeros(3))  # com defaults to 0
    assert table.links[0].armature == 0.0
    assert table.links[0].theta_offset == 0.0
    np.testing.assert_array_equal(table.gravity, [0.0, 0.0, -9.81])
    assert table.flange == DHFlange()
    assert table.joint_names is None

    radians = two_links()
    radians["links"][0].update(alpha=np.pi / 2, theta_offset=-np.pi / 2)
    radians["flange"] = {"alpha": np.pi, "theta": np.pi / 2, "d": 0.1}
    degrees = copy.deepcopy(radians)
    degrees["units"] = "deg"
    degrees["links"][0].update(alpha=90, theta_offset=-90)
    degrees["flange"].update(alpha=180, theta=90)
    assert DHTable.from_dict(degrees) == DHTable.from_dict(radians)

    named = two_links()
    named["links"][0]["name"], named["links"][1]["name"] = "shoulder", "elbow"
    listed = {**two_links(), "joint_names": ["shoulder", "elbow"]}
    assert DHTable.from_dict(named).joint_names == ("shoulder", "elbow")
    assert DHTable.from_dict(named) == DHTable.from_dict(listed)


def _set(data: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """``data`` with ``path`` (``links.0.mass``) set, or deleted when ``value`` is DELETE."""
    *parents, last = path.split(".")
    node: Any = data
    for key in parents:
        node = node[int(key)] if key.isdigit() else node[key]
    if value is DELETE:
        del node[last]
    elif last.isdigit():
        node[int(last)] = value
    else:
        node[last] = value
    return data


DELETE = object()
BAD_TABLES = [
    ("links.1.mass", -1, "robot.dh.links[1].mass: must be >= 0 [kg], got -1"),
    ("links.0.mass", math.nan, "robot.dh.links[0].mass: must be a finite number [kg], got nan"),
    ("links.0.mass", DELETE, "robot.dh.links[0].mass: missing; give the link mass [kg] (0 for"),
    ("links.0.inertia", DELETE, "robot.dh.links[0].inertia: missing; give the inertia about"),
    ("links.0.alpha", DELETE, "robot.dh.links[0].alpha: missing; give the link twist [rad]"),
    ("links.0.mas", 1.0, "robot.dh.links[0].mas: unknown key 'mas'; did you mean 'mass'?"),
    ("conventoin", "x", "robot.dh.conventoin: unknown key 'conventoin'; did you mean 'convention'"),
    ("convention", "modifed", "robot.dh.convention: expected one of ['standard', 'modified'], "
     "got 'modifed'; did you mean 'modified'?"),
    ("convention", DELETE, "robot.dh.convention: missing; say 'standard'"),
    ("units", "degrees", "robot.dh.units: expected one of ['rad', 'deg'], got 'degrees'; did you"),
    ("links", [], "robot.dh.links: expected a non-empty list of link tables"),
    ("links.0", 3, "robot.dh.links[0]: expected a table (a, alpha, d, mass, inertia, ...), got 3"),
    ("links.0.a", "0.5", "robot.dh.links[0].a: expected a number [m], got '0.5'"),
    ("links.0.alpha", True, "robot.dh.links[0].alpha: expected a number [rad], got True"),
    ("links.0.d", math.inf, "robot.dh.links[0].d: must be a finite number [m], got inf"),
    ("links.0.theta_offset", [0], "robot.dh.links[0].theta_offset: expected a number [rad]"),
    ("links.0.armature", -0.1, "robot.dh.links[0].armature: must be >= 0 [kg·m²], got -0.1"),
    ("links.0.com", [1, 2], "robot.dh.links[0].com: expected 3 numbers [m], got [1, 2]"),
    ("links.0.com", [1, 2, "3"], "robot.dh.links[0].com: expected 3 numbers [m]"),
    ("links.0.inertia", [1, 2], "robot.dh.links[0].inertia: expected 3 numbers (Ixx, Iyy, Izz), "
     "6 numbers (Ixx, Ixy, Ixz, Iyy, Iyz, Izz) or a 3x3 list [kg·m²], got [1, 2]"),
    ("links.0.inertia", [[1, 0, 0], [1, 1, 0], [0, 0, 1]], "robot.dh.links[0].inertia: must be "
     "symmetric [kg·m²], got [[1, 0, 0], [1, 1, 0], [0, 0, 1]]; give the principal moments"),
    ("links.0.inertia", [-1, 1, 1], "robot.dh.links[0].inertia: must be positive semi-definite "
     "[kg·m²] (no negative principal moment), got eigenvalues [-1, 1, 1]"),
    ("links.0.inertia", [1, 2, 0, 1, 0, 1], "got eigenvalues [-1, 1, 3]"),
    ("links.0.name", "", "robot.dh.links[0].name: expected a non-empty joint name, got ''"),
    ("links.0.name", "j1", "robot.dh.links[1].name: missing; name every link's joint or none"),
    ("flange", {"dd": 0.1}, "robot.dh.flange.dd: unknown key 'dd'; did you mean 'd'?"),
    ("flange", {"theta": "x"}, "robot.dh.flange.theta: expected a number [rad], got 'x'"),
    ("flange", 0.1, "robot.dh.flange: expected a table (a, alpha, d, theta), got 0.1"),
    ("gravity", [0, -9.81], "robot.dh.gravity: expected 3 numbers [m/s²], got [0, -9.81]"),
    ("joint_names", ["j1"], "robot.dh.joint_names: 1 names for 2 links; give one name per link"),
    ("joint_names", ["j", "j"], "robot.dh: joint names must be distinct, ['j'] repeat"),
    ("joint_names", "j1 j2", "robot.dh.joint_names: expected a list of joint names, got 'j1 j2'"),
]  # fmt: skip


@pytest.mark.parametrize(("path", "value", "message"), BAD_TABLES, ids=[b[0] for b in BAD_TABLES])
def test_each_bad_table_entry_is_one_line_naming_its_field(path, value, message):
    with pytest.raises(RobotDescriptionError) as caught:
        DHTable.from_dict(_set(two_links(), path, value))
    assert isinstance(caught.value, DHTableError)
    assert len(caught.value.problems) == 1, caught.value.problems
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)


def test_angles_in_degrees_are_said_so_and_every_problem_is_reported_with_its_path():
    data = {**two_links(), "units": "deg"}
    data["links"][0]["alpha"] = "90"
    data["links"][1]["mass"] = -2.0
    data["links"][1]["names"] = "elbow"
    data["links"][1]["name"] = "elbow"
    data["joint_names"] = ["shoulder", "elbow"]
    with pytest.raises(DHTableError) as caught:
        DHTable.from_dict(data, path="scenario.robot.dh")
    assert caught.value.problems == (
        "scenario.robot.dh.links[0].alpha: expected a number [deg], got '90'",
        "scenario.robot.dh.links[1].names: unknown key 'names'; did you mean 'name'? (known: a, "
        "alpha, armature, com, d, inertia, mass, name, theta_offset)",
        "scenario.robot.dh.links[1].mass: must be >= 0 [kg], got -2",
        "scenario.robot.dh.joint_names: the links also have names; give the names either as "
        "scenario.robot.dh.joint_names or as each link's name, not both",
    )
    assert str(caught.value).count("\n") == 3  # one line per problem
    with pytest.raises(DHTableError, match=r"^robot.dh: expected a table \(convention, links"):
        DHTable.from_dict([1, 2])  # type: ignore[arg-type]


# ------------------------------------------------------------------------- the PUMA 560

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "scenarios" / "puma560_dh.toml"


def test_the_scenario_example_holds_the_puma560_table():
    with EXAMPLE.open("rb") as f:
        data = tomllib.load(f)
    assert data["robot"]["name"] == "puma560"
    assert DHTable.from_dict(data["robot"]["dh"]) == PUMA560_DH


def test_puma560_builds_with_a_positive_definite_mass_matrix(rng):
    model = RobotModel(PUMA560_DH.build_pinocchio_model(), name="puma560")
    assert model.dof == 6
    assert PUMA560_DH.links[0].mass == 0.0
    check_mass_matrix(PUMA560_DH.build_pinocchio_model(), "puma560")
    # Link 1 is massless; its 0.35 kg·m² is about y1, which the standard-DH twist α1 = π/2
    # turns onto the joint axis z0. On top of the rigid-body M (positive semi-definite) the
    # armatures Jm·G² add a diagonal, so by Weyl λmin(M) >= min armature (0.17 kg·m²), up to
    # rounding (1e-12 of λmax ~ 5).
    armature = min(link.armature for link in PUMA560_DH.links)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        assert np.linalg.eigvalsh(model.mass_matrix(q)).min() >= armature - 1e-12
    # At q = 0, joint 1 turns link 1 about its y1 axis; nothing of links 2-6 cancels it.
    assert model.mass_matrix(np.zeros(6))[0, 0] > 0.35 + PUMA560_DH.links[0].armature


def test_puma560_gravity_torque_at_the_zero_pose_matches_the_hand_computation():
    # Standard DH at q = 0 (θ = 0): R01 = Rx(π/2), so x1 = x0, y1 = z0, z1 = -y0; frames 2 and 3
    # follow with R02 = R01 and R03 = Rx(π/2) Rx(-π/2) = I; R04 = Rx(π/2), R05 = R06 = I.
    # Origins along x0: o1 = 0, o2 = a2 = 0.4318, o3 = o4 = o5 = o6 = a2 + a3 = 0.4521 (d3 moves
    # along -y0 and d4 along z0, neither along x0).
    # Joints 2 and 3 turn about -y0 (z1, z2), through o1 and o2. With gravity g along -z0,
    # V = g Σ m z_c and ∂z_c/∂q = [(-y0) × (c - o)]_z = (c - o)_x: τ = g Σ m (x_c - x_o).
    # Joints 1, 4, 6 turn about z0 (no height change) and joint 5 about -y0 through o4, with
    # links 5, 6's CoMs at x = 0.4521 (r5 = 0, r6 along z6 = z0): all zero.
    g = 9.81
    rows = PUMA560_DH.links
    a2, a3 = rows[1].a, rows[2].a
    m = [link.mass for link in rows]
    r = [link.com for link in rows]
    # x of each CoM: o_x + (R0i r)_x; Rx(±π/2) and I all keep x.
    x = [0.0, a2 + r[1][0], a2 + a3 + r[2][0], a2 + a3 + r[3][0], a2 + a3, a2 + a3 + r[5][0]]
    assert x == pytest.approx([0.0, 0.068, 0.4318, 0.4521, 0.4521, 0.4521])
    g2 = g * sum(m[i] * x[i] for i in range(1, 6))
    g3 = g * sum(m[i] * (x[i] - a2) for i in range(2, 6))
    model = RobotModel(PUMA560_DH.build_pinocchio_model(), name="puma560")
    # 1e-12 N·m: a few roundings of numbers of order 40 (double precision, 2e-16 relative).
    np.testing.assert_allclose(model.gravity(np.zeros(6)), [0, g2, g3, 0, 0, 0], atol=1e-12)
    # The Robotics Toolbox's p560.gravload(qz) prints 0, 37.4837, 0.2489, 0, 0, 0.
    assert (g2, g3) == pytest.approx((37.4837, 0.2489), abs=1e-4)


def test_puma560_has_an_exactly_equivalent_physically_consistent_table(rng):
    # Links 1 and 3 as published break A + B >= C. An inertia c·(1 - a aᵀ) moved across a
    # joint of axis a changes nothing: ½ c (|ω|² - (a·ω)²) is the same for parent and child,
    # whose angular velocities differ by q̇ a. Link 1 takes c = 0.175 from the fixed base
    # about y1 = z0; link 3 takes c = 0.004 about z2 = -y3 from link 2.
    links = list(PUMA560_DH.links)
    c = 0.004
    links[0] = dataclasses.replace(links[0], inertia=np.diag([0.175, 0.35, 0.175]))
    links[1] = dataclasses.replace(links[1], inertia=links[1].inertia - c * np.diag([1, 1, 0.0]))
    links[2] = dataclasses.replace(links[2], inertia=links[2].inertia + c * np.diag([1, 0, 1.0]))
    consistent = dataclasses.replace(PUMA560_DH, links=tuple(links))

    def triangle(link: DHLink) -> bool:
        moments = np.linalg.eigvalsh(link.inertia)
        return bool((moments.sum() - 2 * moments >= 0).all())

    assert [triangle(link) for link in PUMA560_DH.links] == [False, True, False, True, True, True]
    assert all(triangle(link) for link in consistent.links)
    published = RobotModel(PUMA560_DH.build_pinocchio_model(), name="puma560")
    equivalent = RobotModel(consistent.build_pinocchio_model(), name="puma560-consistent")
    for _ in range(30):
        q, v = rng.uniform(-np.pi, np.pi, 6), rng.uniform(-2, 2, 6)
        # 1e-13: the same sums in another order, on entries of order 5 kg·m² and 40 N·m.
        np.testing.assert_allclose(equivalent.mass_matrix(q), published.mass_matrix(q), atol=1e-13)
        np.testing.assert_allclose(
            equivalent.nonlinear_effects(q, v), published.nonlinear_effects(q, v), atol=1e-13
        )
