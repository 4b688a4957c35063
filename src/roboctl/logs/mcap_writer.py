"""MCAP export: ROS 2 profile, ``ros2msg`` schemas, CDR messages (readable by Foxglove,
PlotJuggler, ``ros2 bag`` with the MCAP storage plugin and ``mcap-ros2-support``)."""

from __future__ import annotations

from pathlib import Path

from mcap.writer import CompressionType, Writer

from roboctl import __version__
from roboctl.logs.messages import LogExportError, MessagePlan, message_definition

#: Name of the MCAP metadata record holding the run's metadata.
METADATA_NAME = "roboctl"


def write_mcap(plan: MessagePlan, path: Path) -> Path:
    """Write ``plan``'s messages to the MCAP file ``path`` (replaced if it exists).

    Every message's log and publish time is its header stamp (the tick time [ns]). Chunks are
    LZ4-compressed (the compressor ``mcap`` ships with).

    Raises:
        LogExportError: If ``path`` is a folder.
    """
    if path.is_dir():
        raise LogExportError(f"{str(path)!r} is a folder; an MCAP log is one file: name a file")
    with path.open("wb") as stream:
        writer = Writer(stream, compression=CompressionType.LZ4)
        writer.start(profile="ros2", library=f"roboctl {__version__}")
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for topic in plan.topics:
            if topic.msgtype not in schemas:
                schemas[topic.msgtype] = writer.register_schema(
                    name=topic.msgtype,
                    encoding="ros2msg",
                    data=message_definition(topic.msgtype).encode(),
                )
            channels[topic.name] = writer.register_channel(
                topic=topic.name, message_encoding="cdr", schema_id=schemas[topic.msgtype]
            )
        sequence: dict[str, int] = dict.fromkeys(channels, 0)
        for topic, ns, data in plan.messages():
            writer.add_message(
                channel_id=channels[topic.name],
                log_time=ns,
                publish_time=ns,
                sequence=sequence[topic.name],
                data=data,
            )
            sequence[topic.name] += 1
        writer.add_metadata(METADATA_NAME, plan.metadata)
        writer.finish()  # type: ignore[no-untyped-call]
    return path
