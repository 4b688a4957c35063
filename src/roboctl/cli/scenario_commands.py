"""``roboctl run``, ``compare`` and ``advise``: one scenario, one law or several."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.markup import escape

from roboctl.cli._shared import (
    check_outputs,
    drawn,
    print_metrics,
    print_safety,
    ranking_table,
    safety_summary,
    scenario_from_args,
    write_run_report,
)
from roboctl.experiments.advise import advise
from roboctl.experiments.compare import Comparison, compare, variant
from roboctl.experiments.output_folder import prepare_output_folder
from roboctl.experiments.outputs import write_outputs
from roboctl.experiments.progress import progress_for
from roboctl.experiments.scenario import Scenario, ScenarioResult, TaskKind, run_setup
from roboctl.experiments.setup import Setup, build_setup


def _view(setup: Setup, scenario: Scenario, log_path: str | None) -> ScenarioResult:
    """Run ``setup`` in real time in MuJoCo's viewer (one-line error without a display)."""
    from roboctl.experiments.metrics import summarize
    from roboctl.rendering import view_run

    log = view_run(setup, scenario.robot.description()).log
    if log is None:  # the viewer always records; a missing log is a bug, not the user's
        raise RuntimeError("the viewer's run recorded no log")
    if log_path is not None:
        log.save(log_path)
    metrics = summarize(log, setup.model).to_dict()
    return ScenarioResult(log, metrics, (), setup.gain_values())


def compare_command(args: argparse.Namespace, console: Console) -> None:
    """``roboctl compare``: several laws on one scenario, ranked."""
    names = [name.strip() for name in args.controllers.split(",") if name.strip()]
    scenario = scenario_from_args(args)
    check_outputs(args, scenario)
    comparison = compare(
        scenario, names, progress=progress_for(sys.stdout), trust_policy_code=args.trust_policy_code
    )
    if args.out:
        runs = {entry.label: entry.log for entry in comparison.ranking}
        videos = _compare_outputs(args.out, scenario, comparison, args.trust_policy_code)
        page = write_run_report(args.out, scenario, runs, "roboctl compare", videos=videos)
        if not args.json:
            console.print(f"report: {escape(page)}")
    if args.json:
        print(json.dumps(comparison.to_dict()))
        return
    console.print(ranking_table(comparison, f"ranked by {comparison.metric} (lower is better)"))


def _compare_outputs(
    out: str, scenario: Scenario, comparison: Comparison, trust_policy_code: bool
) -> dict[str, Path]:
    """Each law's video and log formats (``[output]``) in ``out``; the videos by run label."""
    if not (scenario.output.video or scenario.output.formats) or not comparison.ranking:
        return {}
    # Every law runs the same robot and task: one setup gives the model and the surfaces.
    first = variant(scenario, comparison.ranking[0].controller)
    shown = drawn(build_setup(first, trust_policy_code=trust_policy_code))
    videos = {}
    for entry in comparison.ranking:
        outputs = write_outputs(out, entry.label, entry.log, scenario, **shown)
        if outputs.video is not None:
            videos[entry.label] = outputs.video
    return videos


def advise_command(args: argparse.Namespace, console: Console) -> None:
    """``roboctl advise``: the rules that apply, every applicable law measured, a pick."""
    scenario = scenario_from_args(args)
    check_outputs(args, scenario)
    budget = None
    if args.tune:
        if not args.tune_out:
            raise ValueError("advise --tune: say where the per-law studies go: --tune-out DIR")
        from roboctl.experiments.advise import TuneBudget

        budget = TuneBudget(
            prepare_output_folder(args.tune_out, option="--tune-out"),
            trials=args.tune_trials,
            seed=scenario.seed,
            constraints=tuple(args.tune_constraint),
        )
    elif args.tune_out or args.tune_constraint:
        raise ValueError("--tune-out and --tune-constraint tune the laws: add --tune")
    advice = advise(scenario, progress=progress_for(sys.stdout), tune=budget)
    if args.json:
        print(json.dumps(advice.to_dict()))
        return
    for tuned in advice.tuning:
        console.print(f"  {escape(tuned.controller)}: {escape(tuned.reason)}")
    for rule in advice.rules:
        console.print(f"• {escape(rule.fact)} → theory suggests: {', '.join(rule.candidates)}")
    console.print(ranking_table(advice.comparison, "every law that applies, measured here"))
    for skipped in advice.skipped:
        console.print(f"  not measured: {escape(skipped.controller)} — {escape(skipped.reason)}")
    best, ranking = advice.comparison.best, advice.comparison.ranking
    evidence = ""
    if len(ranking) > 1 and best.score > 0:
        runner_up = ranking[1]
        evidence = (
            f": {advice.comparison.metric} {best.score:.3g} vs {runner_up.score:.3g} for "
            f"{runner_up.label} ({runner_up.score / best.score:.1f}× lower)"
        )
    console.print(f"recommendation: [bold]{escape(best.label)}[/bold]{escape(evidence)}")


def run_command(args: argparse.Namespace, console: Console) -> None:
    """``roboctl run``: one law on one scenario; metrics, and outputs where asked."""
    scenario = scenario_from_args(args)
    s = scenario
    check_outputs(args, s)  # where the outputs go is checked before the run, not after it

    setup = build_setup(s, trust_policy_code=args.trust_policy_code)
    result = _view(setup, s, args.log) if args.viewer else run_setup(setup, log_path=args.log)
    what = (
        s.reference.task.value
        if isinstance(s.reference.task, TaskKind)
        else (s.reference.trajectory.value)
    )
    title = f"{s.law} on {s.robot.name} ({s.plant.kind.value} plant, {what})"
    if isinstance(s.reference.task, TaskKind):
        # The task frame of a robot file is the file's tool or its last link: say which.
        how = "" if s.robot.tool_frame else ", the default"
        title += f"; tool frame {s.robot.description().tool_frame}{how}"
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        # The exact setup, gains as used, to rerun with `roboctl run`.
        result.used_scenario(scenario).save(out / "scenario.toml")
        outputs = write_outputs(out, s.law, result.log, s, **drawn(setup), video_path=args.video)
        videos = {} if outputs.video is None else {s.law: outputs.video}
        page = write_run_report(args.out, scenario, {s.law: result.log}, title, videos=videos)
        if not args.json:
            console.print(f"report: {escape(page)}")
    elif args.video:
        outputs = write_outputs(".", s.law, result.log, s, **drawn(setup), video_path=args.video)
        if not args.json:
            console.print(f"video: {escape(str(outputs.video))}")
    shown: dict[str, Any] = dict(result.metrics)
    if result.trial_logs:
        # A learning law's progress, trial by trial (the metrics are the last trial's).
        shown["trial_rms_joint_error_rad"] = [
            math.sqrt(float((log.joint_error**2).mean())) for log in result.trial_logs
        ]
    if args.json:
        shown["safety"] = safety_summary(result.log.metadata)
    print_metrics(shown, title, args.json, console)
    if not args.json:
        print_safety(result.log.metadata, console)
