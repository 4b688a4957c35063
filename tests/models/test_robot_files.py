"""Hand-written robot files, one per edge case users' files have: each loads as specified or
is refused with one line naming the file and the element."""

from __future__ import annotations

import json
import warnings

import mujoco
import numpy as np
import pytest

from roboctl.cli import main
from roboctl.errors import RobotDescriptionError, RobotFileWarning
from roboctl.experiments.scenario import Scenario, run_scenario
from roboctl.models.description import RobotDescription
from roboctl.models.friction import ViscousCoulombFriction
from roboctl.plants.agreement import check_agreement
from roboctl.plants.mujoco_model import CollisionGeometry
from roboctl.plants.mujoco_plant import MujocoPlant
from roboctl.runtime.safety_limits import SafetyLimits


def arm_urdf(
    *,
    joint2: str = "revolute",
    dynamics: str = "",
    link1_inertial: bool = True,
    extra: str = "",
    mesh: str = "",
    safety: str = "",
) -> str:
    """A vertical two-link arm (0.5 m links, 1 kg each) with a tool link, plus options."""
    inertial = (
        '<inertial><origin xyz="0 0 0.25"/><mass value="1"/>'
        '<inertia ixx="0.02" iyy="0.02" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>'
    )
    collision = (
        f'<collision><geometry><mesh filename="{mesh}"/></geometry></collision>' if mesh else ""
    )
    limit = '<limit lower="-2.5" upper="2.5" effort="100" velocity="5"/>'
    return f"""<robot name="arm">
  <link name="base"/>
  <link name="link1">{inertial if link1_inertial else ""}{collision}</link>
  <link name="link2">{inertial}</link>
  <link name="tool"/>
  <joint name="joint1" type="revolute"><parent link="base"/><child link="link1"/>
    <axis xyz="0 1 0"/>{limit}{dynamics}{safety}</joint>
  <joint name="joint2" type="{joint2}"><parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/>{limit if joint2 != "continuous" else ""}
    {dynamics}</joint>
  <joint name="tool_joint" type="fixed"><parent link="link2"/><child link="tool"/>
    <origin xyz="0 0 0.5"/></joint>
  {extra}
</robot>"""


