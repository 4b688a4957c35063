"""Sweep definitions, the results file and the summary: everything that needs no worker process.

The runs themselves (kill -9 and resume, local vs Ray) are in test_sweep_runs.py.
"""

from __future__ import annotations

import io
import json
import math
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from roboctl.experiments.scenario import Scenario, ScenarioError
from roboctl.experiments.sweep import Sweep, load_sweep
from roboctl.experiments.sweep_point import run_id
from roboctl.experiments.sweep_record import RunRecord
from roboctl.experiments.sweep_results import SweepResultsFile
from roboctl.experiments.sweep_runner import (
    MANIFEST_FILE,
    RESULTS_FILE,
    SUMMARY_FILE,
    run_sweep,
    sweep_command,
)
from roboctl.experiments.sweep_summary import SweepSummary

# Inline, so that keys written after it are still top-level keys of the sweep file.
BASE = 'scenario = { robot = "planar2", duration = 0.2, plant = { kind = "rigid" } }\n'

FULL = (
    BASE
    + """
seeds = 3
[grid]
"controller.name" = ["pd_gravity", "computed_torque"]
"plant.mass_scale" = [0.7, 1.0, 1.3]
[random]
draws = 4
generator_seed = 7
"plant.payload_kg" = { uniform = [0, 3] }
"sensors.encoder_noise_rad" = { normal = [1e-4, 2e-5] }
"""
)


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def problems_of(tmp_path: Path, text: str) -> tuple[str, ...]:
    with pytest.raises(ScenarioError) as info:
        load_sweep(write(tmp_path, text))
    problems = info.value.problems
    assert problems, "an error must say what is wrong"
    assert all("\n" not in p for p in problems), "each problem is one line"
    assert str(info.value).splitlines() == list(problems)
    return problems


# ----------------------------------------------------------------------------- expansion


def test_full_sweep_is_the_product_grid_draws_seeds_in_that_order(tmp_path):
    points = load_sweep(write(tmp_path, FULL)).points
    assert len(points) == 2 * 3 * 4 * 3
    assert [p.position for p in points] == list(range(len(points)))
    # Seeds vary fastest, then draws, then the grid (last grid axis fastest).
    assert [p.overrides["seed"] for p in points[:6]] == [0, 1, 2, 0, 1, 2]
    assert [p.overrides["plant.mass_scale"] for p in points[:: 4 * 3]] == [0.7, 1.0, 1.3] * 2
    assert {p.controller for p in points[: 3 * 4 * 3]} == {"pd_gravity"}
    # The overrides reached the validated scenario each point runs.
    for p in points:
        assert p.scenario.seed == p.overrides["seed"]
        assert p.scenario.plant.payload_kg == p.overrides["plant.payload_kg"]
        assert p.scenario.controller.name == p.overrides["controller.name"]


def test_every_grid_point_sees_the_same_draws(tmp_path):
    # Common random numbers: controllers are compared on identical perturbations.
    points = load_sweep(write(tmp_path, FULL)).points
    per_grid_point = 4 * 3
    first = [p.overrides["plant.payload_kg"] for p in points[:per_grid_point]]
    for start in range(0, len(points), per_grid_point):
        chunk = points[start : start + per_grid_point]
        assert [p.overrides["plant.payload_kg"] for p in chunk] == first


def test_draws_follow_their_distribution_and_the_generator_seed(tmp_path):
    text = (
        BASE
        + """
    [random]
    draws = 400
    "plant.payload_kg" = { uniform = [1, 3] }
    "plant.mass_scale" = { normal = [1.0, 0.05] }
    "controller.name" = { choice = ["pd_gravity", "computed_torque"] }
    """
    )
    sweep = load_sweep(write(tmp_path, text))
    payload = np.array([p.overrides["plant.payload_kg"] for p in sweep.points])
    scale = np.array([p.overrides["plant.mass_scale"] for p in sweep.points])
    names = [p.controller for p in sweep.points]
    assert payload.min() >= 1
    assert payload.max() <= 3
    # 400 draws: the sample mean's standard error is 0.58/20 ≈ 0.03 (uniform) and
    # 0.05/20 = 0.0025 (normal); 5 standard errors is a bound that fails only on a real bug.
    assert abs(payload.mean() - 2.0) < 5 * (2 / math.sqrt(12)) / 20
    assert abs(scale.mean() - 1.0) < 5 * 0.05 / 20
    assert abs(scale.std() - 0.05) < 0.01  # the std's standard error is 0.05/sqrt(800)
    assert 150 < names.count("pd_gravity") < 250  # binomial(400, 1/2): ±5 sigma = ±50
    # Same generator seed, same draws; another seed, other draws.
    again = load_sweep(write(tmp_path, text, "again.toml"))
    assert [p.overrides for p in again.points] == [p.overrides for p in sweep.points]
    other = load_sweep(
        write(tmp_path, text.replace("draws = 400", "draws = 400\ngenerator_seed = 1"))
    )
    assert other.points[0].overrides != sweep.points[0].overrides


