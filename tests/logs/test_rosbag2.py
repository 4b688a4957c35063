"""rosbag2 export read back with rosbags: its reader and its typestore's CDR deserialiser."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML

from roboctl.logs import LogExportError, LogFormat, export_log
from tests.logs.expected import check_message, expected_topics, stamp_ns


def read_bag(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """Topic → [(bag time [ns], deserialised message)]."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    by_topic: dict[str, list[tuple[int, Any]]] = defaultdict(list)
    with Reader(path) as reader:
        for connection in reader.connections:
            assert connection.msgcount == len(list(reader.messages([connection])))
        for connection, timestamp, raw in reader.messages():
            message = store.deserialize_cdr(raw, connection.msgtype)
            by_topic[connection.topic].append((timestamp, message))
    return dict(by_topic)


def bag_info(path: Path) -> dict[str, Any]:
    """``metadata.yaml``'s bag information, read with a safe loader."""
    info: dict[str, Any] = YAML(typ="safe").load((path / "metadata.yaml").read_text())
    return dict(info["rosbag2_bagfile_information"])


@pytest.mark.parametrize("decimation", [1, 10])
@pytest.mark.parametrize("run_name", ["press_run", "joint_run"])
def test_rosbag2_messages_equal_the_log(run_name, decimation, request, tmp_path):
    log, model = request.getfixturevalue(run_name)
    path = export_log(log, tmp_path / "bag", LogFormat.ROSBAG2, model=model, decimation=decimation)
    by_topic = read_bag(path)
    expected = expected_topics(log, model, decimation)
    assert set(by_topic) == set(expected)
    names = log.metadata["joint_names"]
    for topic, ticks in expected.items():
        messages = sorted(by_topic[topic], key=lambda m: m[0])
        assert len(messages) == len(ticks), topic
        for k, (timestamp, message) in zip(ticks, messages, strict=True):
            assert abs(timestamp - log.t[k] * 1e9) <= 1.0  # the tick time to the nanosecond
            if hasattr(message, "header"):
                assert stamp_ns(message.header) == timestamp
            check_message(topic, message, k, log, model, names)


def test_the_bag_is_sqlite3_with_the_run_metadata(press_run, tmp_path):
    log, model = press_run
    path = export_log(log, tmp_path / "bag", "rosbag2", model=model)
    info = bag_info(path)
    assert info["storage_identifier"] == "sqlite3"
    assert [f.suffix for f in path.iterdir() if f.name != "metadata.yaml"] == [".db3"]
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]
    }
    assert counts == {topic: len(ticks) for topic, ticks in expected_topics(log, model).items()}
    custom = info["custom_data"]
    assert custom["robot"] == "panda"
    assert json.loads(custom["joint_names"]) == log.metadata["joint_names"]
    assert custom["controller"] == log.metadata["controller"]
    assert json.loads(custom["gains"]) == log.metadata["gains"]
    assert custom["scenario"] == log.metadata["scenario"]
    assert custom["roboctl_version"] == log.metadata["roboctl_version"]
    assert json.loads(custom["run_metadata"]) == log.metadata


def test_mcap_and_rosbag2_carry_the_same_messages(press_run, tmp_path):
    """Both ROS exports store the same CDR bytes (one message builder)."""
    from mcap.reader import make_reader

    log, model = press_run
    mcap_path = export_log(log, tmp_path / "run.mcap", "mcap", model=model, decimation=7)
    bag_path = export_log(log, tmp_path / "bag", "rosbag2", model=model, decimation=7)
    with mcap_path.open("rb") as stream:
        from_mcap = sorted(
            (c.topic, m.log_time, bytes(m.data)) for _, c, m in make_reader(stream).iter_messages()
        )
    with Reader(bag_path) as reader:
        from_bag = sorted((c.topic, t, bytes(raw)) for c, t, raw in reader.messages())
    assert from_mcap == from_bag


def test_an_existing_bag_is_not_overwritten(joint_run, tmp_path):
    log, _ = joint_run
    path = export_log(log, tmp_path / "bag", "rosbag2")
    with pytest.raises(LogExportError, match="already exists and is not empty"):
        export_log(log, path, "rosbag2")
    (tmp_path / "empty").mkdir()
    assert read_bag(export_log(log, tmp_path / "empty", "rosbag2"))  # an empty folder is fine