def write(tmp_path, text: str, name: str = "arm.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def one_line_error(path, match: str, **options):
    with pytest.raises(RobotDescriptionError) as info:
        RobotDescription.from_file(path, **options)
    message = str(info.value)
    assert "\n" not in message, message
    assert str(path) in message, message
    assert match in message, message


def test_a_continuous_joint_is_an_unbounded_revolute_joint(tmp_path):
    robot = RobotDescription.from_file(write(tmp_path, arm_urdf(joint2="continuous")))
    model = robot.build_model()
    assert robot.continuous == ("joint2",)
    assert model.continuous == (False, True)
    assert model.limits.position_min[1] == -np.inf
    assert model.limits.position_max[1] == np.inf
    assert check_agreement(robot, warn=False).ok
    # Computed torque runs on the MuJoCo plant through the joint's unbounded angle.
    path = write(tmp_path, arm_urdf(joint2="continuous"))
    metrics = run_scenario(
        Scenario().with_overrides(
            {"robot": str(path), "controller.name": "computed_torque", "duration": 1.0}
        )
    ).metrics
    assert metrics["max_joint_error_rad"] < 1e-3


def test_an_empty_placeholder_limit_means_unlimited_to_model_and_plant_alike(tmp_path):
    # CAD exporters leave <limit lower="0" upper="0" effort="0" velocity="0"/> where nobody
    # filled the limits in. MuJoCo refuses an empty range; the model reads it as no limit.
    # Both read it the same one way.
    placeholder = '<limit lower="0" upper="0" effort="0" velocity="0"/>'
    text = arm_urdf().replace(
        '<limit lower="-2.5" upper="2.5" effort="100" velocity="5"/>', placeholder, 1
    )
    robot = RobotDescription.from_file(write(tmp_path, text))
    limits = robot.build_model().limits
    assert (limits.position_min[0], limits.position_max[0]) == (-np.inf, np.inf)
    assert limits.torque_max[0] == np.inf
    assert limits.velocity_max[0] == np.inf
    assert limits.position_max[1] == 2.5  # the other joint's limits are the file's
    plant = MujocoPlant(robot)
    assert plant.mj_model.jnt_limited.tolist() == [0, 1]
    assert check_agreement(robot, warn=False).ok


def test_joint_damping_and_friction_become_the_friction_law_of_model_and_plant(tmp_path):
    path = write(tmp_path, arm_urdf(dynamics='<dynamics damping="0.5" friction="0.1"/>'))
    robot = RobotDescription.from_file(path)
    assert isinstance(robot.friction, ViscousCoulombFriction)
    np.testing.assert_allclose(robot.friction.viscous, [0.5, 0.5])
    np.testing.assert_allclose(robot.friction.coulomb, [0.1, 0.1])
    base = {"robot": str(path), "controller.name": "computed_torque", "duration": 1.0}
    # Compensating the file's damping: computed torque tracks as if the joints were free
    # (the Coulomb part is compensated by its smooth model; 1 mrad bounds what is left).
    compensated = run_scenario(Scenario().with_overrides(base)).metrics
    assert compensated["max_joint_error_rad"] < 1e-3
    # --no-friction removes it from both: the plant simulates no damping at all.
    plant = MujocoPlant(robot, friction=None)
    assert not plant._model.dof_damping.any()
    assert not plant._model.dof_frictionloss.any()
    frictionless = run_scenario(Scenario().with_overrides({**base, "plant.friction": False}))
    assert frictionless.metrics["max_joint_error_rad"] < 1e-3


def test_missing_package_meshes_cost_nothing_unless_collision_is_asked_for(tmp_path):
    path = write(tmp_path, arm_urdf(mesh="package://no_such_pkg/meshes/link1.stl"))
    robot = RobotDescription.from_file(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RobotFileWarning)
        MujocoPlant(robot)  # the dynamics never need the meshes
    with pytest.warns(RobotFileWarning, match="could not be found"):
        plant = MujocoPlant(robot, collision=CollisionGeometry.MESHES)
    assert plant._model.ngeom == 0


def tetrahedron_stl(path, *, binary: bool) -> None:
    """A 1 cm tetrahedron as an STL file (MuJoCo reads binary STL only)."""
    corners = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01]], dtype="<f4")
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    if binary:
        body = b"".join(
            np.zeros(3, "<f4").tobytes() + corners[list(f)].tobytes() + b"\0\0" for f in faces
        )
        path.write_bytes(b"\0" * 80 + np.uint32(len(faces)).tobytes() + body)
    else:
        path.write_text(
            "solid t\n"
            + "".join(
                "facet normal 0 0 0\nouter loop\n"
                + "".join(f"vertex {x} {y} {z}\n" for x, y, z in corners[list(f)])
                + "endloop\nendfacet\n"
                for f in faces
            )
            + "endsolid t\n"
        )


@pytest.mark.parametrize("kind", ["binary", "ascii", "garbage"])
def test_a_package_path_resolves_meshes_and_unreadable_ones_are_dropped(tmp_path, kind):
    package = tmp_path / "share" / "arm_description"
    (package / "meshes").mkdir(parents=True)
    mesh = package / "meshes" / "link1.stl"
    if kind == "garbage":
        mesh.write_bytes(b"not a mesh at all")
    else:
        tetrahedron_stl(mesh, binary=kind == "binary")
    path = write(tmp_path, arm_urdf(mesh="package://arm_description/meshes/link1.stl"))
    robot = RobotDescription.from_file(path, package_paths=[tmp_path / "share"])
    if kind == "garbage":  # found but unreadable: dropped with one warning
        with pytest.warns(RobotFileWarning, match="could not be"):
            plant = MujocoPlant(robot, collision=CollisionGeometry.MESHES)
        assert plant._model.nmesh == 0
        return
    # Binary STL goes to MuJoCo as it is; ASCII STL (which MuJoCo cannot read) is converted.
    with warnings.catch_warnings():
        warnings.simplefilter("error", RobotFileWarning)
        plant = MujocoPlant(robot, collision=CollisionGeometry.MESHES)
    assert plant._model.nmesh == 1
    assert plant._model.mesh_vertnum[0] == 4


