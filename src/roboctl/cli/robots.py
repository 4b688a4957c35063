"""``roboctl robots``: the built-in robots, or one robot inspected."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from roboctl.cli._shared import assignment
from roboctl.models.catalog import BUILTIN_CATALOG


def robots(args: argparse.Namespace, console: Console) -> None:
    """``roboctl robots``: the built-in robots, from the catalog (no model loaded)."""
    rows = [robot._asdict() for robot in BUILTIN_CATALOG.values()]
    if args.json:
        print(json.dumps(rows))
        return
    table = Table(title="Built-in robots")
    for column in ("name", "dof", "source"):
        table.add_column(column)
    for row in rows:
        table.add_row(escape(str(row["name"])), str(row["dof"]), escape(str(row["source"])))
    console.print(table)


def inspect(args: argparse.Namespace, console: Console) -> None:
    """``roboctl robots --inspect``: one robot's joints, limits, tool and agreement."""
    from roboctl.experiments.inspect_robot import inspect_robot
    from roboctl.models.builtin import robot_description

    locked = dict(assignment(item, "--lock", numeric=True) for item in args.lock)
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
