"""``roboctl demo``: every law on the default Panda setups, with a report."""

from __future__ import annotations

import argparse
import json
import sys

from rich.console import Console
from rich.markup import escape

from roboctl.cli._shared import ranking_table
from roboctl.experiments.demo import run_demo
from roboctl.experiments.output_folder import prepare_output_folder
from roboctl.experiments.progress import progress_for


def demo(args: argparse.Namespace, console: Console) -> None:
    """``roboctl demo``: every law on the default setups, ranked, with reports."""
    prepare_output_folder(args.out)
    result = run_demo(args.out, progress=progress_for(sys.stdout), video=not args.no_video)
    if args.json:
        summary = {group: c.to_dict() for group, c in result.comparisons.items()}
        reports = {group: str(path) for group, path in result.group_reports.items()}
        print(json.dumps({**summary, "report": str(result.report), "reports": reports}))
        return
    for group, comparison in result.comparisons.items():
        title = f"{group}: ranked by {comparison.metric} (lower is better)"
        console.print(ranking_table(comparison, title))
        console.print(f"report: {escape(str(result.group_reports[group]))}")
    console.print(f"all runs: {escape(str(result.report))}")