def test_growing_the_draw_count_keeps_the_earlier_draws(tmp_path):
    # So a sweep extended with more draws resumes on top of the runs it already has.
    small = load_sweep(write(tmp_path, FULL)).to_dict()
    small["seeds"] = 1
    large = dict(small, random=dict(small["random"], draws=9))
    few = Sweep.from_dict(small).points
    many = Sweep.from_dict(large).points
    assert [p.run_id for p in few[:4]] == [p.run_id for p in many[:4]]


def test_seeds_alone_replicate_the_base_scenario(tmp_path):
    points = load_sweep(write(tmp_path, BASE + "seeds = 4\n")).points
    assert [p.overrides for p in points] == [{"seed": s} for s in range(4)]


def test_no_axes_is_one_run_of_the_base_scenario(tmp_path):
    (point,) = load_sweep(write(tmp_path, BASE)).points
    assert point.overrides == {}
    assert point.scenario == Scenario.from_dict(
        {"robot": "planar2", "duration": 0.2, "plant": {"kind": "rigid"}}
    )


def test_base_path_is_relative_to_the_sweep_file(tmp_path, monkeypatch):
    folder = tmp_path / "sweeps"
    folder.mkdir()
    Scenario.from_dict({"robot": "planar2", "duration": 0.3}).save(folder / "base.toml")
    path = write(folder, 'base = "base.toml"\nseeds = 2\n')
    monkeypatch.chdir(tmp_path)  # somewhere else: the path must not resolve against the cwd
    sweep = load_sweep(path)
    assert sweep.base.duration == 0.3
    assert len(sweep.points) == 2


def test_round_trip_through_to_dict_keeps_every_point(tmp_path):
    sweep = load_sweep(write(tmp_path, FULL))
    again = Sweep.from_dict(json.loads(json.dumps(sweep.to_dict())))
    assert [p.run_id for p in again.points] == [p.run_id for p in sweep.points]


# ----------------------------------------------------------------------------- run ids


def test_run_id_is_a_stable_hash_of_the_overrides():
    overrides = {"plant.mass_scale": 1.2, "seed": 3, "controller.name": "adaptive"}
    # A golden value: changing the id scheme would orphan every recorded sweep on resume.
    assert run_id(overrides) == "7f27935578a00d24"
    assert run_id(overrides) == run_id(dict(reversed(list(overrides.items()))))
    assert run_id(overrides) != run_id({**overrides, "seed": 4})


def test_run_ids_do_not_depend_on_axis_order_or_number_spelling(tmp_path):
    a = BASE + '[grid]\n"plant.mass_scale" = [1, 2]\n"controller.name" = ["pd_gravity"]\n'
    b = BASE + '[grid]\n"controller.name" = ["pd_gravity"]\n"plant.mass_scale" = [1.0, 2.0]\n'
    ids_a = {p.run_id for p in load_sweep(write(tmp_path, a, "a.toml")).points}
    ids_b = {p.run_id for p in load_sweep(write(tmp_path, b, "b.toml")).points}
    assert ids_a == ids_b
    assert len(ids_a) == 2


# ----------------------------------------------------------------------------- validation


def test_bad_toml_is_one_line_naming_the_file(tmp_path):
    (problem,) = problems_of(tmp_path, "[grid\nseeds = ")
    assert "sweep.toml: not valid TOML" in problem


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ScenarioError, match="does not exist"):
        load_sweep(tmp_path / "nope.toml")


def test_unknown_top_level_key_suggests_the_right_one(tmp_path):
    (problem,) = problems_of(tmp_path, BASE + '[grids]\n"seed" = [1]\n')
    assert "unknown sweep key 'grids'" in problem
    assert "did you mean 'grid'?" in problem


