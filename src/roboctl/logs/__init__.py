"""Run logs in the formats of the field: MCAP and rosbag2 with ROS 2 messages, and CSV.

``export_log(log, path, LogFormat.MCAP, model=model)`` writes a file Foxglove, PlotJuggler and
``ros2 bag`` open; :func:`read_csv` reads a CSV export back. Reading any export never runs code.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from roboctl._lazy import lazy_exports

if TYPE_CHECKING:
    from roboctl.logs.csv_writer import read_csv
    from roboctl.logs.export import LogFormat, default_path, export_log, model_for_log, parse_format
    from roboctl.logs.messages import LogExportError, MessagePlan, Topic

__all__ = [
    "LogExportError",
    "LogFormat",
    "MessagePlan",
    "Topic",
    "default_path",
    "export_log",
    "model_for_log",
    "parse_format",
    "read_csv",
]

lazy_exports(__name__, __file__)
