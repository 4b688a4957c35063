"""MCAP export read back with the MCAP reader and the ROS 2 decoders of mcap-ros2-support."""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from roboctl.logs import LogFormat, export_log
from tests.logs.expected import check_message, expected_topics, stamp_ns

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


def read_mcap(path: Path) -> tuple[dict[str, list[tuple[int, Any]]], dict[str, str], Any]:
    """Topic → [(log time [ns], decoded message)], the roboctl metadata record, the summary."""
    by_topic: dict[str, list[tuple[int, Any]]] = defaultdict(list)
    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema is not None
            assert schema.encoding == "ros2msg"
            assert channel.message_encoding == "cdr"
            by_topic[channel.topic].append((message.log_time, decoded))
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        summary = reader.get_summary()
        header = reader.get_header()
    assert header.profile == "ros2"
    return dict(by_topic), metadata["roboctl"], summary


@pytest.mark.parametrize("decimation", [1, 10])
@pytest.mark.parametrize("run_name", ["press_run", "joint_run"])
def test_mcap_messages_equal_the_log(run_name, decimation, request, tmp_path):
    log, model = request.getfixturevalue(run_name)
    path = export_log(
        log, tmp_path / "run.mcap", LogFormat.MCAP, model=model, decimation=decimation
    )
    by_topic, _, summary = read_mcap(path)
    expected = expected_topics(log, model, decimation)
    assert set(by_topic) == set(expected)
    names = log.metadata["joint_names"]
    for topic, ticks in expected.items():
        messages = by_topic[topic]
        assert len(messages) == len(ticks), topic
        for k, (log_time, message) in zip(ticks, messages, strict=True):
            assert abs(log_time - log.t[k] * 1e9) <= 1.0  # the tick time to the nanosecond
            if hasattr(message, "header"):
                assert stamp_ns(message.header) == log_time
            check_message(topic, message, k, log, model, names)
    assert summary.statistics.message_count == sum(len(t) for t in expected.values())


def test_the_press_run_has_every_topic(press_run, tmp_path):
    """The press has a sensor and task references: every topic of the export is there."""
    log, model = press_run
    by_topic, _, _ = read_mcap(export_log(log, tmp_path / "run.mcap", "mcap", model=model))
    assert len(by_topic["/wrench"]) == log.steps
    assert len(by_topic["/tool_pose/target"]) == log.steps
    assert {"/tf", "/tool_pose"} <= set(by_topic)


def test_without_a_model_there_is_no_tf_nor_tool_pose(joint_run, tmp_path):
    log, _ = joint_run
    by_topic, _, _ = read_mcap(export_log(log, tmp_path / "run.mcap", "mcap"))
    assert set(by_topic) == set(expected_topics(log, None))
    assert "/tf" not in by_topic
    assert "/wrench" not in by_topic


def test_mcap_metadata_records_the_run(press_run, tmp_path):
    log, model = press_run
    _, metadata, _ = read_mcap(export_log(log, tmp_path / "run.mcap", "mcap", model=model))
    assert metadata["robot"] == "panda"
    assert json.loads(metadata["joint_names"]) == log.metadata["joint_names"]
    assert metadata["controller"] == log.metadata["controller"]
    assert json.loads(metadata["gains"]) == log.metadata["gains"]
    assert metadata["roboctl_version"] == log.metadata["roboctl_version"]
    assert tomllib.loads(metadata["scenario"]) == tomllib.loads(log.metadata["scenario"])
    assert json.loads(metadata["run_metadata"]) == log.metadata
