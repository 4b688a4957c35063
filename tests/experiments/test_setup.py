"""The one Setup: built in one place, checked before the first tick, run by the one engine."""

from __future__ import annotations

import json

import numpy as np
import pytest

from roboctl.capability import Capability
from roboctl.cli import main
from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.pd_gravity import PDGravityController
from roboctl.controllers.joint.pid import PIDController, PIDGains
from roboctl.controllers.task_space.impedance import ImpedanceController, ImpedanceGains
from roboctl.errors import CapabilityMissing
from roboctl.experiments.advise import advise
from roboctl.experiments.metrics import summarize
from roboctl.experiments.registry import CONTROLLERS
from roboctl.experiments.scenario import JointTrajectoryKind, Scenario, ScenarioError, run_scenario
from roboctl.experiments.setup import (
    Setup,
    build_plant,
    build_setup,
    joint_target,
    joint_trajectory,
)
from roboctl.experiments.sweep_backends import execute_point
from roboctl.experiments.sweep_point import SweepPoint
from roboctl.models import robot_description
from roboctl.runtime.run_log import RunLog


def test_a_setup_is_constructible_in_python_and_checks_before_the_first_tick():
    description = robot_description("planar2")
    model = description.build_model()
    plant = build_plant(description, model)
    trajectory = joint_trajectory(JointTrajectoryKind.QUINTIC, model, 1.0)
    gains = PDGains.critically_damped(model)
    setup = Setup(
        name="mine",
        model=model,
        plant=plant,
        trajectory=trajectory,
        controller=PDGravityController(model, gains),
        control_period=1e-3,
        duration=1.0,
    )
    log = setup.run().log
    assert log.steps == 1000
    assert log.metadata["controller_name"] == "mine"
    # A law that needs an F/T sensor on a plant without one, told apart before running.
    impedance = ImpedanceController(model, ImpedanceGains.defaults(model))
    with pytest.raises(CapabilityMissing) as info:
        Setup(
            name="x", model=model, plant=plant, trajectory=trajectory, controller=impedance,
            control_period=1e-3, duration=1.0,
        )  # fmt: skip
    assert Capability.FT_SENSOR in info.value.missing
    assert Capability.TASK_REFERENCE in info.value.missing
    assert "force/torque sensor" in str(info.value)
    # A law designed for 1 ms run every 2 ms.
    pid = PIDController(model, PIDGains.defaults(model), control_period=1e-3)
    with pytest.raises(ValueError, match=r"control period of 0\.001 s"):
        Setup(
            name="x", model=model, plant=plant, trajectory=trajectory, controller=pid,
            control_period=2e-3, duration=1.0,
        )  # fmt: skip


def test_task_runs_honour_the_plant_kind_and_the_estimator():
    base = Scenario().with_overrides({"reference.task": "line", "duration": 0.2})
    rigid = build_setup(base.with_overrides({"plant.kind": "rigid"}))
    assert type(rigid.plant).__name__ == "RigidBodyPlant"
    kalman = build_setup(base.with_overrides({"estimator.velocity": "kalman"}))
    assert type(kalman.estimator).__name__ == "KalmanVelocityEstimator"
    log = kalman.run().log
    assert not np.array_equal(log.v_estimated, log.v_measured)


@pytest.mark.slow
@pytest.mark.parametrize("law", ["impedance", "admittance", "hybrid"])
def test_force_laws_run_with_a_velocity_estimator(law):
    """Every estimator passes the F/T wrench through, so the laws that need it still get it."""
    scenario = Scenario().with_overrides(
        {
            "controller.name": law,
            "reference.task": "press",
            "duration": 1.5,
            "estimator.velocity": "kalman",
            "sensors.encoder_counts": 2**20,
        }
    )
    result = run_scenario(scenario)
    log = result.log
    assert np.isfinite(log.wrench_measured).all()
    assert np.isfinite(log.tau).all()
    # It pressed: the table pushed back on the tool.
    assert result.metrics["max_normal_force_n"] > 1.0


def test_compare_and_advise_need_no_controller_flag_on_a_task(capsys):
    assert main(["compare", "--task", "press", "--duration", "1.5", "--json",
                 "--controllers", "hybrid,impedance,cartesian_impedance"]) == 0  # fmt: skip
    ranking = json.loads(capsys.readouterr().out)
    assert ranking["metric"] == "rms_force_error_n"
    assert {e["controller"] for e in ranking["ranking"]} == {
        "hybrid", "impedance", "cartesian_impedance",
    }  # fmt: skip
    assert main(["advise", "--task", "circle", "--duration", "1.0", "--json"]) == 0
    advice = json.loads(capsys.readouterr().out)
    assert advice["metric"] == "rms_tool_position_error_mm"
    measured = {e["controller"] for e in advice["ranking"]}
    task_laws = {name for name, entry in CONTROLLERS.items() if entry.task_space}
    skipped = {s["controller"] for s in advice["skipped"]}
    assert measured | skipped == set(CONTROLLERS)
    assert measured <= task_laws
    assert advice["recommendation"] == advice["ranking"][0]["controller"]


