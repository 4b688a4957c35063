"""``export_log``: one entry point for every log format."""

from __future__ import annotations

import logging
import sys
from enum import Enum
from pathlib import Path

from roboctl.errors import RoboctlError, UnknownName
from roboctl.logs.csv_writer import write_csv
from roboctl.logs.mcap_writer import write_mcap
from roboctl.logs.messages import MessagePlan
from roboctl.logs.rosbag2_writer import write_rosbag2
from roboctl.models.robot_model import RobotModel
from roboctl.runtime.run_log import RunLog

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

_logger = logging.getLogger(__name__)


class LogFormat(Enum):
    """Formats a run log is exported to."""

    MCAP = "mcap"
    ROSBAG2 = "rosbag2"
    CSV = "csv"


def parse_format(name: str | LogFormat) -> LogFormat:
    """The format called ``name`` (``"mcap"``, ``"rosbag2"``, ``"csv"``; case-insensitive).

    Raises:
        UnknownName: For another name (the message lists the formats).
    """
    if isinstance(name, LogFormat):
        return name
    try:
        return LogFormat(str(name).strip().lower())
    except ValueError:
        raise UnknownName("log format", str(name), [f.value for f in LogFormat]) from None


def default_path(run_path: str | Path, format: LogFormat | str) -> Path:
    """Where ``roboctl log convert`` puts an export of ``run_path`` by default.

    ``run.npz`` → ``run.mcap``, ``run.csv``, or the folder ``run_rosbag2``.
    """
    run_path, fmt = Path(run_path), parse_format(format)
    if fmt is LogFormat.ROSBAG2:
        return run_path.with_name(run_path.stem + "_rosbag2")
    return run_path.with_suffix("." + fmt.value)


def model_for_log(log: RunLog) -> RobotModel | None:
    """The robot model a saved run was made with, rebuilt from its metadata, or ``None``.

    From ``metadata["scenario"]`` (the scenario's TOML text: robot file, locked joints, tool
    frame as the run had them), else from ``metadata["robot"]`` (a built-in name or a file);
    ``None`` for a log that names no robot, or whose robot cannot be loaded here (logged at
    WARNING) or does not have the log's joint count.
    """
    from roboctl.experiments.scenario import Scenario
    from roboctl.models.builtin import robot_description

    n = log.q.shape[1] if log.q.ndim == 2 else 0
    text, robot = log.metadata.get("scenario"), log.metadata.get("robot")
    try:
        if isinstance(text, str):
            model = Scenario.from_dict(tomllib.loads(text)).robot.description().build_model()
        elif isinstance(robot, str):
            model = robot_description(robot).build_model()
        else:
            return None
    except (RoboctlError, OSError, ValueError, KeyError) as e:
        _logger.warning("no robot model for the export (no /tf, no /tool_pose): %s", e)
        return None
    return model if model.dof == n else None


def export_log(
    log: RunLog,
    path: str | Path,
    format: LogFormat | str,
    *,
    model: RobotModel | None = None,
    decimation: int = 1,
) -> Path:
    """Write ``log`` to ``path`` in ``format``; returns the path written.

    Args:
        log: The run log.
        path: The MCAP or CSV file (replaced if it exists), or the rosbag2 folder (must not
            exist, or be empty).
        format: :class:`LogFormat` or its name.
        model: The robot model; with it the ROS exports also carry ``/tool_pose`` and ``/tf``
            (every link frame, for a 3-D view of the robot), and the CSV its joint names.
        decimation: Keep every ``decimation``-th tick, from the first (1: all). Message
            stamps stay the tick times [s].

    Raises:
        UnknownName: For an unknown format.
        LogExportError: For a decimation below 1, or a path of the wrong kind (a folder for
            MCAP/CSV, a file or non-empty folder for rosbag2).
    """
    fmt = parse_format(format)
    path = Path(path)
    plan = MessagePlan(log, model, decimation)  # validates decimation and joint names
    if fmt is LogFormat.CSV:
        return write_csv(log, path, model=model, decimation=decimation)
    if fmt is LogFormat.MCAP:
        return write_mcap(plan, path)
    return write_rosbag2(plan, path)
