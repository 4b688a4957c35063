"""The ``roboctl`` argument parser: every command and flag, built without heavy imports."""

from __future__ import annotations

import argparse
from typing import Any

from roboctl import __version__
from roboctl.experiments.law_catalog import LAWS
from roboctl.experiments.scenario import (
    CLI_FIELDS,
    LOG_FORMATS,
    JointTrajectoryKind,
    PlantKind,
    TaskKind,
    VelocityEstimatorKind,
)
from roboctl.runtime.pacing import PacingStrategy


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command and flag (no heavy imports)."""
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
    advice.add_argument(
        "--tune",
        action="store_true",
        help="tune every law equally before ranking them (--tune-out DIR)",
    )
    advice.add_argument("--tune-out", metavar="DIR", help="folder of the per-law studies")
    advice.add_argument(
        "--tune-trials",
        type=int,
        default=20,
        metavar="N",
        help="trials per law (default %(default)s)",
    )
    advice.add_argument(
        "--tune-constraint",
        action="append",
        default=[],
        metavar="C",
        help="a constraint every law must meet (repeatable)",
    )

    sweeping = commands.add_parser(
        "sweep", help="run a parameter sweep (grid, Monte-Carlo draws, seeds), resumable"
    )
    sweeping.add_argument("sweep_file", metavar="SWEEP.toml")
    sweeping.add_argument(
        "--backend",
        choices=["local", "ray", "batch"],
        default="local",
        help="local: a process pool; ray: a Ray cluster; batch: batchable points of one law "
        "and robot as one batched MuJoCo simulation (the rest as local runs)",
    )
    sweeping.add_argument(
        "--workers", type=int, help="parallel runs (default: all CPUs; not with batch)"
    )
    sweeping.add_argument("--address", help="address of a running Ray cluster (ray backend)")
    sweeping.add_argument("--out", required=True, metavar="DIR", help="results folder")
    sweeping.add_argument(
        "--resume", action="store_true", help="continue an interrupted sweep in --out"
    )

    tuning = commands.add_parser(
        "tune", help="search a law's gains against a specification (Optuna), robustly",
        description="Flags override the scenario file's [tune] table; repeated flags add to it.",
    )  # fmt: skip
    tuning.add_argument("scenario", metavar="SCENARIO.toml", help="the scenario to tune on")
    tuning.add_argument("--out", required=True, metavar="DIR", help="study folder")
    tuning.add_argument("--controller", help="law to tune (default: the scenario's)")
    tuning.add_argument("--objective", metavar="METRIC[,METRIC]",
                        help="metric(s) to minimise; two give a Pareto front")  # fmt: skip
    tuning.add_argument("--constraint", action="append", default=[], metavar="C",
                        help="METRIC<=BOUND or >=; BOUND a number, limit or F*limit; must hold "
                        "on every draw (repeatable)")  # fmt: skip
    tuning.add_argument("--range", action="append", default=[], metavar="F=LO:HI",
                        help="search gain F as one value for every joint (default: a factor "
                        "0.1-10 on every default; repeatable)")  # fmt: skip
    tuning.add_argument("--perturb", action="append", default=[], metavar="PATH=KIND:ARGS",
                        help="Monte-Carlo draw of a scenario field: uniform:lo:hi, "
                        "normal:mean:std, choice:a:b (repeatable)")  # fmt: skip
    tuning.add_argument("--draws", type=int, help="draws per trial (default 8 with --perturb)")
    tuning.add_argument("--statistic", choices=["mean", "p90", "worst"],
                        help="of the objective over the draws (default mean)")  # fmt: skip
    tuning.add_argument("--sampler", choices=["tpe", "cmaes"], help="default tpe")
    tuning.add_argument("--trials", type=int, help="trials (default 30)")
    tuning.add_argument("--seed", type=int, help="seed of the sampler and the draws (default 0)")
    tuning.add_argument("--no-pruning", action="store_true",
                        help="run every trial to the end")  # fmt: skip
    tuning.add_argument(
        "--held-out-draws",
        type=int,
        metavar="N",
        help="draws the tuned law is compared on (default max(4, 2 x draws))",
    )
    tuning.add_argument(
        "--workers",
        type=int,
        default=1,
        help="parallel runs (default 1: in-process, pruned between draws)",
    )
    tuning.add_argument("--backend", choices=["local", "ray"], default="local")
    tuning.add_argument("--address", help="address of a running Ray cluster (ray backend)")
    tuning.add_argument("--resume", action="store_true", help="continue the study in --out")
    tuning.add_argument("--no-report", action="store_true", help="leave out the HTML report")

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
        "--no-safety", action="store_true",
        help="run the law without the safety layer (no limits, trips or brakes)",
    )  # fmt: skip
    realtime.add_argument(
        "--remote", action="store_true",
        help="run against a robot server process over a UDP link on loopback (1 kHz)",
    )  # fmt: skip
    realtime.add_argument("--loss", type=float, default=0.0, help="injected packet loss [0-1]")
    realtime.add_argument(
        "--server-port", type=int, metavar="PORT",
        help="with --remote: use the robot server already listening on this 127.0.0.1 port "
        "instead of starting one",
    )  # fmt: skip
    realtime.add_argument(
        "--key-file", metavar="PATH",
        help="that server's key file, made with `python -m roboctl.runtime.robot_server "
        "--new-key-file PATH`",
    )  # fmt: skip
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
    training.add_argument("--envs", type=int, default=1, metavar="N",
                          help="environment copies stepped together (default 1)")  # fmt: skip
    # Plain strings: the EnvBackend enum lives in roboctl.learning, too heavy for the parser.
    training.add_argument(
        "--backend", choices=["single", "cpu", "gpu"], default="single",
        help="single: one environment per copy (rigid-body physics); cpu: all copies in one "
        "batched MuJoCo plant on MuJoCo's thread pool; gpu: all copies on MuJoCo Warp on a "
        "CUDA device, PPO by skrl (needs the rl and gpu extras)",
    )  # fmt: skip
    training.add_argument(
        "--device", metavar="DEVICE",
        help="Warp device of --backend gpu: cuda (default), cuda:N, or cpu (the same code on "
        "Warp's CPU device: slow, for checks)",
    )  # fmt: skip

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
        "--trust-policy-code", action="store_true",
        help="let stable-baselines3 unpickle a .zip policy archive, which runs any code in it; "
        "only for archives you trust (folders from `roboctl train` never need it)",
    )  # fmt: skip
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
    flag("controller", f"one of: {', '.join(LAWS)} (default: pd_gravity, or "
         "cartesian_impedance with --task)")  # fmt: skip
    flag("duration", "simulated time [s]", type=float)
    flag("seed", "seed of every random draw", type=int)
    flag("plant", "mujoco (realistic) or rigid (exact model)", choices=[k.value for k in PlantKind])
    flag("timestep", "plant timestep [s]", type=float)
    flag("no_friction", "simulate frictionless joints", action="store_const", const=True)
    flag("no_safety", "run without the safety layer (recorded in the log)",
         action="store_const", const=True)  # fmt: skip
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
