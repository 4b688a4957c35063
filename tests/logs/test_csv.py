"""CSV export: a header of names with units, one row per tick, exact round trip."""

from __future__ import annotations

import csv
import dataclasses
import math

import numpy as np
import pytest

from roboctl.logs import LogExportError, export_log, read_csv
from roboctl.runtime.run_log import _SERIES, RunLog


def _without_metadata(log: RunLog) -> RunLog:
    return dataclasses.replace(log, metadata={})


@pytest.mark.parametrize("run_name", ["press_run", "joint_run"])
def test_csv_round_trips_exactly(run_name, request, tmp_path):
    log, model = request.getfixturevalue(run_name)
    back = read_csv(export_log(log, tmp_path / "run.csv", "csv", model=model))
    # RunLog equality is bit-exact per series (NaN equal to NaN): repr floats read back exactly.
    assert back == _without_metadata(log)


def test_csv_header_names_and_units(press_run, tmp_path):
    log, model = press_run
    path = export_log(log, tmp_path / "run.csv", "csv", model=model)
    with path.open(newline="", encoding="utf-8") as stream:
        rows = list(csv.reader(stream))
    header = rows[0]
    assert header[0] == "t [s]"
    assert "q_measured.joint1 [rad]" in header
    assert "v_ref.joint7 [rad/s]" in header
    assert "tau_applied.joint3 [N·m]" in header
    assert "wrench_measured.fz [N]" in header
    assert "wrench.tz [N·m]" in header
    assert "task_position_ref.x [m]" in header
    assert "task_rotation_ref.r33 [1]" in header
    assert "compute_time [s]" in header
    n = log.q.shape[1]
    assert len(header) == 2 + 11 * n + 3 + 9 + 6 + 3 + 6 + 6
    assert len(rows) == 1 + log.steps
    assert all(len(row) == len(header) for row in rows)


def test_nan_is_an_empty_cell_and_extras_keep_their_shape(joint_run, tmp_path):
    log, _ = joint_run
    steps = log.steps
    extras = {
        "theta": np.arange(steps * 6, dtype=float).reshape(steps, 2, 3) / 7.0,
        "gain": np.full(steps, math.pi),
    }
    log = dataclasses.replace(log, extras=extras)
    path = export_log(log, tmp_path / "run.csv", "csv")
    header, first = list(csv.reader(path.open(encoding="utf-8")))[:2]
    column = header.index("task_normal.x [1]")
    assert np.isnan(log.task_normal[0, 0])
    assert first[column] == ""
    assert "extras.theta[1,2] [?]" in header
    assert "extras.gain [?]" in header
    back = read_csv(path)
    assert back == _without_metadata(log)
    assert back.extras["theta"].shape == (steps, 2, 3)


def test_csv_decimation_keeps_every_nth_tick(press_run, tmp_path):
    log, model = press_run
    back = read_csv(export_log(log, tmp_path / "run.csv", "csv", model=model, decimation=10))
    assert back.steps == len(range(0, log.steps, 10))
    for name in _SERIES:
        np.testing.assert_array_equal(getattr(back, name), getattr(log, name)[::10])


def test_read_csv_rejects_files_that_are_not_roboctl_logs(tmp_path):
    missing = tmp_path / "none.csv"
    with pytest.raises(LogExportError, match="does not exist"):
        read_csv(missing)
    other = tmp_path / "other.csv"
    other.write_text("a [s],b [m]\n1,2\n")
    with pytest.raises(LogExportError, match="not a roboctl CSV log: it lacks t, q"):
        read_csv(other)
    code = tmp_path / "code.csv"
    code.write_text("t [s]\n__import__('os')\n")
    with pytest.raises(LogExportError, match="not a number"):
        read_csv(code)
