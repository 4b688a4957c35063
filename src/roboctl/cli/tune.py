"""``roboctl tune``: gains that meet a specification, searched with Optuna."""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.markup import escape

from roboctl.experiments.output_folder import prepare_output_folder
from roboctl.experiments.tune import TuneInfeasible
from roboctl.experiments.tune_command import tune_command
from roboctl.experiments.tune_report import summary_lines, write_outputs


def tune(args: argparse.Namespace, console: Console) -> int:
    """``roboctl tune``: run (or resume) a study; print the best gains and the held-out
    comparison; exit 1 when no trial met every constraint (its report is still written)."""
    prepare_output_folder(args.out)
    try:
        outcome = tune_command(
            args.scenario, out_dir=args.out, controller=args.controller,
            objective=args.objective, constraints=args.constraint, ranges=args.range,
            perturb=args.perturb, draws=args.draws, statistic=args.statistic,
            sampler=args.sampler, trials=args.trials, seed=args.seed,
            pruning=False if args.no_pruning else None, held_out_draws=args.held_out_draws,
            workers=args.workers, backend=args.backend, address=args.address,
            resume=args.resume, report=not args.no_report,
        )  # fmt: skip
    except TuneInfeasible as e:
        write_outputs(e.result, None, report=not args.no_report)
        console.print(f"[bold red]infeasible:[/bold red] {escape(str(e))}")
        return 1
    for line in summary_lines(outcome.result, outcome.comparison):
        console.print(escape(line))
    for role, path in outcome.files.items():
        if role in ("scenario", "fragment", "report"):
            console.print(f"{role}: {escape(str(path))}")
    return 0
