"""``roboctl replay`` and ``roboctl log convert``: saved runs seen again or written out."""

from __future__ import annotations

import argparse
from pathlib import Path

import tomllib
from rich.console import Console
from rich.markup import escape

from roboctl.experiments.scenario import Scenario
from roboctl.runtime.run_log import RunLog


def replay(args: argparse.Namespace, console: Console) -> None:
    """``roboctl replay``: a saved run in the viewer, or rendered to a video."""
    from roboctl.experiments.setup import build_setup
    from roboctl.rendering import render_video, replay, setup_environment

    path = Path(args.run)
    if not path.is_file():
        raise ValueError(f"run log {str(path)!r} does not exist; give a .npz saved by roboctl run")
    log = RunLog.load(path)
    text = log.metadata.get("scenario")
    if not isinstance(text, str):
        raise ValueError(
            f"{str(path)!r} does not record its scenario (a log from an older roboctl); rerun it"
        )
    scenario = Scenario.from_dict(tomllib.loads(text))
    description = scenario.robot.description()
    environment = setup_environment(build_setup(scenario))
    if args.video:
        written = render_video(
            log, description, args.video, fps=args.fps, width=args.width,
            height=args.height, environment=environment,
        )  # fmt: skip
        console.print(f"video: {escape(str(written))}")
    else:
        replay(log, description, environment=environment, speed=args.speed)


def log_convert(args: argparse.Namespace, console: Console) -> None:
    """``roboctl log convert``: a saved run as MCAP, rosbag2 or CSV."""
    from roboctl.logs import default_path, export_log, model_for_log, parse_format

    path = Path(args.run)
    if not path.is_file():
        raise ValueError(f"run log {str(path)!r} does not exist; give a .npz saved by roboctl run")
    log = RunLog.load(path)
    fmt = parse_format(args.to)
    out = Path(args.out) if args.out else default_path(path, fmt)
    written = export_log(log, out, fmt, model=model_for_log(log), decimation=args.decimation)
    console.print(f"{fmt.value}: {escape(str(written))} ({log.steps} ticks)")
