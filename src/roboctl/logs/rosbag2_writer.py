"""rosbag2 export: a bag folder (``metadata.yaml`` + one SQLite3 database), written by
``rosbags``; ``ros2 bag info``/``play`` read it with the default ``sqlite3`` storage plugin."""

from __future__ import annotations

from pathlib import Path
from typing import Final

from rosbags.rosbag2 import StoragePlugin, Writer

from roboctl.logs.messages import LogExportError, MessagePlan, typestore

#: rosbag2 metadata version written (the format of ROS 2 Iron and Jazzy; rosbags writes 8 or 9).
#: 8 keeps the QoS profiles as one YAML string, the older form (9 made it a list), so older
#: ``ros2 bag`` releases parse more of it.
BAG_VERSION: Final = 8


def write_rosbag2(plan: MessagePlan, path: Path) -> Path:
    """Write ``plan``'s messages to the new rosbag2 folder ``path``.

    The run's metadata goes to ``custom_data`` in ``metadata.yaml`` (string values,
    JSON-encoded where not already strings). Message times are the tick times [ns].

    Raises:
        LogExportError: If ``path`` is a file or a folder that is not empty.
    """
    if path.is_file():
        raise LogExportError(
            f"{str(path)!r} is a file; a rosbag2 log is a folder: name a folder that does not exist"
        )
    if path.is_dir():
        if any(path.iterdir()):
            raise LogExportError(
                f"rosbag2 folder {str(path)!r} already exists and is not empty: "
                "remove it or name another folder"
            )
        path.rmdir()
    store = typestore()
    writer = Writer(path, version=BAG_VERSION, storage_plugin=StoragePlugin.SQLITE3)
    for key, value in plan.metadata.items():
        writer.set_custom_data(key, value)
    writer.open()
    try:
        connections = {
            topic.name: writer.add_connection(topic.name, topic.msgtype, typestore=store)
            for topic in plan.topics
        }
        for topic, ns, data in plan.messages():
            writer.write(connections[topic.name], ns, data)
    except BaseException:
        writer.abort()
        raise
    writer.close()
    return path