def test_unknown_axis_path_names_the_axis_and_the_closest_field(tmp_path):
    (problem,) = problems_of(tmp_path, BASE + '[grid]\n"plant.mas_scale" = [1.0]\n')
    assert problem.startswith("grid.'plant.mas_scale'[0]")
    assert "did you mean 'mass_scale'?" in problem
    (problem,) = problems_of(tmp_path, BASE + '[grid]\n"plnt.mass_scale" = [1.0]\n')
    assert "unknown key 'plnt'" in problem
    assert "did you mean 'plant'?" in problem
    (problem,) = problems_of(
        tmp_path, BASE + '[random]\ndraws = 2\n"plant.payload" = { uniform = [0, 1] }\n'
    )
    assert problem.startswith("random.'plant.payload'")
    assert "payload_kg" in problem


def test_invalid_axis_value_is_named_once_with_its_index(tmp_path):
    text = BASE + 'seeds = 5\n[grid]\n"plant.mass_scale" = [1.0, -1.0]\n'
    (problem,) = problems_of(tmp_path, text)  # once, not once per seed
    assert problem.startswith("grid.'plant.mass_scale'[1] = -1.0: plant.mass_scale")
    assert "must be positive" in problem
    (problem,) = problems_of(tmp_path, BASE + '[grid]\n"controller.name" = ["pd_gravty"]\n')
    assert "did you mean 'pd_gravity'?" in problem


def test_a_task_space_law_on_a_joint_reference_is_caught_before_running(tmp_path):
    (problem,) = problems_of(tmp_path, BASE + '[grid]\n"controller.name" = ["osc"]\n')
    assert "reference.task" in problem


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("{ unifrom = [0, 1] }", "unknown distribution 'unifrom'; did you mean 'uniform'?"),
        ("{ uniform = [3, 0] }", "uniform needs [low, high]"),
        ("{ uniform = [0] }", "uniform needs [low, high]"),
        ('{ uniform = ["a", 1] }', "uniform needs [low, high]"),
        ("{ normal = [1, -0.1] }", "normal needs [mean, std]"),
        ("{ normal = [1, 0.1], uniform = [0, 1] }", "expected one distribution"),
        ("[0, 1]", "expected one distribution"),
        ("{ choice = [] }", "choice needs a non-empty list"),
    ],
)
def test_wrong_distribution_spec_is_one_line_naming_the_path(tmp_path, spec, expected):
    (problem,) = problems_of(tmp_path, BASE + f'[random]\ndraws = 3\n"plant.payload_kg" = {spec}\n')
    assert problem.startswith("random.'plant.payload_kg'")
    assert expected in problem


def test_draws_that_leave_the_valid_range_name_the_point(tmp_path):
    # mass_scale ~ N(0.1, 1): most draws are negative, so the failing points are listed
    # (capped) with their values, before anything runs.
    text = BASE + '[random]\ndraws = 50\n"plant.mass_scale" = { normal = [0.1, 1.0] }\n'
    problems = problems_of(tmp_path, text)
    assert problems[0].startswith("point ")
    assert "plant.mass_scale: must be positive" in problems[0]
    assert problems[-1].startswith("... and ")
    assert len(problems) == 11


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (BASE + '[random]\n"plant.payload_kg" = { uniform = [0, 1] }\n', "random.draws"),
        (BASE + "[random]\ndraws = 3\n", "no distributions to draw"),
        (BASE + "seeds = 0\n", "seeds: must be a positive integer"),
        (BASE + 'seeds = "3"\n', "seeds: expected a non-negative integer"),
        (BASE + 'seeds = 2\n[grid]\n"seed" = [1, 2]\n', "'seed' field is also an axis"),
        (
            BASE + '[grid]\n"plant.payload_kg" = [1.0]\n'
            '[random]\ndraws = 2\n"plant.payload_kg" = { uniform = [0, 1] }\n',
            "also in [grid]",
        ),
        (BASE + '[grid]\n"plant.payload_kg" = 1.0\n', "expected a list of values"),
        (BASE + '[grid]\n"plant.payload_kg" = []\n', "needs at least one value"),
        (BASE + "grid = 3\n", "expected a table [grid]"),
        (BASE + '[grid]\n"plant.mass_scale" = [1, 1.0]\n', "same scenario as point 0"),
        ('base = "x.toml"\n' + BASE, "exactly one of base"),
        ("seeds = 2\n", "exactly one of base"),
        ('base = "missing.toml"\n', "base: scenario file"),
        (BASE.replace('"rigid"', '"rigd"'), "scenario: plant.kind"),
    ],
)
def test_bad_sweep_files_give_one_line_per_problem(tmp_path, text, expected):
    problems = problems_of(tmp_path, text)
    assert any(expected in p for p in problems), problems


