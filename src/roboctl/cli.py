"""The ``roboctl`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import tomllib
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from roboctl.controllers.registry import CONTROLLERS
from roboctl.errors import RoboctlError
from roboctl.experiments.joint_motion import (
    JointTrajectoryKind,
    PlantKind,
    VelocityEstimatorKind,
    demo_run,
)
from roboctl.experiments.metrics import summarize
from roboctl.experiments.scenario import (
    CLI_FIELDS,
    Scenario,
    load_scenario,
    run_scenario,
)
from roboctl.experiments.task_motion import TaskKind
from roboctl.models.builtin import BUILTIN_ROBOTS

#: Labels of the metrics the terminal table shows, in order (JSON shows every key).
_LABELS = {
    "rms_joint_error_rad": "RMS joint error [rad]",
    "max_joint_error_rad": "max joint error [rad]",
    "final_joint_error_rad": "final joint error [rad]",
    "rms_cartesian_error_mm": "RMS Cartesian error [mm]",
    "max_cartesian_error_mm": "max Cartesian error [mm]",
    "rms_orientation_error_deg": "RMS orientation error [deg]",
    "rms_force_error_n": "RMS force error [N]",
    "max_force_n": "max normal force [N]",
    "rms_velocity_error_rad_s": "RMS velocity error [rad/s]",
    "max_abs_torque_nm": "max |τ| [N·m]",
    "compute_us_p50": "compute per tick p50 [µs]",
    "compute_us_p99": "compute per tick p99 [µs]",
    "realtime_factor": "real-time factor",
    "steps": "steps",
    "trial_rms_joint_error_rad": "RMS joint error per trial [rad]",
}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="roboctl", description="Manipulator control: pick, tune, compare and trust."
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    robots = commands.add_parser("robots", help="list the built-in robots")
    robots.add_argument("--json", action="store_true", help="print JSON instead of a table")

    run = commands.add_parser(
        "run",
        help="run a scenario (a TOML file, or the default one) on the simulated robot",
        description="Every flag sets the scenario field named in brackets; flags override "
        "the file, --set overrides both.",
    )
    run.add_argument("scenario", nargs="?", help="scenario TOML file (default: built in)")
    _add_scenario_flags(run)
    run.add_argument(
        "--set", action="append", default=[], metavar="PATH=VALUE", dest="settings",
        help="set any scenario field, e.g. --set plant.mass_scale=1.2 (TOML value syntax)",
    )  # fmt: skip
    run.add_argument("--log", metavar="PATH", help="save the run log (.npz) here")
    run.add_argument("--json", action="store_true", help="print one JSON object")

    demo = commands.add_parser("demo", help="the default scenario: PD + gravity on the Panda")
    demo.add_argument("--json", action="store_true", help="print one JSON object")
    return parser


def _add_scenario_flags(run: argparse.ArgumentParser) -> None:
    """The flags of ``run``; each maps to the scenario field in ``CLI_FIELDS``."""

    def flag(name: str, help_text: str, **kwargs: Any) -> None:
        run.add_argument(
            f"--{name.replace('_', '-')}",
            dest=name,
            default=None,
            help=f"{help_text} [{CLI_FIELDS[name]}]",
            **kwargs,
        )

    flag("robot", "built-in name or MJCF/URDF path")
    flag("controller", f"one of: {', '.join(CONTROLLERS)}")
    flag("duration", "simulated time [s]", type=float)
    flag("seed", "seed of every random draw", type=int)
    flag("plant", "mujoco (realistic) or rigid (exact model)", choices=[k.value for k in PlantKind])
    flag("timestep", "plant timestep [s]", type=float)
    flag("no_friction", "simulate frictionless joints", action="store_const", const=True)
    flag("mass_scale", "scale the plant's link masses (unknown to the controller)", type=float)
    flag("payload_kg", "mass at the plant's tool [kg] (unknown to the controller)", type=float)
    flag("actuation_delay", "control ticks between command and effect", type=int)
    flag("encoder_counts", "encoder counts per revolution (0: ideal)", type=int)
    flag("encoder_noise", "encoder noise standard deviation [rad]", type=float)
    flag("ft_noise", "force/torque sensor noise standard deviation [N]", type=float)
    flag("wall_stiffness", "stiffness of the contact surface [N/m]", type=float)
    flag("trajectory", "joint-space reference", choices=[k.value for k in JointTrajectoryKind])
    flag("task", "task-space task (needs a task-space law)", choices=[k.value for k in TaskKind])
    flag("force_n", "target normal force of contact tasks [N]", type=float)
    flag(
        "velocity_estimator",
        "estimate joint velocity from the encoders",
        choices=[k.value for k in VelocityEstimatorKind],
    )
    flag("control_period", "controller period [s]", type=float)
    flag("gain", "override one gain, e.g. --gain kp=400 (repeatable)", action="append",
         metavar="NAME=VALUE")  # fmt: skip
    flag("trials", "learning trials for --controller ilc (default 10)", type=int)


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    """Scenario overrides from the flags that were given, then from --set."""
    overrides: dict[str, Any] = {}
    for name, path in CLI_FIELDS.items():
        value = getattr(args, name)
        if value is None:
            continue
        if name == "no_friction":
            overrides[path] = False
        elif name == "gain":
            for item in value:
                gain, number = _assignment(item, "--gain", numeric=True)
                overrides[f"{path}.{gain}"] = number
        else:
            overrides[path] = value
    if args.controller == "ilc" and args.trials is None and args.scenario is None:
        overrides["controller.trials"] = 10
    for item in args.settings:
        path, value = _assignment(item, "--set", numeric=False)
        overrides[path] = value
    return overrides


def _assignment(item: str, option: str, *, numeric: bool) -> tuple[str, Any]:
    """``NAME=VALUE`` with the value read as TOML (so 1.2 is a number, true a bool)."""
    name, sep, text = item.partition("=")
    if not sep or not name.strip():
        example = "kp=400" if numeric else "plant.mass_scale=1.2"
        raise ValueError(f"{option} {item!r} is not NAME=VALUE, e.g. {option} {example}")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text  # a bare word: a string such as a controller name
    if numeric and (isinstance(value, bool) or not isinstance(value, int | float)):
        raise ValueError(f"{option} {item!r} is not NAME=VALUE with a number, e.g. --gain kp=400")
    return name.strip(), value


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


def _report(metrics: Mapping[str, Any], title: str, as_json: bool, console: Console) -> None:
    if as_json:
        print(json.dumps(dict(metrics)))
        return
    table = Table(title=title)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, label in _LABELS.items():
        if key not in metrics:
            continue
        value = metrics[key]
        if isinstance(value, list):
            text = " ".join(f"{v:.2e}" for v in value)
        elif key == "steps":
            text = str(value)
        elif key == "realtime_factor":
            text = f"{value:.1f}×"
        elif key.endswith("_rad") or key.endswith("_rad_s"):
            text = f"{value:.3e}"
        else:
            text = f"{value:.3f}"
        table.add_row(escape(label), text)  # "[rad]" would otherwise be read as markup
    console.print(table)


def _run(args: argparse.Namespace, console: Console) -> None:
    base = Scenario() if args.scenario is None else load_scenario(args.scenario)
    scenario = base.with_overrides(_overrides(args))
    result = run_scenario(scenario, log_path=args.log)
    s = scenario
    what = (
        s.reference.task.value
        if isinstance(s.reference.task, TaskKind)
        else (s.reference.trajectory.value)
    )
    title = f"{s.controller.name} on {s.robot} ({s.plant.kind.value} plant, {what})"
    _report(result.metrics, title, args.json, console)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``roboctl`` console script; returns the exit status."""
    args = _parser().parse_args(argv)
    console = Console()
    try:
        if args.command == "robots":
            _robots(args.json, console)
        elif args.command == "run":
            _run(args, console)
        else:
            log = demo_run().run()
            title = "demo: pd_gravity on panda (MuJoCo, Gaz friction, encoder noise)"
            metrics = {k: v for k, v in summarize(log)._asdict().items() if v is not None}
            _report(metrics, title, args.json, console)
    except (RoboctlError, ValueError) as e:
        for line in str(e).splitlines() or [type(e).__name__]:
            print(f"roboctl: error: {line}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
