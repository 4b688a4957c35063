"""Gain tuning (``roboctl tune``): a known optimum, robust tuning, resume, bad specifications.

Every study here runs with one worker, in this process (the path that prunes between draws).
Seeds and budgets are stated in each test; studies are deterministic given them.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import roboctl.experiments.setup as setup_builder
from roboctl.experiments.advise import TuneBudget, advise
from roboctl.experiments.scenario import Scenario, ScenarioError, load_scenario
from roboctl.experiments.tune import TuneInfeasible, TuneSpec, compare_held_out, tune
from roboctl.experiments.tune_command import (
    build_spec,
    load_tune_scenario,
    parse_perturbation,
    tune_command,
)
from roboctl.experiments.tune_objective import Statistic, metric_value, parse_objective
from roboctl.experiments.tune_report import write_outputs
from roboctl.experiments.tune_space import parse_range

#: Damping gain held fixed in the known-optimum study [1/s].
KD = 60.0
#: Natural frequency the torque-rate bound is placed at [rad/s] (ζ = KD / (2 ω) = 1 there).
OMEGA_BOUND = 30.0

PERTURBATIONS = dict(
    [
        parse_perturbation("plant.payload_kg=uniform:0:1"),
        parse_perturbation("plant.mass_scale=normal:1:0.1"),
    ]
)


def _unit_step_error(kp: float, kd: float, t: np.ndarray) -> np.ndarray:
    """ε(t) of ε'' + kd ε' + kp ε = 0, ε(0) = 1, ε'(0) = 0 (distinct roots r1, r2)."""
    r1, r2 = np.roots([1.0, kd, kp]).astype(complex)
    return np.real((r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r2 - r1))


def _trapezoid(values: np.ndarray, dt: float) -> float:
    # By hand: np.trapezoid needs NumPy 2, np.trapz is gone from it.
    return float(dt * (values.sum() - 0.5 * (values[0] + values[-1])))


def test_computed_torque_reaches_the_constrained_optimal_natural_frequency(
    tmp_path: Path,
) -> None:
    """On the exact-model plant computed torque makes every joint's error obey
    ``e'' + kd e' + kp e = 0``, so a step ``e(0) = e0, e'(0) = 0`` gives ``e(t) = e0 ε(t)`` and
    ``ITAE = ‖e0‖ ∫ t |ε| dt``, decreasing in ``kp`` (at fixed ``kd``) up to its unconstrained
    minimum near ζ ≈ 0.7. The torque is ``τ = M(q) (kp e + kd e') + h(q, v)``; at t = 0+,
    ``v = 0`` so ``Ṁ`` and ``ḣ`` vanish and ``τ̇ = M(q0) (kp e' + kd e'') = −kd kp M(q0) e0``:
    the largest torque rate of the run, ``kd kp max|M(q0) e0|`` (later the error and its
    rates have decayed). A torque-rate bound ``R`` thus caps ``kp ≤ R / (kd max|M e0|)``, and
    when that cap lies below the unconstrained minimum (checked here from the closed-form ε)
    the optimum sits on it: ``ω* = sqrt(R / (kd max|M e0|))``. The bound is placed at
    ω* = 30 rad/s (ζ = 1). The zero-order hold adds a relative ``ω dt / (4 ζ)`` ≈ 0.8 % to
    the measured rate, well inside the 10 % asked of the tuner.

    Budget: 25 TPE trials over ``kp`` in [200, 4000] 1/s² (log), seed 0.
    """
    scenario = Scenario.from_dict(
        {
            "robot": "planar2",
            "duration": 0.35,  # 10 / ω*: the step's error is down to e^-10 by then
            "plant": {"kind": "rigid", "friction": False},
            # From home, the default target held from t = 0.
            "reference": {"trajectory": "step"},
            "controller": {"name": "computed_torque", "gains": {"kd": KD}},
        }
    )
    model = setup_builder.build_setup(scenario).model
    e0 = setup_builder.joint_target(model) - model.home
    peak = float(np.abs(model.mass_matrix(model.home) @ e0).max())
    rate_bound = KD * OMEGA_BOUND**2 * peak
    omega_star = math.sqrt(rate_bound / (KD * peak))
    # The constraint binds: the unconstrained ITAE minimum over kp lies above the cap.
    t = np.linspace(0.0, 2.0, 20001)
    grid = np.geomspace(200.0, 4000.0, 301)
    dt = t[1] - t[0]
    itae = [_trapezoid(t * np.abs(_unit_step_error(kp, KD, t)), dt) for kp in grid]
    assert grid[int(np.argmin(itae))] > 1.2 * omega_star**2

    spec = build_spec(
        scenario,
        objective="itae_joint_error_rad_s2",
        constraints=[f"max_torque_rate_nm_s<={rate_bound:.9g}"],
        ranges={"kp": (200.0, 4000.0)},
        seed=0,
    )
    result = tune(spec, out_dir=tmp_path, trials=25)
    assert result.best is not None
    omega = math.sqrt(result.best.params["kp"])
    assert abs(omega / omega_star - 1.0) < 0.10, (omega, omega_star)
    # The measured rate on the boundary matches kd kp max|M e0| (the derivation holds).
    (rate,) = result.best.worst
    assert rate == pytest.approx(KD * result.best.params["kp"] * peak, rel=0.02)


LAWS = {
    "pid": ({"controller": {"name": "pid"}}, "rms_joint_error_rad"),
    "sliding_mode": ({"controller": {"name": "sliding_mode"}}, "rms_joint_error_rad"),
    "cartesian_impedance": (
        {"reference": {"task": "line"}, "controller": {"name": "cartesian_impedance"}},
        "rms_tool_position_error_mm",
    ),
}


@pytest.mark.parametrize("law", list(LAWS))
def test_tuned_gains_beat_the_defaults_on_held_out_draws(law: str, tmp_path: Path) -> None:
    """Payload U(0, 1) kg and mass scale N(1, 0.1): 10 TPE trials of 3 draws, seed 0, every
    gain field a factor in [0.1, 10] on its default; 4 held-out draws (another generator).
    The defaults are the study's first trial, so the best is never worse on the tuning draws;
    on unseen draws it must still win, and meet the torque bound on every tuning draw."""
    overrides, objective = LAWS[law]
    scenario = Scenario.from_dict({"robot": "planar2", "duration": 0.4, **overrides})
    spec = build_spec(
        scenario,
        objective=objective,
        constraints=["max_abs_torque_nm<=150"],
        perturbations=PERTURBATIONS,
        draws=3,
        seed=0,
    )
    result = tune(spec, out_dir=tmp_path, trials=10)
    best = result.best
    assert best is not None
    assert best.feasible
    assert best.runs == spec.draws
    comparison = compare_held_out(spec, best.gains, draws=4, out_dir=tmp_path)
    assert comparison.tuned_values[0] < comparison.default_values[0]
    assert all(draw not in spec.draw_overrides() for draw in comparison.draws)
    # Every tuning draw of the best gains, read back from the study's run records.
    records = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines()]
    gains = {f"controller.gains.{k}": v for k, v in best.gains.items()}
    wanted = [{**draw, **gains} for draw in spec.draw_overrides()]
    tuning = [r for r in records if r["overrides"] in wanted]
    assert len(tuning) == spec.draws
    assert all(metric_value(r["metrics"], "max_abs_torque_nm") <= 150 for r in tuning)


def _resume_spec() -> TuneSpec:
    scenario = Scenario.from_dict(
        {"robot": "planar2", "duration": 0.3, "controller": {"name": "pid"}}
    )
    return build_spec(
        scenario,
        objective="rms_joint_error_rad",
        constraints=["max_abs_torque_nm<=150"],
        perturbations=PERTURBATIONS,
        draws=2,
        seed=3,
    )


def test_a_killed_study_resumes_to_the_same_best_trial(tmp_path: Path) -> None:
    """Seed 3, 10 trials of 2 draws. The kill is simulated twice over: the study stops after
    4 finished trials, then a sixth is left running (as a kill mid-trial leaves it) with one
    of its draws recorded; the resumed study must ask the same gains trial by trial."""
    import optuna
    from optuna.storages.journal import JournalFileBackend

    spec = _resume_spec()
    whole = tune(spec, out_dir=tmp_path / "whole", trials=10)

    killed = tmp_path / "killed"
    tune(spec, out_dir=killed, trials=4)
    storage = optuna.storages.JournalStorage(JournalFileBackend(str(killed / "study.journal")))
    study = optuna.load_study(study_name="roboctl-tune", storage=storage)
    study.ask()  # a trial cut off mid-run: RUNNING in the journal, never told
    resumed = tune(spec, out_dir=killed, trials=10, resume=True)

    def asked(result: Any) -> list[tuple[int, dict[str, float], str]]:
        return [(t.position, t.params, t.state) for t in result.trials if t.state != "failed"]

    assert asked(resumed) == asked(whole)
    assert resumed.best is not None
    assert whole.best is not None
    assert resumed.best.position == whole.best.position
    assert resumed.best.params == whole.best.params
    assert resumed.best.values == whole.best.values
    assert [t.state for t in resumed.trials].count("failed") == 1
    assert resumed.reused > 0  # the first four trials' runs were read back, not rerun
    with pytest.raises(ScenarioError, match="already holds a study"):
        tune(spec, out_dir=killed, trials=10)
    other = dataclasses.replace(spec, seed=4)
    with pytest.raises(ScenarioError, match="different seed"):
        tune(other, out_dir=killed, trials=10, resume=True)


def _one_line(error: pytest.ExceptionInfo[BaseException]) -> str:
    message = str(error.value)
    assert "\n" not in message, message
    return message


@pytest.fixture(scope="module")
def pid_scenario() -> Scenario:
    return Scenario.from_dict({"robot": "planar2", "duration": 0.3, "controller": {"name": "pid"}})


@pytest.mark.parametrize(
    ("settings", "expected"),
    [
        ({"objective": "rms_joint_eror_rad"}, "did you mean"),
        ({"objective": "compute_time_us_p50"}, "wall clock"),
        ({"objective": "rms_joint_error_rad", "ranges": {"kq": (1.0, 10.0)}}, "unknown gain"),
        ({"objective": "rms_joint_error_rad", "ranges": {"kp": (100.0, 100.0)}}, "is empty"),
        ({"objective": "rms_joint_error_rad", "ranges": {"kp": (-1.0, 100.0)}}, "non-negative"),
        (
            {"objective": "rms_joint_error_rad", "constraints": ["overshoot_percent<=-1"]},
            "can never be met",
        ),
        (
            {"objective": "rms_joint_error_rad", "constraints": ["max_abs_torque_nm<=0.8*limit"]},
            "no finite torque_max limit",
        ),
        (
            {"objective": "rms_joint_error_rad", "constraints": ["settling_time_s<=limit"]},
            "has no robot limit",
        ),
        ({"objective": "rms_joint_error_rad", "constraints": ["torque < 3"]}, "METRIC<=BOUND"),
        ({"objective": "rms_joint_error_rad", "statistic": "median"}, "unknown statistic"),
        ({"objective": "rms_joint_error_rad", "sampler": "grid"}, "unknown sampler"),
    ],
)
def test_bad_specifications_are_one_line_errors_before_any_run(
    pid_scenario: Scenario, settings: dict[str, Any], expected: str
) -> None:
    with pytest.raises(ScenarioError) as error:
        build_spec(pid_scenario, **settings)
    assert expected in _one_line(error)


def test_flag_forms_are_checked() -> None:
    assert parse_range("kp=10:1000") == ("kp", (10.0, 1000.0))
    for bad in ("kp=10", "kp:10:100", "kp=a:b"):
        with pytest.raises(ScenarioError) as error:
            parse_range(bad)
        _one_line(error)
    with pytest.raises(ScenarioError) as error:
        parse_perturbation("plant.payload_kg=uniform:3:1")
    assert "low <= high" in _one_line(error)
    assert parse_perturbation("plant.actuation_delay_ticks=choice:0:1")[1].parameters == (0, 1)


def test_a_metric_the_run_does_not_report_is_refused_before_the_search(
    pid_scenario: Scenario, tmp_path: Path
) -> None:
    spec = build_spec(pid_scenario, objective="rms_tool_position_error_mm")
    with pytest.raises(ScenarioError) as error:
        tune(spec, out_dir=tmp_path, trials=3)
    assert "does not apply to a joint run" in _one_line(error)


def test_an_infeasible_study_names_the_constraint_never_met(
    pid_scenario: Scenario, tmp_path: Path
) -> None:
    """Planar PID on gravity needs torque: no gain holds every joint under 0.01 N·m while
    moving it (the constraint is possible in principle, so only the study can tell)."""
    spec = build_spec(
        pid_scenario,
        objective="rms_joint_error_rad",
        constraints=["max_abs_torque_nm<=0.01", "overshoot_percent<=1000"],
    )
    with pytest.raises(TuneInfeasible) as error:
        tune(spec, out_dir=tmp_path, trials=4)
    message = _one_line(error)
    assert "'max_abs_torque_nm<=0.01' was never met" in message
    assert "overshoot_percent" not in message
    assert all(not t.feasible for t in error.value.result.trials)


def test_two_objectives_give_a_pareto_front_and_a_report(tmp_path: Path) -> None:
    """Tracking against effort on the nominal plant, 8 TPE trials, seed 1: no front point is
    beaten on both objectives by a feasible trial, and the outputs are written."""
    scenario = Scenario.from_dict(
        {"robot": "planar2", "duration": 0.3, "controller": {"name": "pd_gravity"}}
    )
    spec = build_spec(scenario, objective="rms_joint_error_rad,rms_torque_nm", seed=1)
    result = tune(spec, out_dir=tmp_path, trials=8)
    assert result.pareto
    assert result.best in result.pareto
    feasible = [t for t in result.trials if t.feasible]
    for point in result.pareto:
        assert not any(
            all(a <= b for a, b in zip(o.values, point.values, strict=True))
            and any(a < b for a, b in zip(o.values, point.values, strict=True))
            for o in feasible
        )
    files = write_outputs(result, None)
    assert {"scenario", "fragment", "report", "history", "pareto"} <= set(files)
    tuned = load_scenario(files["scenario"])
    assert result.best is not None
    assert tuned.controller.gains == result.best.gains  # TOML floats round-trip exactly


def test_tune_command_reads_the_tune_table_and_writes_a_runnable_scenario(
    tmp_path: Path,
) -> None:
    path = tmp_path / "tune_me.toml"
    path.write_text(
        'robot = "planar2"\nduration = 0.3\n[controller]\nname = "pid"\n'
        '[tune]\nobjective = "rms_joint_error_rad"\ntrials = 4\n'
        'constraints = ["max_abs_torque_nm<=150"]\nstatistic = "worst"\n'
        '[tune.perturb]\n"plant.payload_kg" = { uniform = [0, 1] }\n'
    )
    scenario, table = load_tune_scenario(path)
    assert scenario.law == "pid"
    assert table["trials"] == 4
    outcome = tune_command(path, out_dir=tmp_path / "study", draws=2, report=False)
    assert outcome.result.spec.objective.statistic is Statistic.WORST
    assert len(outcome.result.trials) == 4
    tuned = load_scenario(outcome.files["scenario"])
    assert outcome.result.best is not None
    assert tuned.controller.gains == outcome.result.best.gains  # TOML floats round-trip exactly
    path.write_text(path.read_text().replace("trials = 4", "trails = 4"))
    with pytest.raises(ScenarioError) as error:
        load_tune_scenario(path)
    assert "did you mean 'trials'" in _one_line(error)


def test_statistics_over_draws() -> None:
    values = [1.0, 5.0, 2.0, math.inf]
    assert Statistic.WORST.of(values) == math.inf
    assert Statistic.P90.of([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]) == 9.0
    assert Statistic.MEAN.of([1.0, 2.0]) == 1.5
    objective = parse_objective("settling_time_s", ["overshoot_percent<=5"])
    # An unsettled run reports no settling time: it counts as infinite, and breaks nothing else.
    assert objective.values([{"overshoot_percent": 1.0}]) == (math.inf,)
    assert objective.violations([{"overshoot_percent": 10.0}]) == (1.0,)


def test_advise_tune_ranks_laws_by_their_tuned_gains(tmp_path: Path) -> None:
    """Every free-space law on the planar arm, tuned with the same budget (3 trials, seed 0,
    nominal plant) for the ranking metric: the law's defaults are each study's first trial and
    runs are deterministic, so no law scores worse tuned than with its defaults."""
    scenario = Scenario.from_dict(
        {"robot": "planar2", "duration": 0.25, "reference": {"task": "line"}}
    )
    plain = advise(scenario)
    tuned = advise(scenario, tune=TuneBudget(out_dir=tmp_path, trials=3))
    default_scores = {e.controller: e.score for e in plain.comparison.ranking}
    tuned_scores = {e.controller: e.score for e in tuned.comparison.ranking}
    assert set(tuned_scores) == set(default_scores)
    assert {note.controller for note in tuned.tuning} == set(tuned_scores)
    for law, score in tuned_scores.items():
        assert score <= default_scores[law], law
    assert any(tuned_scores[law] < default_scores[law] for law in tuned_scores)
    assert tuned.to_dict()["tuning"]
