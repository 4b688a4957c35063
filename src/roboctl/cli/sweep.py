"""``roboctl sweep``: a parameter sweep, resumable."""

from __future__ import annotations

import argparse

from rich.console import Console

from roboctl.experiments.sweep_runner import sweep_command


def sweep(args: argparse.Namespace, console: Console) -> None:
    """``roboctl sweep``: a parameter sweep into ``--out``, resumable."""
    sweep_command(
        args.sweep_file, backend=args.backend, workers=args.workers,
        address=args.address, out_dir=args.out, resume=args.resume, console=console,
    )  # fmt: skip