def test_sweep_built_in_python_checks_its_axes():
    with pytest.raises(ScenarioError, match=r"random\.draws"):
        Sweep(base=Scenario(), random={}, draws=3)


# ----------------------------------------------------------------------------- results file


def record(i: int, **metrics: float) -> RunRecord:
    return RunRecord(f"id{i}", {"seed": i}, {"rms_joint_error_rad": 0.1 * i, **metrics}, None, 0.5)


def test_results_round_trip_with_infinite_metrics(tmp_path):
    path = tmp_path / RESULTS_FILE
    with SweepResultsFile(path) as store:
        store.append(record(1, settling_time_s=math.inf))
        store.append(RunRecord("id2", {"seed": 2}, {}, "SimulationDiverged: boom", 0.1))
    back = SweepResultsFile(path).recover()
    assert back["id1"] == record(1, settling_time_s=math.inf)
    assert back["id2"].failed
    assert back["id2"].error == "SimulationDiverged: boom"
    assert path.read_text().count("\n") == 2


def test_a_torn_last_line_is_dropped_and_the_file_repaired(tmp_path):
    path = tmp_path / RESULTS_FILE
    with SweepResultsFile(path) as store:
        store.append(record(1))
        store.append(record(2))
    whole = record(3).to_json().encode()
    with path.open("ab") as f:
        f.write(whole[: len(whole) // 2])  # what kill -9 in the middle of a write leaves
    store = SweepResultsFile(path)
    assert set(store.recover()) == {"id1", "id2"}  # run 3 will be redone
    with store:
        store.append(record(3))
    # The new record starts on a clean line: the file reads back whole.
    assert set(SweepResultsFile(path).recover()) == {"id1", "id2", "id3"}
    assert len(path.read_text().splitlines()) == 3


def test_an_unreadable_complete_last_line_is_dropped(tmp_path):
    path = tmp_path / RESULTS_FILE
    with SweepResultsFile(path) as store:
        store.append(record(1))
    with path.open("ab") as f:
        f.write(b"\x00" * 40 + b"\n")  # delayed allocation after a crash: zeros, then newline
    assert set(SweepResultsFile(path).recover()) == {"id1"}
    assert path.read_text() == record(1).to_json() + "\n"


def test_a_complete_last_record_without_its_newline_is_kept(tmp_path):
    path = tmp_path / RESULTS_FILE
    path.write_text(record(1).to_json() + "\n" + record(2).to_json())
    assert set(SweepResultsFile(path).recover()) == {"id1", "id2"}
    assert path.read_text().endswith("}\n")


def test_damage_before_the_last_line_is_an_error_naming_the_line(tmp_path):
    path = tmp_path / RESULTS_FILE
    path.write_text(record(1).to_json() + "\nnot json\n" + record(2).to_json() + "\n")
    with pytest.raises(ScenarioError, match=r"results.jsonl:2: not a run record"):
        SweepResultsFile(path).recover()


def test_wall_clock_metrics_are_left_out_of_determinism_checks():
    r = record(1, compute_us_p50=3.0, compute_us_p99=9.0, realtime_factor=20.0, steps=200)
    assert r.deterministic_metrics() == {"rms_joint_error_rad": 0.1, "steps": 200}


# ----------------------------------------------------------------------------- summary


def test_summary_quantiles_are_order_statistics_per_controller():
    runs = [record(i, max_abs_torque_nm=float(i)) for i in range(1, 101)]
    runs[0] = runs[0]._replace(metrics={**runs[0].metrics, "settling_time_s": math.inf})
    failed = RunRecord("x", {}, {}, "SimulationDiverged: boom")
    curve = record(0, trial_rms_joint_error_rad=[1.0, 0.5])._replace(run_id="c")
    summary = SweepSummary.from_groups({"pd_gravity": runs, "computed_torque": [failed, curve]})
    by_key = {(r.controller, r.metric): r for r in summary.rows}
    torque = by_key["pd_gravity", "max_abs_torque_nm"]
    # Values 1..100: the p-quantile is the smallest value with >= p of the runs at or below.
    assert (torque.minimum, torque.p5, torque.p50, torque.p95, torque.maximum) == (
        1,
        5,
        50,
        95,
        100,
    )
    assert torque.runs == 100
    assert by_key["pd_gravity", "settling_time_s"].p50 == math.inf  # inf stays inf, not NaN
    assert ("computed_torque", "trial_rms_joint_error_rad") not in by_key  # a curve
    assert summary.runs == {"pd_gravity": 100, "computed_torque": 2}
    assert summary.failed == {"pd_gravity": 0, "computed_torque": 1}
    data = summary.to_dict()
    assert data["pd_gravity"]["metrics"]["max_abs_torque_nm"]["p95"] == 95
    assert data["computed_torque"]["failed"] == 1
    out = io.StringIO()
    Console(file=out, width=80).print(summary.table())
    assert "pd_gravity" in out.getvalue()
    assert "1 failed" in out.getvalue()


# ----------------------------------------------------------------------------- runner


def finished_sweep(tmp_path: Path) -> tuple[Sweep, Path]:
    """A sweep whose every run is already on disk (fake metrics): nothing needs to run."""
    sweep = load_sweep(
        write(
            tmp_path,
            BASE + 'seeds = 3\n[grid]\n"controller.name" = ["pd_gravity", "computed_torque"]\n',
        )
    )
    out = tmp_path / "out"
    out.mkdir()
    # As a real sweep leaves it: its definition first, then one record per finished run.
    (out / MANIFEST_FILE).write_text(json.dumps(sweep.to_dict()))
    with SweepResultsFile(out / RESULTS_FILE) as store:
        for p in sweep.points:
            store.append(RunRecord(p.run_id, p.overrides, {"rms_joint_error_rad": p.position}))
    return sweep, out


def test_resume_of_a_finished_sweep_runs_nothing_and_summarises(tmp_path):
    sweep, out = finished_sweep(tmp_path)
    console_text = io.StringIO()
    result = run_sweep(
        sweep, out_dir=out, resume=True, console=Console(file=console_text, width=80)
    )
    assert (result.ran, result.reused) == (0, 6)
    assert [r.metrics["rms_joint_error_rad"] for r in result.records] == list(range(6))
    assert result.summary.runs == {"pd_gravity": 3, "computed_torque": 3}
    assert "computed_torque" in console_text.getvalue()  # the table was printed
    assert json.loads((out / SUMMARY_FILE).read_text()) == result.summary.to_dict()
    assert json.loads((out / MANIFEST_FILE).read_text())["scenario"] == sweep.base.to_dict()


def test_a_folder_with_results_is_never_overwritten_without_resume(tmp_path):
    sweep, out = finished_sweep(tmp_path)
    with pytest.raises(ScenarioError, match="already holds sweep results; resume it"):
        run_sweep(sweep, out_dir=out, progress=False)


def test_resume_refuses_results_of_another_base_scenario(tmp_path):
    sweep, out = finished_sweep(tmp_path)
    run_sweep(sweep, out_dir=out, resume=True, progress=False)  # records the manifest
    other = Sweep(base=sweep.base.with_overrides({"duration": 0.3}), seeds=3)
    with pytest.raises(ScenarioError, match="different base scenario"):
        run_sweep(other, out_dir=out, resume=True, progress=False)


def test_command_rejects_unknown_backend_and_misplaced_address(tmp_path):
    path = write(tmp_path, BASE)
    known = r"unknown backend 'slurm' \(known: local, ray, batch\)"
    with pytest.raises(ScenarioError, match=known):
        sweep_command(path, backend="slurm", out_dir=tmp_path / "a")
    with pytest.raises(ValueError, match="needs the ray backend"):
        sweep_command(path, backend="local", address="auto", out_dir=tmp_path / "b")
    with pytest.raises(ValueError, match="workers must be a positive integer"):
        sweep_command(path, workers=0, out_dir=tmp_path / "c")


def test_ray_backend_without_ray_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # what a missing package looks like
    with pytest.raises(ScenarioError, match=r"pip install 'roboctl\[distributed\]'"):
        sweep_command(write(tmp_path, BASE), backend="ray", out_dir=tmp_path / "out")
