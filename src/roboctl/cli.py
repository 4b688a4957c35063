"""The ``roboctl`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from roboctl.controllers.registry import CONTROLLERS
from roboctl.errors import RoboctlError
from roboctl.experiments.joint_motion import (
    JointMotionRun,
    PlantKind,
    VelocityEstimatorKind,
    demo_run,
)
from roboctl.experiments.metrics import RunSummary, summarize
from roboctl.models.builtin import BUILTIN_ROBOTS
from roboctl.plants.sensors import JointSensors


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="roboctl", description="Manipulator control: pick, tune, compare and trust."
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    robots = commands.add_parser("robots", help="list the built-in robots")
    robots.add_argument("--json", action="store_true", help="print JSON instead of a table")

    run = commands.add_parser("run", help="run a controller on a default joint-space motion")
    run.add_argument("--robot", default="panda", help="built-in name or MJCF/URDF path")
    run.add_argument("--controller", default="pd_gravity", help=f"one of: {', '.join(CONTROLLERS)}")
    run.add_argument("--duration", type=float, default=5.0, help="simulated time [s]")
    run.add_argument(
        "--plant",
        choices=[kind.value for kind in PlantKind],
        default=PlantKind.MUJOCO.value,
        help="MuJoCo (realistic) or the exact rigid-body model",
    )
    run.add_argument("--control-period", type=float, default=1e-3, help="controller period [s]")
    run.add_argument("--timestep", type=float, default=1e-3, help="plant timestep [s]")
    run.add_argument("--no-friction", action="store_true", help="simulate frictionless joints")
    run.add_argument(
        "--velocity-estimator",
        choices=[kind.value for kind in VelocityEstimatorKind],
        default=VelocityEstimatorKind.NONE.value,
        help="estimate joint velocity from the encoders (none: use the plant's velocity)",
    )
    run.add_argument(
        "--encoder-counts", type=int, metavar="N", help="encoder counts per revolution"
    )
    run.add_argument(
        "--encoder-noise", type=float, default=0.0, metavar="RAD",
        help="encoder noise standard deviation [rad]",
    )  # fmt: skip
    run.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    run.add_argument(
        "--gain", action="append", default=[], metavar="NAME=VALUE",
        help="override one gain of the controller (repeatable), e.g. --gain kp=400",
    )  # fmt: skip
    run.add_argument(
        "--payload-kg", type=float, default=0.0, metavar="M",
        help="extra mass at the plant's tool [kg], unknown to the controller",
    )  # fmt: skip
    run.add_argument(
        "--mass-scale", type=float, default=1.0, metavar="S",
        help="scale all link masses of the plant, unknown to the controller",
    )  # fmt: skip
    run.add_argument("--log", metavar="PATH", help="save the run log (.npz) here")
    run.add_argument("--json", action="store_true", help="print one JSON object")

    demo = commands.add_parser("demo", help="the default scenario: PD + gravity on the Panda")
    demo.add_argument("--json", action="store_true", help="print one JSON object")
    return parser


def _robots(as_json: bool, console: Console) -> None:
    rows = [
        {"name": name, "dof": description.dof, "source": description.source}
        for name, description in BUILTIN_ROBOTS.items()
    ]
    if as_json:
        print(json.dumps(rows))
        return
    table = Table(title="Built-in robots")
    for column in ("name", "dof", "source"):
        table.add_column(column)
    for row in rows:
        table.add_row(escape(str(row["name"])), str(row["dof"]), escape(str(row["source"])))
    console.print(table)


def _gain_overrides(items: list[str]) -> dict[str, float]:
    gains: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            if not sep or not name:
                raise ValueError
            gains[name.strip()] = float(value)
        except ValueError:
            raise ValueError(
                f"--gain {item!r} is not NAME=VALUE with a number, e.g. --gain kp=400"
            ) from None
    return gains


def _sensors(counts: int | None, noise: float, seed: int) -> JointSensors:
    if counts is None:
        return JointSensors(position_noise_std=noise, seed=seed)
    return JointSensors.from_counts(counts, position_noise_std=noise, seed=seed)


def _report(summary: RunSummary, title: str, as_json: bool, console: Console) -> None:
    if as_json:
        # Keys that do not apply to this run (e.g. no estimator) are left out, not null.
        print(json.dumps({k: v for k, v in summary._asdict().items() if v is not None}))
        return
    table = Table(title=title)
    table.add_column("metric")
    table.add_column("value", justify="right")
    rows = [
        ("RMS joint error [rad]", f"{summary.rms_joint_error_rad:.3e}"),
        ("max joint error [rad]", f"{summary.max_joint_error_rad:.3e}"),
        ("final joint error [rad]", f"{summary.final_joint_error_rad:.3e}"),
        ("max |τ| [N·m]", f"{summary.max_abs_torque_nm:.2f}"),
        ("compute per tick p50 [µs]", f"{summary.compute_us_p50:.1f}"),
        ("compute per tick p99 [µs]", f"{summary.compute_us_p99:.1f}"),
        ("real-time factor", f"{summary.realtime_factor:.1f}×"),
        ("steps", str(summary.steps)),
    ]
    if summary.rms_velocity_error_rad_s is not None:
        rows.insert(3, ("RMS velocity error [rad/s]", f"{summary.rms_velocity_error_rad_s:.3e}"))
    for name, value in rows:
        table.add_row(escape(name), value)  # "[rad]" would otherwise be read as markup
    console.print(table)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``roboctl`` console script; returns the exit status."""
    args = _parser().parse_args(argv)
    console = Console()
    try:
        if args.command == "robots":
            _robots(args.json, console)
        elif args.command == "run":
            run = JointMotionRun(
                robot=args.robot,
                controller=args.controller,
                duration=args.duration,
                plant=PlantKind(args.plant),
                control_period=args.control_period,
                plant_timestep=args.timestep,
                friction=not args.no_friction,
                sensors=_sensors(args.encoder_counts, args.encoder_noise, args.seed),
                velocity_estimator=VelocityEstimatorKind(args.velocity_estimator),
                gains=_gain_overrides(args.gain),
                payload_kg=args.payload_kg,
                mass_scale=args.mass_scale,
            )
            log = run.run(log_path=args.log)
            title = f"{args.controller} on {log.metadata['robot']} ({args.plant} plant)"
            _report(summarize(log), title, args.json, console)
        else:
            log = demo_run().run()
            title = "demo: pd_gravity on panda (MuJoCo, Gaz friction, encoder noise)"
            _report(summarize(log), title, args.json, console)
    except (RoboctlError, ValueError) as e:
        print(f"roboctl: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
