"""The ``roboctl`` command line."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import tomllib
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from roboctl import __version__
from roboctl.errors import RoboctlError
from roboctl.experiments.advise import advise
from roboctl.experiments.compare import Comparison, compare
from roboctl.experiments.demo import run_demo
from roboctl.experiments.metrics import METRIC_LABELS
from roboctl.experiments.outputs import write_outputs
from roboctl.experiments.progress import progress_for
from roboctl.experiments.registry import CONTROLLERS
from roboctl.experiments.scenario import (
    CLI_FIELDS,
    LOG_FORMATS,
    JointTrajectoryKind,
    PlantKind,
    Scenario,
    ScenarioResult,
    TaskKind,
    VelocityEstimatorKind,
    load_scenario,
    run_setup,
)
from roboctl.models.builtin import BUILTIN_ROBOTS
from roboctl.runtime.pacing import PacingStrategy
from roboctl.runtime.run_log import RunLog

if TYPE_CHECKING:
    from roboctl.experiments.setup import Setup

#: Metrics the terminal table of ``run`` shows, in order (``--json`` prints every one).
_SHOWN = (
    "rms_joint_error_rad", "max_joint_error_rad", "final_joint_error_rad",
    "rms_tool_position_error_mm", "max_tool_position_error_mm", "rms_tool_orientation_error_deg",
    "rms_force_error_n", "max_normal_force_n", "target_force_n",
    "rms_velocity_estimate_error_rad_s", "max_abs_torque_nm", "compute_time_us_p50",
    "compute_time_us_p99", "control_period_us", "realtime_factor", "steps", "learning_trials",
    "trial_rms_joint_error_rad",
)  # fmt: skip


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="roboctl", description="Manipulator control: pick, tune, compare and trust."
    )
    parser.add_argument("--version", action="version", version=f"roboctl {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    robots = commands.add_parser(
        "robots", help="list the built-in robots, or inspect one robot (a name or a file)"
    )
    robots.add_argument("--json", action="store_true", help="print JSON instead of a table")
    robots.add_argument(
        "--inspect", metavar="ROBOT", help="joints, limits, tool, masses, friction and the "
        "model-plant agreement of a built-in robot or an MJCF/URDF file",
    )  # fmt: skip
    robots.add_argument("--package-path", action="append", default=[], metavar="DIR",
                        help="directory searched for package:// URIs (repeatable)")  # fmt: skip
    robots.add_argument("--lock", action="append", default=[], metavar="JOINT=VALUE",
                        help="hold a joint at a position (repeatable)")  # fmt: skip
    robots.add_argument("--tool-frame", help="task frame (default: the tool, else the last link)")
    robots.add_argument(
        "--mjcf", metavar="PATH", help="also write the plant's MuJoCo model as an MJCF file"
    )

    run = commands.add_parser(
        "run",
        help="run a scenario (a TOML file, or the default one) on the simulated robot",
        description="Every flag sets the scenario field named in brackets; flags override "
        "the file, --set overrides both.",
    )
    run.add_argument("scenario", nargs="?", help="scenario TOML file (default: built in)")
    _add_scenario_flags(run)
    run.add_argument(
        "--viewer", action="store_true", help="show the run in MuJoCo's viewer, in real time"
    )
    _add_common(run)
    run.add_argument("--log", metavar="PATH", help="save the run log (.npz) here")
    run.add_argument("--out", metavar="DIR", help="write the log, metrics, plots and report here")

    comparison = commands.add_parser(
        "compare", help="run several controllers on one identical scenario and rank them"
    )
    comparison.add_argument("scenario", nargs="?", help="scenario TOML file (default: built in)")
    comparison.add_argument(
        "--controllers", required=True, metavar="A,B,...", help="comma-separated law names"
    )
    _add_scenario_flags(comparison)
    _add_common(comparison)
    comparison.add_argument("--out", metavar="DIR", help="write logs, metrics, plots, report")

    advice = commands.add_parser(
        "advise",
        help="recommend a control strategy for a scenario, by rule and by measurement",
    )
    advice.add_argument("scenario", nargs="?", help="scenario TOML file (default: built in)")
    _add_scenario_flags(advice)
    _add_common(advice)

    sweeping = commands.add_parser(
        "sweep", help="run a parameter sweep (grid, Monte-Carlo draws, seeds), resumable"
    )
    sweeping.add_argument("sweep_file", metavar="SWEEP.toml")
    sweeping.add_argument("--backend", choices=["local", "ray"], default="local")
    sweeping.add_argument("--workers", type=int, help="parallel runs (default: all CPUs)")
    sweeping.add_argument("--address", help="address of a running Ray cluster (ray backend)")
    sweeping.add_argument("--out", required=True, metavar="DIR", help="results folder")
    sweeping.add_argument(
        "--resume", action="store_true", help="continue an interrupted sweep in --out"
    )

    realtime = commands.add_parser(
        "rt", help="run a controller in wall-clock real time and report its timing"
    )
    realtime.add_argument("--robot", default="panda", help="built-in robot name")
    realtime.add_argument("--controller", default="computed_torque", help="joint-space law")
    realtime.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="servo rate")
    realtime.add_argument("--duration", type=float, default=5.0, metavar="S", help="seconds")
    realtime.add_argument(
        "--pacing", choices=[p.name.lower() for p in PacingStrategy], default="busy_wait",
        help="how to wait for each deadline (busy_wait: best on an idle core)",
    )  # fmt: skip
    realtime.add_argument("--fifo-priority", type=int, metavar="P", help="SCHED_FIFO priority")
    realtime.add_argument(
        "--remote", action="store_true",
        help="run against a robot server process over a UDP link on loopback (1 kHz)",
    )  # fmt: skip
    realtime.add_argument("--loss", type=float, default=0.0, help="injected packet loss [0-1]")
    realtime.add_argument("--json", action="store_true", help="print one JSON object")

    training = commands.add_parser(
        "train", help="train a PPO or SAC policy on a roboctl environment (needs the rl extra)"
    )
    training.add_argument("--algo", choices=["ppo", "sac"], required=True)
    training.add_argument("--env", required=True, metavar="ID", help="e.g. roboctl/Track-v1")
    training.add_argument("--steps", type=int, required=True, help="environment steps")
    training.add_argument("--out", required=True, metavar="DIR", help="where the policy goes")
    training.add_argument("--seed", type=int, default=0)
    training.add_argument("--robot", help="robot of the environment (default: its own)")

    demo = commands.add_parser(
        "demo", help="compare every law on the default Panda setups and write a report"
    )
    demo.add_argument(
        "--out", default="roboctl-demo", metavar="DIR", help="report folder (default: %(default)s)"
    )
    demo.add_argument("--json", action="store_true", help="print one JSON object")
    demo.add_argument("--no-video", action="store_true", help="leave out the runs' videos (faster)")

    replaying = commands.add_parser(
        "replay", help="replay a saved run in MuJoCo's viewer, or render it to a video"
    )
    replaying.add_argument("run", metavar="RUN", help="a run log (.npz) from roboctl run")
    replaying.add_argument("--video", metavar="PATH", help="render to this MP4 instead")
    replaying.add_argument("--speed", type=float, default=1.0, help="playback speed (1: real time)")
    replaying.add_argument("--fps", type=float, default=30.0, help="video frame rate [Hz]")
    replaying.add_argument("--width", type=int, default=640, help="video width [pixels]")
    replaying.add_argument("--height", type=int, default=480, help="video height [pixels]")

    logs = commands.add_parser("log", help="convert a saved run to MCAP, rosbag2 or CSV")
    log_actions = logs.add_subparsers(dest="log_action", required=True, metavar="ACTION")
    convert = log_actions.add_parser(
        "convert", help="write a saved run (.npz) as MCAP, a rosbag2 folder or CSV"
    )
    convert.add_argument("run", metavar="RUN", help="a run log (.npz) from roboctl run --log/--out")
    convert.add_argument("--to", required=True, choices=list(LOG_FORMATS), help="the format")
    convert.add_argument(
        "--out", metavar="PATH", help="where to write (default: beside RUN, same stem)"
    )
    convert.add_argument(
        "--decimation", type=int, default=1, metavar="N", help="keep every N-th tick"
    )
    return parser


def _add_common(command: argparse.ArgumentParser) -> None:
    command.add_argument(
        "--set", action="append", default=[], metavar="PATH=VALUE", dest="settings",
        help="set any scenario field, e.g. --set plant.mass_scale=1.2 (TOML value syntax)",
    )  # fmt: skip
    command.add_argument("--json", action="store_true", help="print one JSON object")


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
    flag("package_path", "directory searched for package:// URIs (repeatable)",
         action="append", metavar="DIR")  # fmt: skip
    flag("lock", "hold a joint at a position, e.g. --lock finger_joint=0.0 (repeatable)",
         action="append", metavar="JOINT=VALUE")  # fmt: skip
    flag("tool_frame", "task frame of the robot (default: its tool, else its last link)")
    flag("collision", "collision shapes of a URDF's plant", choices=["none", "meshes"])
    flag("controller", f"one of: {', '.join(CONTROLLERS)} (default: pd_gravity, or "
         "cartesian_impedance with --task)")  # fmt: skip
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
    flag("trajectory", "joint-space reference (minjerk: an alias of quintic)",
         choices=[*(k.value for k in JointTrajectoryKind), "minjerk"])  # fmt: skip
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
    flag("trials", "learning trials for --controller ilc (default 5)", type=int)
    flag("policy", "trained policy folder for --controller policy (roboctl train --out)",
         metavar="DIR")  # fmt: skip
    flag("task_axes", "task coordinates of a task-space law (auto: position only below six "
         "joints)", choices=["auto", "full", "position"])  # fmt: skip
    flag("video", "render the run to this MP4 after it (headless; default with --out and "
         "[output] video: DIR/<law>.mp4)", metavar="PATH")  # fmt: skip
    flag("fps", "video frame rate [Hz]", type=float)
    flag("width", "video width [pixels], even", type=int)
    flag("height", "video height [pixels], even", type=int)
    flag("format", "also write the log as mcap, rosbag2 or csv into --out (repeatable)",
         action="append", choices=list(LOG_FORMATS))  # fmt: skip


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    """Scenario overrides from the flags that were given, then from --set."""
    overrides: dict[str, Any] = {}
    for name, path in CLI_FIELDS.items():
        value = getattr(args, name)
        if value is None:
            continue
        if name == "no_friction":
            overrides[path] = False
        elif name == "video":
            overrides[path] = True  # the path itself is where _run writes it
        elif name == "gain":
            for item in value:
                gain, number = _assignment(item, "--gain", numeric=True)
                overrides[f"{path}.{gain}"] = number
        elif name == "lock":
            overrides[path] = dict(_assignment(item, "--lock", numeric=True) for item in value)
        else:
            overrides[path] = value
    entry = CONTROLLERS.get(args.controller or "")
    if entry is not None and entry.learns and args.trials is None and args.scenario is None:
        overrides["controller.trials"] = entry.default_trials
    if args.policy is not None and args.control_period is None:
        overrides["controller.control_period"] = _policy_period(args.policy)
    for item in args.settings:
        path, value = _assignment(item, "--set", numeric=False)
        overrides[path] = value
    return overrides


def _policy_period(path: str) -> float:
    """The control period [s] a policy was trained at (from its policy.json)."""
    folder = Path(path) if Path(path).is_dir() else Path(path).parent
    metadata = folder / "policy.json"
    if not metadata.is_file():
        raise ValueError(f"no policy.json in {str(folder)!r}; pass a `roboctl train --out` folder")
    try:
        config = json.loads(metadata.read_text())["config"]
        return float(config["control_period"])
    except (ValueError, KeyError, TypeError, UnicodeDecodeError) as e:
        raise ValueError(
            f"{str(metadata)!r} is not a policy description (JSON with config.control_period: "
            f"{type(e).__name__} {e}); pass a `roboctl train --out` folder"
        ) from None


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
        example = "kp=400" if option == "--gain" else "finger_joint=0.0"
        raise ValueError(
            f"{option} {item!r} is not NAME=VALUE with a number, e.g. {option} {example}"
        )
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


def _replay(args: argparse.Namespace, console: Console) -> None:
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


def _log_convert(args: argparse.Namespace, console: Console) -> None:
    from roboctl.logs import default_path, export_log, model_for_log, parse_format

    path = Path(args.run)
    if not path.is_file():
        raise ValueError(f"run log {str(path)!r} does not exist; give a .npz saved by roboctl run")
    log = RunLog.load(path)
    fmt = parse_format(args.to)
    out = Path(args.out) if args.out else default_path(path, fmt)
    written = export_log(log, out, fmt, model=model_for_log(log), decimation=args.decimation)
    console.print(f"{fmt.value}: {escape(str(written))} ({log.steps} ticks)")


def _inspect(args: argparse.Namespace, console: Console) -> None:
    from roboctl.experiments.inspect_robot import inspect_robot
    from roboctl.models.builtin import robot_description

    locked = dict(_assignment(item, "--lock", numeric=True) for item in args.lock)
    description = robot_description(
        args.inspect,
        package_paths=args.package_path,
        locked_joints=locked,
        tool_frame=args.tool_frame,
    )
    facts = inspect_robot(description)
    if args.mjcf:
        from roboctl.plants.mujoco_model import mujoco_spec

        spec = mujoco_spec(description)
        spec.compile()  # to_xml writes a compiled spec
        Path(args.mjcf).write_text(spec.to_xml())
        facts["mjcf"] = str(args.mjcf)
    if args.json:
        print(json.dumps(facts))
        return
    console.print(f"[bold]{escape(facts['name'])}[/bold]: {facts['dof']} joints, "
                  f"{facts['total_mass_kg']:.3g} kg, from {escape(facts['source'])}")  # fmt: skip
    table = Table()
    for column in ("joint", "kind", "min", "max", "v max", "τ max", "armature", "damping",
                   "friction"):  # fmt: skip
        table.add_column(column)

    def limit(value: float | None) -> str:
        return "—" if value is None else f"{value:.4g}"

    for joint in facts["joints"]:
        table.add_row(
            escape(joint["name"]), joint["kind"], limit(joint["position_min"]),
            limit(joint["position_max"]), limit(joint["velocity_max"]),
            limit(joint["torque_max"]), f"{joint['armature']:.3g}", f"{joint['damping']:.3g}",
            f"{joint['friction']:.3g}",
        )  # fmt: skip
    console.print(table)
    if facts["locked"]:
        held = ", ".join(f"{name} = {value:g}" for name, value in facts["locked"].items())
        console.print(f"locked: {escape(held)}")
    how = "given" if args.tool_frame else "default; choose another with --tool-frame"
    console.print(f"tool frame: {escape(facts['tool_frame'])} ({how})")
    links = ", ".join(f"{link['name']} {link['mass_kg']:.3g} kg" for link in facts["links"])
    console.print(f"links: {escape(links)}")
    agreement = facts["agreement"]
    mark = "agree" if agreement["ok"] else "[red]DISAGREE[/red]"
    console.print(f"model vs MuJoCo plant: {mark}: {escape(agreement['summary'])}")
    for warning in facts["warnings"]:
        console.print(f"[yellow]warning[/yellow]: {escape(warning)}")
    console.print(f"loaded in {facts['load_time_ms']:.0f} ms")


def _report(metrics: Mapping[str, Any], title: str, as_json: bool, console: Console) -> None:
    if as_json:
        print(json.dumps(dict(metrics)))
        return
    table = Table(title=title)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key in _SHOWN:
        if key not in metrics:
            continue
        value = metrics[key]
        if isinstance(value, list):
            text = " ".join(f"{v:.2e}" for v in value)
        elif key in ("steps", "learning_trials"):
            text = str(value)
        elif key == "realtime_factor":
            text = f"{value:.1f}×"
        elif key.endswith("_rad") or key.endswith("_rad_s"):
            text = f"{value:.3e}"
        else:
            text = f"{value:.3f}"
        # "[rad]" would otherwise be read as markup.
        label = METRIC_LABELS.get(key, "RMS joint error per trial [rad]")
        table.add_row(escape(label), text)
    console.print(table)
    if metrics.get("compute_exceeds_period"):
        console.print(
            f"[bold red]warning:[/bold red] compute p99 {metrics['compute_time_us_p99']:.1f} µs "
            f"exceeds the control period {metrics['control_period_us']:.1f} µs: this law "
            "would not keep up in real time"
        )


def _scenario(args: argparse.Namespace) -> Scenario:
    base = Scenario() if args.scenario is None else load_scenario(args.scenario)
    return base.with_overrides(_overrides(args))


def _ranking_table(comparison: Comparison, title: str) -> Table:
    metric = comparison.metric
    table = Table(title=title)
    for column in ("rank", "controller", METRIC_LABELS.get(metric, metric), "max |τ| [N·m]",
                   "compute p50 [µs]"):  # fmt: skip
        table.add_column(escape(column), justify="left" if column == "controller" else "right")
    for rank, entry in enumerate(comparison.ranking, start=1):
        m = entry.metrics
        table.add_row(
            str(rank),
            escape(entry.label),
            f"{entry.score:.4g}",
            f"{m.get('max_abs_torque_nm', float('nan')):.2f}",
            f"{m.get('compute_time_us_p50', float('nan')):.1f}",
        )
    return table


def _write_report(
    out: str,
    scenario: Scenario,
    runs: dict[str, RunLog],
    title: str,
    *,
    videos: Mapping[str, Path] | None = None,
) -> str:
    """Report of ``runs`` (all on ``scenario``'s setup) in ``out``; returns the page's path."""
    from roboctl.experiments.report import write_report

    model = scenario.robot.description().build_model()
    return str(write_report(out, runs, model, title=title, videos=videos))


def _drawn(setup: Setup) -> dict[str, Any]:
    """The model and the contact surfaces of ``setup``, as ``write_outputs`` takes them."""
    from roboctl.rendering import setup_environment

    return {"model": setup.model, "environment": setup_environment(setup)}


def _check_outputs(args: argparse.Namespace, scenario: Scenario) -> None:
    """Refuse, before anything runs, outputs that would have nowhere to go."""
    out = getattr(args, "out", None)
    if out and Path(out).exists() and not Path(out).is_dir():
        raise ValueError(f"--out {out!r} is a file; give a folder (it is created if missing)")
    log = getattr(args, "log", None)
    if log and not Path(log).parent.is_dir():
        raise ValueError(
            f"--log {log!r}: folder {str(Path(log).parent)!r} does not exist; create it first"
        )
    if getattr(args, "video", None) and args.command != "run":
        raise ValueError(
            "--video PATH names one file; give --out DIR and --set output.video=true for one "
            f"video per law of {args.command}"
        )
    if scenario.output.video and not (out or getattr(args, "video", None)):
        raise ValueError("output.video: say where the video goes: --video out.mp4 or --out DIR")
    if scenario.output.formats and not out:
        raise ValueError("output.formats: the log formats are written into --out DIR; give one")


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


def _compare(args: argparse.Namespace, console: Console) -> None:
    names = [name.strip() for name in args.controllers.split(",") if name.strip()]
    scenario = _scenario(args)
    _check_outputs(args, scenario)
    comparison = compare(scenario, names, progress=progress_for(sys.stdout))
    if args.out:
        runs = {entry.label: entry.log for entry in comparison.ranking}
        videos = _compare_outputs(args.out, scenario, comparison)
        page = _write_report(args.out, scenario, runs, "roboctl compare", videos=videos)
        if not args.json:
            console.print(f"report: {escape(page)}")
    if args.json:
        print(json.dumps(comparison.to_dict()))
        return
    console.print(_ranking_table(comparison, f"ranked by {comparison.metric} (lower is better)"))


def _compare_outputs(out: str, scenario: Scenario, comparison: Comparison) -> dict[str, Path]:
    """Each law's video and log formats (``[output]``) in ``out``; the videos by run label."""
    if not (scenario.output.video or scenario.output.formats) or not comparison.ranking:
        return {}
    from roboctl.experiments.compare import variant
    from roboctl.experiments.setup import build_setup

    # Every law runs the same robot and task: one setup gives the model and the surfaces.
    drawn = _drawn(build_setup(variant(scenario, comparison.ranking[0].controller)))
    videos = {}
    for entry in comparison.ranking:
        outputs = write_outputs(out, entry.label, entry.log, scenario, **drawn)
        if outputs.video is not None:
            videos[entry.label] = outputs.video
    return videos


def _advise(args: argparse.Namespace, console: Console) -> None:
    scenario = _scenario(args)
    _check_outputs(args, scenario)
    advice = advise(scenario, progress=progress_for(sys.stdout))
    if args.json:
        print(json.dumps(advice.to_dict()))
        return
    for rule in advice.rules:
        console.print(f"• {escape(rule.fact)} → theory suggests: {', '.join(rule.candidates)}")
    console.print(_ranking_table(advice.comparison, "every law that applies, measured here"))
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


def _realtime(args: argparse.Namespace, console: Console) -> None:
    from roboctl.experiments.realtime import REMOTE_RATE_HZ, real_time_run, remote_run

    if args.remote:
        if args.rate != REMOTE_RATE_HZ:
            raise ValueError("the UDP robot server runs at 1 kHz; drop --rate or pass --rate 1000")
        stats = remote_run(args.robot, args.controller, duration_s=args.duration, loss=args.loss)
    else:
        stats = real_time_run(
            args.robot,
            args.controller,
            rate_hz=args.rate,
            duration_s=args.duration,
            pacing=PacingStrategy[args.pacing.upper()],
            fifo_priority=args.fifo_priority,
        )
    if args.json:
        print(json.dumps(stats))
        return
    table = Table(title=f"{args.controller} on {args.robot}, {args.rate:g} Hz real time")
    table.add_column("statistic")
    table.add_column("value", justify="right")
    for key, value in stats.items():
        if isinstance(value, int | float) and not isinstance(value, bool):
            table.add_row(escape(key), f"{value:.4g}")
    console.print(table)


def _train(args: argparse.Namespace, console: Console) -> None:
    from roboctl import learning  # needs the rl extra; says so when it is missing

    config = None if args.robot is None else learning.env_config(args.env, robot=args.robot)
    if args.steps <= 0:
        raise ValueError(f"--steps must be a positive number of steps, got {args.steps}")
    result = learning.train(
        learning.Algorithm(args.algo), args.env, args.steps, args.out, args.seed,
        config=config, progress_bar=True,
    )  # fmt: skip
    console.print(f"policy: {escape(str(result.policy_path))} ({result.wall_time_s:.1f} s)")


def _demo(args: argparse.Namespace, console: Console) -> None:
    result = run_demo(args.out, progress=progress_for(sys.stdout), video=not args.no_video)
    if args.json:
        summary = {group: c.to_dict() for group, c in result.comparisons.items()}
        reports = {group: str(path) for group, path in result.group_reports.items()}
        print(json.dumps({**summary, "report": str(result.report), "reports": reports}))
        return
    for group, comparison in result.comparisons.items():
        title = f"{group}: ranked by {comparison.metric} (lower is better)"
        console.print(_ranking_table(comparison, title))
        console.print(f"report: {escape(str(result.group_reports[group]))}")
    console.print(f"all runs: {escape(str(result.report))}")


def _run(args: argparse.Namespace, console: Console) -> None:
    scenario = _scenario(args)
    s = scenario
    _check_outputs(args, s)  # where the outputs go is checked before the run, not after it
    from roboctl.experiments.setup import build_setup

    setup = build_setup(s)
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
        outputs = write_outputs(out, s.law, result.log, s, **_drawn(setup), video_path=args.video)
        videos = {} if outputs.video is None else {s.law: outputs.video}
        page = _write_report(args.out, scenario, {s.law: result.log}, title, videos=videos)
        if not args.json:
            console.print(f"report: {escape(page)}")
    elif args.video:
        outputs = write_outputs(".", s.law, result.log, s, **_drawn(setup), video_path=args.video)
        if not args.json:
            console.print(f"video: {escape(str(outputs.video))}")
    shown: dict[str, Any] = dict(result.metrics)
    if result.trial_logs:
        # A learning law's progress, trial by trial (the metrics are the last trial's).
        shown["trial_rms_joint_error_rad"] = [
            math.sqrt(float((log.joint_error**2).mean())) for log in result.trial_logs
        ]
    _report(shown, title, args.json, console)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``roboctl`` console script; returns the exit status."""
    args = _parser().parse_args(argv)
    console = Console()
    try:
        if args.command == "robots" and args.inspect is not None:
            _inspect(args, console)
        elif args.command == "robots":
            _robots(args.json, console)
        elif args.command == "run":
            _run(args, console)
        elif args.command == "compare":
            _compare(args, console)
        elif args.command == "advise":
            _advise(args, console)
        elif args.command == "train":
            _train(args, console)
        elif args.command == "replay":
            _replay(args, console)
        elif args.command == "log":
            _log_convert(args, console)
        elif args.command == "rt":
            _realtime(args, console)
        elif args.command == "sweep":
            from roboctl.experiments.sweep_runner import sweep_command

            sweep_command(
                args.sweep_file, backend=args.backend, workers=args.workers,
                address=args.address, out_dir=args.out, resume=args.resume, console=console,
            )  # fmt: skip
        else:
            _demo(args, console)
    except (RoboctlError, ValueError, ImportError, FileNotFoundError) as e:
        for line in str(e).splitlines() or [type(e).__name__]:
            print(f"roboctl: error: {line}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
