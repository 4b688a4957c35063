"""CSV export: one file, a header row of ``name [unit]`` cells, one row per tick.

Columns, in this order: every RunLog series (``t``, ``q``, ``v``, ``q_measured``, …,
``wrench_measured``), vector series expanded per component, then the extras. Cell names:

* ``t [s]``, ``compute_time [s]``: scalar series.
* ``q_measured.joint1 [rad]``: a joint series, one column per joint (the log's joint names).
* ``task_position_ref.x [m]``, ``task_normal.z [1]``, ``task_rotation_ref.r12 [1]``
  (row-major 3×3, rows and columns counted from 1), ``wrench.fx [N]`` … ``wrench.tz [N·m]``.
* ``extras.NAME [?]`` (one value per tick) or ``extras.NAME[i] [?]`` / ``extras.NAME[i,j] [?]``
  (indices from 0): a controller's own series, whose unit the log does not record.

Numbers are written with ``repr`` (the shortest text that reads back as the same float64), so
:func:`read_csv` returns the series bit for bit. NaN is written as an empty cell (spreadsheets
and PlotJuggler read it as "no value"); infinities as ``inf``/``-inf``. The run's metadata is
not in the CSV (the MCAP and rosbag2 exports and the ``.npz`` log carry it); the file is UTF-8.
"""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np

from roboctl.logs.messages import LogExportError, joint_names
from roboctl.models.robot_model import RobotModel
from roboctl.runtime.run_log import _SERIES, RunLog
from roboctl.types import FloatArray

_XYZ = ("x", "y", "z")
_WRENCH = (("fx", "N"), ("fy", "N"), ("fz", "N"), ("tx", "N·m"), ("ty", "N·m"), ("tz", "N·m"))
_ROTATION = tuple(f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3))
_JOINT_UNITS = {
    "q": "rad",
    "v": "rad/s",
    "q_measured": "rad",
    "v_measured": "rad/s",
    "q_estimated": "rad",
    "v_estimated": "rad/s",
    "q_ref": "rad",
    "v_ref": "rad/s",
    "a_ref": "rad/s²",
    "tau": "N·m",
    "tau_applied": "N·m",
}
_SCALARS = {"t": "s", "compute_time": "s"}
_EXTRAS = "extras."
_HEADER = re.compile(r"^(?P<name>.+) \[(?P<unit>[^\]]*)\]$")
_INDEX = re.compile(r"^(?P<name>.*)\[(?P<index>\d+(?:,\d+)*)\]$")


def _components(series: str, names: list[str]) -> list[tuple[str, str]]:
    if series in _JOINT_UNITS:
        return [(name, _JOINT_UNITS[series]) for name in names]
    if series in ("task_position_ref", "task_normal"):
        return [(c, "m" if series == "task_position_ref" else "1") for c in _XYZ]
    if series == "task_rotation_ref":
        return [(c, "1") for c in _ROTATION]
    if series in ("task_wrench_ref", "wrench", "wrench_measured"):
        return list(_WRENCH)
    raise AssertionError(series)


def _cell(value: float) -> str:
    return "" if math.isnan(value) else repr(value)