def test_a_massless_link_between_joints_is_legal(tmp_path):
    # URDF and Pinocchio allow a link without inertia when the links beyond it have some;
    # MuJoCo gets a 1e-12 kg floor, which shows nowhere in the dynamics.
    robot = RobotDescription.from_file(write(tmp_path, arm_urdf(link1_inertial=False)))
    model = robot.build_model()
    assert model.pinocchio_model.inertias[1].mass == 0.0
    assert check_agreement(robot, warn=False).ok
    assert np.linalg.eigvalsh(model.mass_matrix(model.home)).min() > 0


def test_a_leaf_without_mass_inertia_or_armature_is_refused_naming_it(tmp_path):
    text = arm_urdf().replace(
        '<link name="link2"><inertial><origin xyz="0 0 0.25"/><mass value="1"/>'
        '<inertia ixx="0.02" iyy="0.02" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>',
        '<link name="link2">',
    )
    with pytest.raises(RobotDescriptionError, match=r"link2|joint2") as info:
        RobotDescription.from_file(write(tmp_path, text))
    assert "\n" not in str(info.value)


def test_a_floating_joint_is_refused_by_name(tmp_path):
    extra = (
        '<link name="box"/><joint name="box_joint" type="floating"><parent link="tool"/>'
        '<child link="box"/></joint>'
    )
    one_line_error(write(tmp_path, arm_urdf(extra=extra)), "'box_joint'")


def test_an_mjcf_free_joint_is_refused_by_name(tmp_path):
    text = """<mujoco><worldbody><body name="a"><joint name="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0.1" mass="1" diaginertia="0.01 0.01 0.01"/>
      <body name="ball" pos="0 0 0.5"><freejoint name="loose"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/></body></body>
      </worldbody></mujoco>"""
    one_line_error(write(tmp_path, text, "free.xml"), "'loose'")


def test_a_mimic_joint_is_refused_unless_its_leader_is_locked(tmp_path):
    extra = (
        '<link name="finger"><inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" '
        'izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="finger_joint" type="prismatic"><parent link="tool"/><child link="finger"/>'
        '<axis xyz="1 0 0"/><limit lower="0" upper="0.04" effort="10" velocity="0.1"/>'
        '<mimic joint="joint2" multiplier="0.01" offset="0.0"/></joint>'
    )
    path = write(tmp_path, arm_urdf(extra=extra))
    one_line_error(path, "'finger_joint' mimics 'joint2'")
    # Locking the follower itself is always possible; locking a leader locks its followers.
    robot = RobotDescription.from_file(path, locked_joints={"finger_joint": 0.01})
    assert robot.dof == 2
    leader_locked = RobotDescription.from_file(path, locked_joints={"joint2": 1.0})
    assert leader_locked.locked == {"joint2": 1.0, "finger_joint": 0.01}
    assert leader_locked.dof == 1


