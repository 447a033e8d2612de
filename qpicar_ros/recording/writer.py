"""Writing ROS 2 messages (CDR bytes) to an MCAP file the ROS tools read (no ROS needed).

    with McapRecording("run.mcap") as rec:                    # refuses an existing file (overwrite=True replaces it)
        ch = rec.add_topic("/sonar/front", "sensor_msgs/msg/Range", full_definition("sensor_msgs/msg/Range"))
        rec.write(ch, cdr_bytes, log_time_ns)
    # run.mcap now exists, complete: chunk index, statistics, summary

The layout is the MCAP `ros2` profile as rosbag2's MCAP storage writes it: schema encoding `ros2msg` with the
complete concatenated message definition (qpicar_ros.ros.msgdefs), message encoding `cdr`, the publishers'
QoS in each channel's `offered_qos_profiles`, so `ros2 bag info/play FILE.mcap`, Foxglove, rosbags and
mcap-ros2-support read it. The file is written under a hidden temporary name beside the target and renamed
to it only once the summary is on disk: a reader never sees a half-written recording under the real name,
and a recording killed with -9 leaves only the temporary file.
"""
import os
import secrets
from collections import Counter
from pathlib import Path

from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from qpicar_ros.core.atomic_io import publish_file

COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


class McapRecording:
    def __init__(self, path, *, overwrite: bool = False, compression: str = "zstd", chunk_size: int = 1024 * 1024):
        self.path = Path(path)
        self.overwrite = overwrite
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"{self.path} exists: not overwritten (choose another name or allow overwriting)")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # Not mkstemp: its 0600 would stick to the finished file; O_EXCL with 0666 leaves the rest to the umask.
        self.partial_path = self.path.parent / f".{self.path.name}.{os.getpid()}.{secrets.token_hex(4)}.partial"
        fd = os.open(self.partial_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        self._file = os.fdopen(fd, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=COMPRESSIONS[compression])
        self._writer.start(profile="ros2", library=f"qpicar_ros; {LIBRARY_IDENTIFIER}")
        self._schemas: dict[str, int] = {}  # type name -> schema id
        self.channels: dict[str, int] = {}  # topic -> channel id
        self.types: dict[str, str] = {}  # topic -> type name
        self.counts: Counter = Counter()  # channel id -> messages written
        self.closed = False

    def add_topic(self, topic: str, type_name: str, definition: str, offered_qos_profiles: str = "") -> int:
        """Register a topic (once) and its type's schema (once per type); returns the channel id for write()."""
        if topic in self.channels:
            if self.types[topic] != type_name:
                raise ValueError(f"{topic} is already recorded as {self.types[topic]}, not {type_name}")
            return self.channels[topic]
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(type_name, SchemaEncoding.ROS2,
                                                                    definition.encode())
        channel = self._writer.register_channel(topic, MessageEncoding.CDR, self._schemas[type_name],
                                                {"offered_qos_profiles": offered_qos_profiles})
        self.channels[topic], self.types[topic] = channel, type_name
        return channel

    def write(self, channel: int, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """One message: its CDR bytes as received, the time it was received (ns) and, if known, published."""
        self._writer.add_message(channel, log_time_ns, data, log_time_ns if publish_time_ns is None
                                 else publish_time_ns)
        self.counts[channel] += 1

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def close(self) -> Path:
        """Write the index and summary, sync, and give the file its name; returns the path. Idempotent."""
        if self.closed:
            return self.path
        self.closed = True
        try:
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
        finally:
            self._file.close()
        publish_file(self.partial_path, self.path, self.overwrite)
        return self.path

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        # Also on an exception (Ctrl-C included): everything received so far ends up in a complete file.
        self.close()
