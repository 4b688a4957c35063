"""Strategy selection and comparison, decided by measurement."""

from __future__ import annotations

import json

from roboctl.cli import main
from roboctl.experiments.advise import select_rules
from roboctl.experiments.compare import compare
from roboctl.experiments.scenario import Scenario


def test_adaptive_beats_computed_torque_for_a_large_unknown_payload():
    # A 3 kg load the controller's model does not have, along an exciting trajectory: the
    # rules nominate adaptive control, and measurement bears out that it learns the load
    # where computed torque with the nominal model cannot. (Which law is best overall is
    # measured by `advise` over every law: tests/experiments/test_setup.py.)
    scenario = Scenario().with_overrides(
        {"plant.payload_kg": 3.0, "reference.trajectory": "fourier", "duration": 6.0}
    )
    assert "uncertain model" in select_rules(scenario)[0].fact
    assert select_rules(scenario)[0].candidates[0] == "adaptive"
    comparison = compare(scenario, ["adaptive", "computed_torque"])
    scores = {entry.controller: entry.score for entry in comparison.ranking}
    assert scores["adaptive"] < 0.7 * scores["computed_torque"]


def test_advise_picks_force_control_when_the_task_involves_contact(capsys):
    assert main(["advise", "--controller", "hybrid", "--task", "press", "--duration", "3"]) == 0
    out = capsys.readouterr().out
    assert "the task involves contact" in out
    assert "recommendation: hybrid" in out or "recommendation: impedance" in out


def test_known_model_without_perturbation_nominates_computed_torque():
    rules = select_rules(Scenario())
    assert rules[0].candidates[0] == "computed_torque"
    declared = Scenario().with_overrides({"facts.disturbances": True})
    assert any("disturbances" in rule.fact for rule in select_rules(declared))


def test_compare_ranks_every_law_on_the_identical_setup(capsys):
    comparison = compare(
        Scenario().with_overrides({"duration": 1.5, "plant.kind": "rigid"}),
        ["pd_gravity", "computed_torque"],
    )
    # On the exact model computed torque's error is orders of magnitude below PD + gravity's.
    assert [e.controller for e in comparison.ranking] == ["computed_torque", "pd_gravity"]
    assert comparison.ranking[0].score < 0.01 * comparison.ranking[1].score
    assert main(["compare", "--controllers", "pd_gravity,pid", "--duration", "1", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["metric"] == "rms_joint_error_rad"
    assert len(result["ranking"]) == 2
