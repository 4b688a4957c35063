"""export_log's argument errors: one line, saying what is wrong and how to fix it."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from roboctl.errors import UnknownName
from roboctl.logs import (
    LogExportError,
    LogFormat,
    MessagePlan,
    default_path,
    export_log,
    model_for_log,
    parse_format,
)
from roboctl.runtime.run_log import RunLog


def test_unknown_format_lists_the_formats(joint_run, tmp_path):
    with pytest.raises(UnknownName, match="unknown log format 'bag'; known: csv, mcap, rosbag2"):
        export_log(joint_run.log, tmp_path / "x", "bag")
    assert parse_format("MCAP") is LogFormat.MCAP
    assert parse_format(LogFormat.CSV) is LogFormat.CSV


@pytest.mark.parametrize("decimation", [0, -3, 1.5, True])
@pytest.mark.parametrize("fmt", list(LogFormat))
def test_decimation_below_one_is_refused(joint_run, tmp_path, fmt, decimation):
    with pytest.raises(LogExportError, match="decimation must be an integer >= 1"):
        export_log(joint_run.log, tmp_path / "x", fmt, decimation=decimation)
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("fmt", [LogFormat.MCAP, LogFormat.CSV])
def test_a_file_format_refuses_a_folder(joint_run, tmp_path, fmt):
    with pytest.raises(LogExportError, match=r"is a folder; an? .* log is one file"):
        export_log(joint_run.log, tmp_path, fmt)


def test_rosbag2_refuses_a_file(joint_run, tmp_path):
    file = tmp_path / "bag"
    file.write_text("")
    with pytest.raises(LogExportError, match="is a file; a rosbag2 log is a folder"):
        export_log(joint_run.log, file, LogFormat.ROSBAG2)


def test_messages_are_one_line(joint_run, tmp_path):
    for call in (
        lambda: export_log(joint_run.log, tmp_path, "mcap"),
        lambda: export_log(joint_run.log, tmp_path / "x", "mcap", decimation=0),
        lambda: export_log(joint_run.log, tmp_path / "x", "nope"),
    ):
        with pytest.raises(Exception) as info:  # noqa: PT011 - each call raises its own type
            call()
        assert "\n" not in str(info.value)


def test_default_paths():
    assert default_path("runs/a.npz", "mcap") == Path("runs/a.mcap")
    assert default_path("runs/a.npz", "csv") == Path("runs/a.csv")
    assert default_path("runs/a.npz", "rosbag2") == Path("runs/a_rosbag2")


def test_an_existing_file_is_replaced(joint_run, tmp_path):
    path = tmp_path / "run.mcap"
    path.write_bytes(b"old")
    export_log(joint_run.log, path, "mcap")
    assert path.read_bytes()[:8] == b"\x89MCAP0\r\n"


def test_the_model_is_rebuilt_from_a_saved_run(press_run, joint_run, tmp_path):
    """A saved run's metadata (its scenario TOML) rebuilds the model it was made with."""
    for log, model in (press_run, joint_run):
        saved = RunLog.load(log.save(tmp_path / "run.npz"))
        rebuilt = model_for_log(saved)
        assert rebuilt is not None
        assert rebuilt.joint_names == model.joint_names
        assert rebuilt.tool_frame == model.tool_frame
        q = log.q[-1]
        assert rebuilt.frame_pose(q).isApprox(model.frame_pose(q), 0.0)
    bare = dataclasses.replace(joint_run.log, metadata={})
    assert model_for_log(bare) is None


def test_a_model_of_another_robot_is_refused(press_run, joint_run, tmp_path):
    with pytest.raises(LogExportError, match="the model has 2 joints but the log has 7"):
        export_log(press_run.log, tmp_path / "x.mcap", "mcap", model=joint_run.model)


def test_joint_names_fall_back_to_the_model_then_numbers(joint_run):
    log, model = joint_run
    bare = dataclasses.replace(log, metadata={})
    assert MessagePlan(bare, model).joint_names == list(model.joint_names)
    assert MessagePlan(bare).joint_names == ["joint1", "joint2"]
