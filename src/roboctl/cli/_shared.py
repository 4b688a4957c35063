"""What the commands share: scenario overrides from flags, output checks, result tables."""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import tomllib
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from roboctl.experiments.law_catalog import LAWS
from roboctl.experiments.output_folder import prepare_output_folder
from roboctl.experiments.scenario import CLI_FIELDS, Scenario, load_scenario

# Only the commands that run something import these; `roboctl robots` uses this module too.
if TYPE_CHECKING:
    from roboctl.experiments.compare import Comparison
    from roboctl.experiments.setup import Setup
    from roboctl.runtime.run_log import RunLog

#: Metrics the terminal table of ``run`` shows, in order (``--json`` prints every one).
_SHOWN = (
    "rms_joint_error_rad", "max_joint_error_rad", "final_joint_error_rad",
    "rms_tool_position_error_mm", "max_tool_position_error_mm", "rms_tool_orientation_error_deg",
    "rms_force_error_n", "max_normal_force_n", "target_force_n",
    "rms_velocity_estimate_error_rad_s", "max_abs_torque_nm", "compute_time_us_p50",
    "compute_time_us_p99", "control_period_us", "realtime_factor", "steps", "learning_trials",
    "trial_rms_joint_error_rad",
)  # fmt: skip


def scenario_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """Scenario overrides from the flags that were given, then from --set."""
    overrides: dict[str, Any] = {}
    for name, path in CLI_FIELDS.items():
        value = getattr(args, name)
        if value is None:
            continue
        if name in ("no_friction", "no_safety"):
            overrides[path] = False
        elif name == "video":
            overrides[path] = True  # the path itself is where run_command writes it
        elif name == "gain":
            for item in value:
                gain, number = assignment(item, "--gain", numeric=True)
                overrides[f"{path}.{gain}"] = number
        elif name == "lock":
            overrides[path] = dict(assignment(item, "--lock", numeric=True) for item in value)
        else:
            overrides[path] = value
    entry = LAWS.get(args.controller or "")
    if entry is not None and entry.learns and args.trials is None and args.scenario is None:
        overrides["controller.trials"] = entry.default_trials
    if args.policy is not None and args.control_period is None:
        overrides["controller.control_period"] = policy_period(args.policy)
    for item in args.settings:
        path, value = assignment(item, "--set", numeric=False)
        overrides[path] = value
    return overrides


def policy_period(path: str) -> float:
    """The control period [s] a policy was trained at (from its policy.json)."""
    from roboctl.learning.policy_file import read_policy_config

    return read_policy_config(path).control_period


def assignment(item: str, option: str, *, numeric: bool) -> tuple[str, Any]:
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


def print_metrics(metrics: Mapping[str, Any], title: str, as_json: bool, console: Console) -> None:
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
        label = metric_label(key, "RMS joint error per trial [rad]")
        table.add_row(escape(label), text)
    console.print(table)
    if metrics.get("compute_exceeds_period"):
        console.print(
            f"[bold red]warning:[/bold red] compute p99 {metrics['compute_time_us_p99']:.1f} µs "
            f"exceeds the control period {metrics['control_period_us']:.1f} µs: this law "
            "would not keep up in real time"
        )


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    base = Scenario() if args.scenario is None else load_scenario(args.scenario)
    return base.with_overrides(scenario_overrides(args))


def ranking_table(comparison: Comparison, title: str) -> Table:
    metric = comparison.metric
    table = Table(title=title)
    for column in ("rank", "controller", metric_label(metric, metric), "max |τ| [N·m]",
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


def write_run_report(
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


def drawn(setup: Setup) -> dict[str, Any]:
    """The model and the contact surfaces of ``setup``, as ``write_outputs`` takes them."""
    from roboctl.rendering import setup_environment

    return {"model": setup.model, "environment": setup_environment(setup)}


def check_outputs(args: argparse.Namespace, scenario: Scenario) -> None:
    """Refuse, before anything runs, outputs that would have nowhere to go."""
    out = getattr(args, "out", None)
    if out:
        prepare_output_folder(out)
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


def metric_label(name: str, default: str) -> str:
    """The label tables show for metric ``name``."""
    from roboctl.experiments.metrics import METRIC_LABELS

    return METRIC_LABELS.get(name, default)


def safety_summary(metadata: Mapping[str, Any]) -> dict[str, Any]:
    """What a run's log records of its safety layer, as ``run --json`` prints it."""
    return {
        "enabled": bool(metadata.get("safety", False)),
        "trips": list(metadata.get("safety_trips", [])),
        "brakes_engaged_at_s": metadata.get("brakes_engaged_at"),
        "torque_saturation_warning": metadata.get("torque_saturation_warning"),
    }


def print_safety(metadata: Mapping[str, Any], console: Console) -> None:
    """One line on the safety layer under the metrics table: off, or how it ended the run
    (each trip was already reported as a warning when it happened)."""
    summary = safety_summary(metadata)
    if not summary["enabled"]:
        console.print("safety layer: off (--no-safety)")
    elif summary["trips"]:
        first = summary["trips"][0]
        braked = summary["brakes_engaged_at_s"]
        brakes = "" if braked is None else f"; brakes engaged at {braked:.3f} s"
        console.print(
            f"[bold red]safety layer tripped[/bold red] at {first['t']:.3f} s "
            f"[{escape(first['source'])}]: {escape(first['reason'])}{brakes}"
        )
