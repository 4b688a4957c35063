"""Third-party robot files as users have them: URDFs from ROS description packages (the
``example-robot-data`` package, installed with the test extra) and a Gymnasium MJCF arm.

For each: it loads on both plants (collision meshes resolved from ``package://`` URIs when
asked), Pinocchio and MuJoCo agree on ``M`` and the bias forces to 1e-8 relative at 20 random
states, and computed torque and OSC (position-only below six joints) track a short reference
on the exact model to better than 1 mrad / 1 mm.
"""

from __future__ import annotations

import importlib.metadata
import os
import warnings
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import pytest

from roboctl.errors import RobotFileWarning
from roboctl.experiments.scenario import Scenario, run_scenario
from roboctl.models.description import RobotDescription
from roboctl.plants.agreement import TOLERANCE, check_agreement
from roboctl.plants.mujoco_model import CollisionGeometry
from roboctl.plants.mujoco_plant import MujocoPlant
from roboctl.plants.rigid_body_plant import RigidBodyPlant

ROBOTS = Path(
    str(
        importlib.metadata.distribution("example-robot-data").locate_file(
            "cmeel.prefix/share/example-robot-data/robots"
        )
    )
)
GYM_ASSETS = Path(os.path.dirname(gymnasium.__file__)) / "envs" / "mujoco" / "assets"

#: name -> (file, locked joints, home posture [rad], duration of the joint move [s]). The
#: homes are away from singularities (q = 0 is a stretched arm for several of them); the
#: Kinova's 0.63 rad/s joint limits need a slower move.
CORPUS: dict[str, tuple[Path, dict[str, float], list[float], float]] = {
    "ur5": (
        ROBOTS / "ur_description/urdf/ur5_robot.urdf", {}, [0, -1.57, 1.57, -1.57, -1.57, 0], 1.0
    ),
    "panda_with_gripper": (
        ROBOTS / "panda_description/urdf/panda.urdf",
        {"panda_finger_joint1": 0.02},  # its mimic follower is locked with it
        [0, -0.785, 0, -2.356, 0, 1.571, 0.785],
        1.0,
    ),
    "kinova_continuous": (
        ROBOTS / "kinova_description/robots/kinova.urdf", {}, [0, 3.6, 1.0, -2.0, 1.4, 0.0], 2.0
    ),
    "so100_hobby": (
        ROBOTS / "so_arm_description/urdf/so100.urdf",
        {"gripper": 0.0},
        [0, 1.0, -1.0, 0.5, 0.0],
        1.0,
    ),
    "pusher_mjcf": (
        GYM_ASSETS / "pusher_v5.xml",
        {"obj_slidex": 0.0, "obj_slidey": 0.0, "goal_slidex": 0.0, "goal_slidey": 0.0},
        [0.0, 0.3, 0.0, -1.0, 0.0, -0.5, 0.0],
        1.0,
    ),
}  # fmt: skip


def description(name: str) -> RobotDescription:
    path, locked, home, _ = CORPUS[name]
    return RobotDescription.from_file(path, locked_joints=locked, home=home)


def scenario(name: str, **overrides: Any) -> Scenario:
    path, locked, home, duration = CORPUS[name]
    base = {
        "robot.file": str(path),
        "robot.name": name,
        "robot.locked_joints": locked,
        "robot.home": home,
        "plant.kind": "rigid",  # the exact model: tracking errors are the law's alone
        "plant.friction": False,  # the files' joint damping is what the task laws do not cancel
        "duration": duration,
    }
    return Scenario().with_overrides({**base, **overrides})


@pytest.mark.parametrize("name", CORPUS)
def test_the_file_loads_on_both_plants(name):
    robot = description(name)
    model = robot.build_model()
    mujoco_plant = MujocoPlant(robot)
    rigid = RigidBodyPlant(model)
    assert mujoco_plant.dof == rigid.dof == model.dof
    reading = mujoco_plant.reset(model.home)
    np.testing.assert_allclose(reading.q, model.home)
    assert model.frame_id(robot.tool_frame) >= 0


@pytest.mark.parametrize("name", CORPUS)
def test_pinocchio_and_mujoco_agree_at_20_random_states(name):
    agreement = check_agreement(description(name), samples=20, warn=False)
    assert agreement.mass_matrix_error <= TOLERANCE, agreement.summary()
    assert agreement.bias_error <= TOLERANCE, agreement.summary()


@pytest.mark.parametrize("name", CORPUS)
def test_computed_torque_tracks_the_joint_move_within_a_milliradian(name):
    # Computed torque on the exact model makes the error obey ë + Kd ė + Kp e = 0 from zero
    # initial error; what remains is the plant's RK4 step and the hold of the torque over a
    # tick, far below 1 mrad on a 1 s move.
    metrics = run_scenario(scenario(name, **{"controller.name": "computed_torque"})).metrics
    assert metrics["max_joint_error_rad"] < 1e-3


@pytest.mark.parametrize("name", CORPUS)
def test_osc_tracks_the_line_within_a_millimetre(name):
    # Khatib's law on the exact model decouples the tool: its error obeys the same linear,
    # critically damped equation as above (the 15 cm line over 1 s starts at rest). The claim
    # is the law's, so it runs without the safety layer: on the Kinova and the SO-100 the line
    # asks one joint for a few tenths of a percent more than its velocity limit, which the
    # layer rightly stops (tests/runtime/test_fault_matrix.py checks the layer).
    settings = {"controller.name": "osc", "reference.task": "line", "duration": 2.0}
    metrics = run_scenario(scenario(name, **settings, safety=False)).metrics
    assert metrics["max_tool_position_error_mm"] < 1.0
    if description(name).dof >= 6:
        assert metrics["max_tool_orientation_error_deg"] < np.rad2deg(1e-3)


@pytest.mark.parametrize("name", [n for n in CORPUS if CORPUS[n][0].suffix == ".urdf"])
def test_collision_meshes_resolve_and_load(name):
    # The meshes are package://example-robot-data/... URIs, found by walking up from the URDF:
    # every one becomes a mesh geom, STL read by MuJoCo, the Kinova's COLLADA files converted
    # by the meshes extra (which the test extra installs); none is dropped, so no warning.
    robot = description(name)
    assert robot.urdf is not None
    meshes = [s for s in robot.urdf.collisions if s.kind == "mesh"]
    assert meshes, "the corpus URDFs all carry collision meshes"
    with warnings.catch_warnings():
        warnings.simplefilter("error", RobotFileWarning)
        plant = MujocoPlant(robot, collision=CollisionGeometry.MESHES)
    assert plant._model.nmesh == len(meshes)


def test_an_unreadable_mesh_is_dropped_with_one_warning(tmp_path):
    # The panda's package renamed out of reach: no mesh can be found, each goes, with one
    # warning for all; the dynamics do not change.
    path, locked, home, _ = CORPUS["panda_with_gripper"]
    text = path.read_text().replace("package://example-robot-data/", "package://missing_pkg/")
    moved = tmp_path / "panda.urdf"
    moved.write_text(text)
    robot = RobotDescription.from_file(moved, locked_joints=locked, home=home)
    with pytest.warns(RobotFileWarning, match="collision mesh") as caught:
        plant = MujocoPlant(robot, collision=CollisionGeometry.MESHES)
    assert len([w for w in caught if issubclass(w.category, RobotFileWarning)]) == 1
    assert plant._model.nmesh == 0
    assert check_agreement(robot, plant._model, warn=False).ok