def test_a_triangle_violating_mjcf_inertia_is_a_warning_naming_the_link(tmp_path):
    text = """<mujoco><compiler balanceinertia="true"/><worldbody>
      <body name="upper"><joint name="j1" axis="0 1 0"/>
        <inertial pos="0 0 0.25" mass="1" diaginertia="0.02 0.02 0.001"/>
        <body name="lower" pos="0 0 0.5"><joint name="j2" axis="0 1 0"/>
          <inertial pos="0 0 0.25" mass="1" diaginertia="0.1 0.01 0.01"/>
          <site name="tool" pos="0 0 0.5"/></body></body></worldbody></mujoco>"""
    robot = RobotDescription.from_file(write(tmp_path, text, "tri.xml"))
    with pytest.warns(RobotFileWarning, match="'lower'.*triangle inequality"):
        agreement = check_agreement(robot)
    assert not agreement.ok


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"tool_frame": "tol"}, "did you mean 'tool'"),
        ({"tool_frame": "base"}, "fixed to the base"),
        ({"locked_joints": {"joint9": 0.0}}, "'joint9' is not a joint"),
        ({"locked_joints": {"joint2": 3.0}}, "outside its limits"),
        ({"locked_joints": {"joint1": 0.0, "joint2": 0.0}}, "every joint is locked"),
        ({"home": [0.0]}, "home needs 2"),
    ],
)
def test_robot_file_options_are_checked_in_one_line(tmp_path, options, match):
    one_line_error(write(tmp_path, arm_urdf()), match, **options)


def test_tool_frame_and_offset(tmp_path):
    path = write(tmp_path, arm_urdf())
    robot = RobotDescription.from_file(path)
    assert robot.tool_frame == "tool"  # a frame called tool, on the last joint
    offset = RobotDescription.from_file(path, tool_frame="link2", tool_offset=[0, 0, 0.3])
    model = offset.build_model()
    np.testing.assert_allclose(
        model.frame_pose(np.zeros(2), "tcp").translation, [0.0, 0.0, 0.8], atol=1e-12
    )
    assert MujocoPlant(offset)._tool_site >= 0  # contact and F/T act at the offset point


def test_safety_controller_soft_limits_set_the_safety_walls(tmp_path):
    safety = (
        '<safety_controller soft_lower_limit="-2.3" soft_upper_limit="2.4" '
        'k_position="10" k_velocity="1"/>'
    )
    robot = RobotDescription.from_file(write(tmp_path, arm_urdf(safety=safety)))
    limits = SafetyLimits.from_model(robot.build_model())
    # Joint 1: the band runs from the soft limits to the hard ±2.5 (the narrower, 0.1 rad);
    # joint 2 has no safety controller: the default margin.
    np.testing.assert_allclose(limits.position_margin, [0.1, 0.05])


def test_inspect_prints_the_facts_and_the_agreement(tmp_path, capsys):
    path = write(tmp_path, arm_urdf(joint2="continuous", dynamics='<dynamics damping="0.2"/>'))
    assert main(["robots", "--inspect", str(path), "--json"]) == 0
    facts = json.loads(capsys.readouterr().out)
    assert [j["kind"] for j in facts["joints"]] == ["revolute", "continuous"]
    assert facts["joints"][0]["damping"] == 0.2
    assert facts["tool_frame"] == "tool"
    assert facts["agreement"]["ok"] is True
    assert facts["total_mass_kg"] == pytest.approx(2.0)
    assert main(["robots", "--inspect", str(path)]) == 0
    assert "agree" in capsys.readouterr().out
    # The generated plant as an MJCF file: MuJoCo loads it to the same dynamics.
    mjcf = tmp_path / "arm_plant.xml"
    assert main(["robots", "--inspect", str(path), "--mjcf", str(mjcf), "--json"]) == 0
    capsys.readouterr()
    assert check_agreement(
        RobotDescription.from_file(path), mujoco.MjModel.from_xml_path(str(mjcf)), warn=False
    ).ok


def test_run_takes_the_robot_file_flags(tmp_path, capsys):
    extra = (
        '<link name="finger"><inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" '
        'izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="finger_joint" type="prismatic"><parent link="tool"/><child link="finger"/>'
        '<axis xyz="1 0 0"/><limit lower="0" upper="0.04" effort="10" velocity="0.1"/></joint>'
    )
    path = write(tmp_path, arm_urdf(extra=extra))
    argv = ["run", "--robot", str(path), "--lock", "finger_joint=0.02", "--duration", "0.5"]
    assert main([*argv, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["max_joint_error_rad"] < 0.05
    assert main([*argv, "--lock", "joint7=0"]) == 2
    assert "'joint7' is not a joint" in capsys.readouterr().err
