"""The [robot] section: the short form, the table form, and what each field does."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.experiments.scenario import RobotSettings, Scenario, ScenarioError, load_scenario
from roboctl.experiments.setup import build_setup
from roboctl.models.builtin import BUILTIN_ROBOTS, PUMA560_DH
from roboctl.models.robot_model import RobotModel
from roboctl.plants.mujoco_plant import MujocoPlant


def test_the_short_form_reads_a_name_or_a_path_and_writes_back_the_same():
    assert Scenario.from_dict({"robot": "ur5"}).robot == RobotSettings(name="ur5")
    path = str(BUILTIN_ROBOTS["ur5"].path)
    assert Scenario.from_dict({"robot": path}).robot.file == path
    assert Scenario.from_dict({"robot": "ur5"}).to_dict()["robot"] == "ur5"


def test_a_table_round_trips_through_toml(tmp_path):
    scenario = Scenario.from_dict(
        {
            "robot": {
                "name": "puma560",
                "dh": PUMA560_DH.to_dict(),
                "home": [0.0, 0.785, 3.14, 0.0, 0.785, 0.0],
            },
            "controller": {"name": "computed_torque"},
        }
    )
    saved = scenario.save(tmp_path / "s.toml")
    assert load_scenario(saved) == scenario


def test_a_relative_robot_file_is_read_from_the_scenario_folder(tmp_path):
    folder = tmp_path / "project"
    (folder / "robots").mkdir(parents=True)
    (folder / "robots" / "arm.xml").write_text(BUILTIN_ROBOTS["planar2"].path.read_text())
    (folder / "s.toml").write_text('[robot]\nfile = "robots/arm.xml"\n')
    scenario = load_scenario(folder / "s.toml")
    assert scenario.robot.file == str(folder / "robots" / "arm.xml")


def test_a_dh_scenario_runs_computed_torque_on_the_mujoco_plant_with_the_tables_dynamics():
    scenario = load_scenario("examples/scenarios/puma560_dh.toml")
    setup = build_setup(scenario)
    assert isinstance(setup.plant, MujocoPlant)
    python = RobotModel(PUMA560_DH.build_pinocchio_model(), name="puma560", tool_frame="tool")
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 6)
        # The same table through the scenario and through Python: the same model, to
        # round-off (both evaluate one Pinocchio model built by the same code).
        np.testing.assert_allclose(setup.model.mass_matrix(q), python.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(setup.model.gravity(q), python.gravity(q), atol=1e-10)
        # And the MuJoCo plant generated from the table agrees with it (see agreement.py).
        setup.plant.set_state(q, np.zeros(6))
        np.testing.assert_allclose(setup.plant.mass_matrix(), python.mass_matrix(q), atol=1e-10)
    # Computed torque on a plant that matches its model tracks to the integrator's error
    # (MuJoCo's semi-implicit step against the law's 1 ms hold): well under 1 mrad.
    log = setup.run().log
    assert np.abs(log.joint_error).max() < 1e-3


@pytest.mark.parametrize(
    ("robot", "message"),
    [
        ({"name": "pnda"}, "robot.name: unknown robot 'pnda'"),
        ({"file": "a.urdf", "dh": PUMA560_DH.to_dict()}, "robot.dh: a robot is a file or a DH"),
        ({"tool_offset": [0.0, 0.1]}, "robot.tool_offset: expected three numbers"),
        ({"dh": {"convention": "standard", "links": [{"a": 0}]}}, "robot.dh.links[0]"),
        ({"locked_joints": {"j": "x"}}, "robot.locked_joints: expected a table of name = number"),
    ],
)
def test_robot_settings_problems_are_one_line_each(robot, message):
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict({"robot": robot})
    assert any(line.startswith(message) for line in info.value.problems), info.value.problems