@pytest.mark.slow
def test_advise_measures_every_joint_law_and_recommends_the_measured_best():
    scenario = Scenario().with_overrides(
        {"plant.payload_kg": 3.0, "reference.trajectory": "fourier", "duration": 2.0}
    )
    advice = advise(scenario)
    measured = {entry.controller for entry in advice.comparison.ranking}
    joint_laws = {
        name for name, entry in CONTROLLERS.items()
        if not entry.task_space and not entry.needs_artifact
    }  # fmt: skip
    assert measured >= joint_laws
    scores = [entry.score for entry in advice.comparison.ranking]
    assert advice.comparison.metric == "rms_joint_error_rad"
    assert advice.recommendation == advice.comparison.ranking[int(np.argmin(scores))].controller
    # ILC rehearses the motion: its entry says how many trials the score took.
    ilc = next(e for e in advice.comparison.ranking if e.controller == "ilc")
    assert ilc.trials > 1
    assert ilc.metrics["learning_trials"] == ilc.trials
    # Only the task-space laws (a joint reference) and the untrained policy sit it out.
    task_laws = {name for name, entry in CONTROLLERS.items() if entry.task_space}
    assert {s.controller for s in advice.skipped} == task_laws | {"policy"}


def test_the_metric_names_are_one_vocabulary(tmp_path, capsys):
    """run --json, metrics.json, summarize and a sweep record carry the same names."""
    overrides = {"duration": 1.0}
    scenario = Scenario().with_overrides(overrides)
    assert main(["run", "--duration", "1.0", "--json", "--out", str(tmp_path)]) == 0
    printed = json.loads(capsys.readouterr().out)
    # Beside the metrics, run --json carries the run's safety record (trips, brakes): a
    # record of what happened, not a metric.
    assert printed.pop("safety") == {
        "enabled": True, "trips": [], "brakes_engaged_at_s": None,
        "torque_saturation_warning": None,
    }  # fmt: skip
    from_run = set(printed)
    from_file = json.loads((tmp_path / "metrics.json").read_text())
    (from_report,) = (set(m) for m in from_file.values())
    log = RunLog.load(next(tmp_path.glob("*.npz")))
    from_summarize = set(summarize(log, scenario_model()).to_dict())
    record = execute_point(SweepPoint(0, "id", overrides, scenario))
    assert from_run == from_report == from_summarize == set(record.metrics)


def scenario_model():
    return robot_description("panda").build_model()


def test_out_writes_back_the_gains_actually_used(tmp_path, capsys):
    assert main(["run", "--duration", "1.0", "--gain", "kp=300", "--json",
                 "--out", str(tmp_path)]) == 0  # fmt: skip
    capsys.readouterr()
    from roboctl.experiments.scenario import load_scenario

    written = load_scenario(tmp_path / "scenario.toml")
    gains = written.controller.gains
    assert set(gains) == {"kp", "kd"}
    assert gains["kp"] == 300.0  # as given: one value for every joint
    # Rerunning the written file gives the same run.
    first = RunLog.load(next(tmp_path.glob("*.npz")))
    again = run_scenario(written).log
    np.testing.assert_array_equal(first.q, again.q)


def test_a_setting_the_robot_cannot_honour_is_one_line_naming_the_field():
    with pytest.raises(ScenarioError) as info:
        build_setup(Scenario().with_overrides({"controller.gains.kp": -1.0}))
    (line,) = str(info.value).splitlines()
    assert line.startswith("controller.gains.kp:")
    with pytest.raises(ScenarioError, match=r"^robot: "):
        build_setup(Scenario().with_overrides({"robot": "no/such/robot.xml"}))


def test_a_step_starts_at_home_and_holds_the_target():
    # The classic step response: on the exact model, computed torque's error decays as
    # e'' + kd e' + kp e = 0 from e(0) = target − home, e'(0) = 0 — critically damped by
    # default, so it never overshoots and has settled well within the run.
    scenario = Scenario().with_overrides(
        {
            "robot": "planar2",
            "reference.trajectory": "step",
            "controller.name": "computed_torque",
            "plant.kind": "rigid",
            "duration": 1.0,
        }
    )
    setup = build_setup(scenario)
    model = setup.model
    assert np.array_equal(setup.start, model.home)
    for t in (0.0, 0.5):
        assert np.array_equal(setup.trajectory.sample(t).q, joint_target(model))
    metrics = run_scenario(scenario).metrics
    assert metrics["overshoot_percent"] < 1e-6
    assert metrics["final_joint_error_rad"] < 1e-6
