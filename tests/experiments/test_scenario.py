"""Scenario files: round trip, every example runs, malformed files fail one line per field."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from roboctl.cli.parser import build_parser as _parser
from roboctl.experiments.scenario import (
    CLI_FIELDS,
    Scenario,
    ScenarioError,
    load_scenario,
    run_scenario,
)
from roboctl.experiments.setup import build_setup

EXAMPLES = sorted((Path(__file__).resolve().parents[2] / "examples" / "scenarios").glob("*.toml"))


def test_round_trip_load_run_save_load_gives_the_same_run(tmp_path):
    scenario = load_scenario(EXAMPLES[0]).with_overrides(
        {"duration": 0.5, "sensors.encoder_counts": 65536, "estimator.velocity": "kalman"}
    )
    first = run_scenario(scenario)
    reloaded = load_scenario(scenario.save(tmp_path / "again.toml"))
    assert reloaded == scenario
    second = run_scenario(reloaded)
    # Same scenario, same seed: bit-identical motion and commands.
    np.testing.assert_array_equal(first.log.q, second.log.q)
    np.testing.assert_array_equal(first.log.tau, second.log.tau)


def test_there_is_an_example_scenario_for_every_controller():
    from roboctl.experiments.registry import CONTROLLERS

    assert {path.stem for path in EXAMPLES} >= set(CONTROLLERS)


@pytest.fixture(scope="module")
def trained_policy(tmp_path_factory) -> str:
    """A tiny PPO policy for the policy example (the file names a folder users train into)."""
    from roboctl.learning import Algorithm, train

    out = tmp_path_factory.mktemp("policy")
    train(Algorithm.PPO, "roboctl/Track-v1", 512, out, seed=0)
    return str(out)


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_every_example_scenario_runs(path, request):
    if path.stem == "policy":
        # The example points at the folder `roboctl train` writes; train one for real.
        text = path.read_text().replace("runs/track-sac", request.getfixturevalue("trained_policy"))
        path = request.getfixturevalue("tmp_path") / "policy.toml"
        path.write_text(text)
    scenario = load_scenario(path)
    # A shorter run keeps the suite fast; the file's own duration is exercised by the docs.
    result = run_scenario(scenario.with_overrides({"duration": min(scenario.duration, 1.5)}))
    numbers = [v for v in result.metrics.values() if isinstance(v, float)]
    assert numbers
    assert np.isfinite(numbers).all()
    assert result.log.metadata["controller_name"] == scenario.law


MALFORMED = [
    ("robot = \n", "not valid TOML"),
    (
        "[plant]\nmas_scale = 1.2\n",
        "plant.mas_scale: unknown key 'mas_scale'; did you mean 'mass_scale'?",
    ),
    ("duration = 'long'\n", "duration: expected a finite number, got 'long'"),
    ("[plant]\nfriction = 1\n", "plant.friction: expected true or false, got 1"),
    (
        "[controller]\nname = 'computed_tork'\n",
        "controller.name: unknown controller 'computed_tork'; did you mean 'computed_torque'?",
    ),
    ("[reference]\ntask = 'pres'\n", "reference.task: expected one of"),
    ("[plant]\ntimestep = 0\n", "plant.timestep: must be positive, got 0.0"),
]


@pytest.mark.parametrize(("text", "message"), MALFORMED)
def test_malformed_scenarios_name_the_field(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    lines = str(info.value).splitlines()
    assert len(lines) == 1
    assert message in lines[0]


def test_a_gain_the_law_refuses_names_the_field_before_anything_runs(tmp_path):
    # Gains are checked against the robot's joints when the setup is built (before the run).
    path = tmp_path / "bad.toml"
    path.write_text("[controller]\nname = 'pid'\n[controller.gains]\nkp = -400\n")
    with pytest.raises(ScenarioError) as info:
        build_setup(load_scenario(path))
    (line,) = str(info.value).splitlines()
    assert "controller.gains.kp: invalid gain 'kp': must be positive" in line


def test_every_problem_is_reported_on_its_own_line():
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict({"duration": -1.0, "plant": {"mass_scale": 0.0, "payload_kg": -2.0}})
    assert len(info.value.problems) == 3


def test_every_run_flag_maps_to_a_scenario_field():
    run = next(
        action.choices["run"]
        for action in _parser()._actions
        if getattr(action, "choices", None) and "run" in action.choices
    )
    # Where the results go and how the run is watched are not part of the run it describes;
    # nor is trusting a policy's code, which a scenario file must never be able to grant.
    flags = {a.dest for a in run._actions if a.option_strings} - {
        "help", "settings", "json", "log", "out", "viewer", "trust_policy_code",
    }  # fmt: skip
    assert flags == set(CLI_FIELDS)
    defaults = Scenario()
    for path in CLI_FIELDS.values():
        node = defaults
        for key in path.split("."):
            node = getattr(node, key)  # raises if the path does not exist


def test_overrides_by_dotted_path():
    scenario = Scenario().with_overrides(
        {"plant.mass_scale": 1.3, "controller.gains.kp": 300.0, "seed": 4}
    )
    assert scenario.plant.mass_scale == 1.3
    assert scenario.controller.gains == {"kp": 300.0}
    with pytest.raises(ScenarioError, match="plnt: unknown key 'plnt'; did you mean 'plant'"):
        Scenario().with_overrides({"plnt.mass_scale": 1.0})


@pytest.mark.parametrize(
    "path",
    sorted((Path(__file__).resolve().parents[2] / "examples" / "sweeps").glob("*.toml")),
    ids=lambda p: p.stem,
)
def test_example_sweeps_are_valid(path):
    from roboctl.experiments import load_sweep

    sweep = load_sweep(path)
    assert len(sweep.points) >= 2  # every point already validated as a scenario


def test_a_scenario_result_crosses_process_boundaries():
    # Sweeps and process pools send results between processes: nothing unpicklable (a
    # simulator, a model) may ride along.
    import pickle

    result = run_scenario(Scenario().with_overrides({"duration": 1.0, "plant.kind": "rigid"}))
    again = pickle.loads(pickle.dumps(result))
    assert again.metrics == result.metrics


@pytest.mark.parametrize(
    "text", ["new\nline.urdf", 'quote"d.urdf', "back\\slash.urdf", "t\tab.urdf"]
)
def test_saved_strings_reload_whatever_they_hold(tmp_path, text):
    scenario = Scenario.from_dict({"robot": {"name": "arm", "file": text}})
    assert load_scenario(scenario.save(tmp_path / "s.toml")) == scenario