def columns(log: RunLog, model: RobotModel | None = None) -> tuple[list[str], FloatArray]:
    """The CSV header cells and the (ticks, columns) table of ``log``."""
    names = joint_names(log, model)
    header: list[str] = []
    blocks: list[FloatArray] = []
    steps = log.steps
    for series in _SERIES:
        values = np.asarray(getattr(log, series), dtype=np.float64)
        if series in _SCALARS:
            header.append(f"{series} [{_SCALARS[series]}]")
            blocks.append(values.reshape(steps, 1))
            continue
        parts = _components(series, names)
        if values.shape != (steps, len(parts)):
            raise LogExportError(
                f"log series {series} has shape {values.shape}, expected {(steps, len(parts))}"
            )
        header.extend(f"{series}.{c} [{unit}]" for c, unit in parts)
        blocks.append(values)
    for name, extra in log.extras.items():
        values = np.asarray(extra, dtype=np.float64)
        if values.ndim == 0 or values.shape[0] != steps:
            raise LogExportError(
                f"extra series {name!r} has shape {values.shape}, not one row/tick"
            )
        if values.ndim == 1:
            header.append(f"{_EXTRAS}{name} [?]")
            blocks.append(values.reshape(steps, 1))
            continue
        for index in np.ndindex(*values.shape[1:]):
            header.append(f"{_EXTRAS}{name}[{','.join(map(str, index))}] [?]")
        blocks.append(values.reshape(steps, -1))
    return header, np.hstack(blocks) if blocks else np.empty((steps, 0))


def write_csv(
    log: RunLog, path: Path, *, model: RobotModel | None = None, decimation: int = 1
) -> Path:
    """Write ``log`` (every ``decimation``-th tick) as the CSV file ``path`` (replaced).

    Raises:
        LogExportError: If ``path`` is a folder.
    """
    if path.is_dir():
        raise LogExportError(f"{str(path)!r} is a folder; a CSV log is one file: name a file")
    header, table = columns(log, model)
    with path.open("w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        cell = _cell
        writer.writerows([cell(x) for x in row] for row in table[::decimation].tolist())
    return path


def read_csv(path: str | Path) -> RunLog:
    """Read a CSV written by :func:`write_csv` back into a RunLog (no metadata).

    Only numbers are parsed (no code runs). Raises:
        LogExportError: If the file is missing or not a roboctl CSV log.
    """
    path = Path(path)
    if not path.is_file():
        raise LogExportError(f"CSV log {str(path)!r} does not exist")
    with path.open(newline="", encoding="utf-8") as stream:
        reader = csv.reader(stream)
        try:
            header = next(reader)
        except StopIteration:
            raise LogExportError(f"{str(path)!r} is empty, not a roboctl CSV log") from None
        try:
            rows = [[float(c) if c else math.nan for c in row] for row in reader]
        except ValueError as e:
            raise LogExportError(f"{str(path)!r} has a cell that is not a number: {e}") from e
    table = np.array(rows, dtype=np.float64).reshape(len(rows), len(header))
    groups: dict[str, list[int]] = {}
    extra_shapes: dict[str, tuple[int, ...]] = {}
    for i, cell in enumerate(header):
        match = _HEADER.match(cell)
        if match is None:
            raise LogExportError(f"{str(path)!r}: header cell {cell!r} is not 'name [unit]'")
        name = match["name"]
        if name.startswith(_EXTRAS):
            key = name[len(_EXTRAS) :]
            indexed = _INDEX.match(key)
            if indexed is not None:
                key = indexed["name"]
                index = tuple(int(j) for j in indexed["index"].split(","))
                extra_shapes[key] = tuple(
                    max(a, b + 1) for a, b in zip(extra_shapes.get(key, index), index, strict=True)
                )
            groups.setdefault(_EXTRAS + key, []).append(i)
        else:
            groups.setdefault(name.split(".", 1)[0], []).append(i)
    missing = [s for s in _SERIES if s not in groups]
    if missing:
        raise LogExportError(
            f"{str(path)!r} is not a roboctl CSV log: it lacks {', '.join(missing)}"
        )
    arrays = {
        s: table[:, groups[s][0]].copy() if s in _SCALARS else table[:, groups[s]].copy()
        for s in _SERIES
    }
    extras: dict[str, FloatArray] = {}
    for key, cols in groups.items():
        if key.startswith(_EXTRAS):
            name = key[len(_EXTRAS) :]
            values = table[:, cols].copy()
            shape = extra_shapes.get(name)
            extras[name] = values[:, 0] if shape is None else values.reshape(len(rows), *shape)
    return RunLog(**arrays, extras=extras, metadata={})
