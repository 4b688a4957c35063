"""``roboctl rt``: a law in wall-clock real time, locally or over the robot link."""

from __future__ import annotations

import argparse
import json

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from roboctl.runtime.pacing import PacingStrategy


def realtime(args: argparse.Namespace, console: Console) -> None:
    """``roboctl rt``: a law in wall-clock real time; its timing statistics."""
    from roboctl.experiments.realtime import REMOTE_RATE_HZ, real_time_run, remote_run

    if args.remote:
        if args.rate != REMOTE_RATE_HZ:
            raise ValueError("the UDP robot server runs at 1 kHz; drop --rate or pass --rate 1000")
        if args.no_safety:
            raise ValueError(
                "rt --remote always runs behind the link's safety layer; drop --no-safety"
            )
        stats = remote_run(
            args.robot, args.controller, duration_s=args.duration, loss=args.loss,
            server_port=args.server_port, key_file=args.key_file,
        )  # fmt: skip
    elif args.server_port is not None or args.key_file is not None:
        raise ValueError("--server-port and --key-file name a robot server: add --remote")
    else:
        stats = real_time_run(
            args.robot,
            args.controller,
            rate_hz=args.rate,
            duration_s=args.duration,
            pacing=PacingStrategy[args.pacing.upper()],
            fifo_priority=args.fifo_priority,
            safety=not args.no_safety,
        )
    if args.json:
        print(json.dumps(stats))
        return
    table = Table(title=f"{args.controller} on {args.robot}, {args.rate:g} Hz real time")
    table.add_column("statistic")
    table.add_column("value", justify="right")
    for key, value in stats.items():
        if isinstance(value, bool):
            table.add_row(escape(key), "yes" if value else "no")
        elif isinstance(value, int | float):
            table.add_row(escape(key), f"{value:.4g}")
        elif isinstance(value, dict) and key.startswith("packets_rejected"):
            for reason, count in value.items():  # the link's drops, by reason
                table.add_row(escape(f"{key}: {reason}"), f"{count:.4g}")
    console.print(table)
