"""rosbag2 bags with MCAP storage: write, read and recover (no ROS install needed).

A bag is a directory holding ``metadata.yaml`` (rosbag2 metadata format version 9, as
ROS 2 Jazzy writes it) and one ``<dir>_0.mcap`` file with the ``ros2`` MCAP profile: one
``ros2msg`` schema per message type, one ``cdr`` channel per topic carrying the publishers'
offered QoS profiles and the type hash, messages stamped with their log (receive) time.
``ros2 bag play``, ``ros2 bag info`` and ``rosbags`` read these bags.

Writing goes through ``mcap.writer.Writer`` rather than ``rosbags.rosbag2.Writer`` so the
chunk size and the flush interval are ours: every chunk is written out and flushed to the
operating system at least every ``flush_interval_s``, so a recorder killed with SIGKILL
loses at most about that much data. Such a bag has no summary section and no
``metadata.yaml``; :func:`recover_bag` reads every complete chunk with a streaming reader,
rewrites a clean MCAP file and regenerates ``metadata.yaml``, each file atomically.
"""

from __future__ import annotations

import os
import struct
import tempfile
import threading
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import BinaryIO

import yaml
from mcap.exceptions import EndOfFile, McapError
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.interfaces import Qos
from rosbags.rosbag2 import Reader, ReaderError
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from rosbags.typesys import Stores, get_typestore

from dosoc_ros import __version__
from dosoc_ros.files import FileFormatError, atomic_write_text
from dosoc_ros.units import NS_PER_S

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
STORAGE_ID = "mcap"
ROS_DISTRO = "jazzy"
SERIALIZATION_FORMAT = "cdr"
LIBRARY = f"dosoc_ros-{__version__} (mcap-python)"
#: Default upper bound on the data a SIGKILL loses (seconds of recording).
FLUSH_INTERVAL_S = 0.5
#: Default chunk size in bytes (uncompressed); a chunk is also closed every flush interval.
CHUNK_SIZE_BYTES = 64 * 1024


@lru_cache(maxsize=1)
def typestore():
    """The ROS 2 Jazzy message types known to ``rosbags`` (definitions, hashes, CDR codec)."""
    return get_typestore(Stores.ROS2_JAZZY)


@dataclass(frozen=True)
class BagTopic:
    """One recorded topic: name, type, type definition and the publishers' offered QoS."""

    name: str
    msgtype: str
    msgdef: str
    type_hash: str
    offered_qos: tuple[Qos, ...] = ()
    serialization_format: str = SERIALIZATION_FORMAT

    @classmethod
    def of_type(cls, name: str, msgtype: str, offered_qos: Iterable[Qos] = ()) -> BagTopic:
        """A topic of a message type from the Jazzy type store (definition and hash filled in)."""
        store = typestore()
        if msgtype not in store.types:
            raise FileFormatError(f"topic {name}: message type {msgtype!r} is not a known ROS 2 Jazzy type")
        msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
        return cls(name, msgtype, msgdef, store.hash_rihs01(msgtype), tuple(offered_qos))

    def channel_metadata(self) -> dict[str, str]:
        """The MCAP channel metadata rosbag2 writes: QoS as a YAML string, and the type hash."""
        qos_text = yaml.safe_dump(dump_qos_v9(list(self.offered_qos)), sort_keys=False).strip()
        return {
            "offered_qos_profiles": qos_text if self.offered_qos else "",
            "topic_type_hash": self.type_hash,
        }

    def topic_metadata(self) -> dict:
        """The ``topic_metadata`` entry of ``metadata.yaml``."""
        return {
            "name": self.name,
            "type": self.msgtype,
            "serialization_format": self.serialization_format,
            "offered_qos_profiles": dump_qos_v9(list(self.offered_qos)),
            "type_description_hash": self.type_hash,
        }


@dataclass
class BagStats:
    """Message counts and the log-time span of what has been written."""

    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None

    def add(self, topic: str, log_time_ns: int) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
        self.end_ns = log_time_ns if self.end_ns is None else max(self.end_ns, log_time_ns)

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    @property
    def duration_ns(self) -> int:
        return 0 if self.start_ns is None else self.end_ns - self.start_ns


def bag_metadata(
    topics: Iterable[BagTopic], stats: BagStats, mcap_name: str, custom_data: dict[str, str] | None = None
) -> dict:
    """The ``metadata.yaml`` content (format version 9) for one MCAP file."""
    start = {"nanoseconds_since_epoch": stats.start_ns or 0}
    duration = {"nanoseconds": stats.duration_ns}
    return {
        "rosbag2_bagfile_information": {
            "version": METADATA_VERSION,
            "storage_identifier": STORAGE_ID,
            "duration": duration,
            "starting_time": start,
            "message_count": stats.message_count,
            "topics_with_message_count": [
                {"topic_metadata": t.topic_metadata(), "message_count": stats.counts.get(t.name, 0)}
                for t in topics
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [mcap_name],
            "files": [
                {
                    "path": mcap_name,
                    "starting_time": start,
                    "duration": duration,
                    "message_count": stats.message_count,
                }
            ],
            "custom_data": dict(custom_data) if custom_data else None,
            "ros_distro": ROS_DISTRO,
        }
    }


class _NoAliasDumper(yaml.SafeDumper):
    """Writes repeated values in full (rosbag2 metadata never uses YAML anchors)."""

    def ignore_aliases(self, data) -> bool:
        return True


def _dump(data: dict) -> str:
    return yaml.dump(data, Dumper=_NoAliasDumper, sort_keys=False, default_flow_style=False, width=200)


class McapBagFile:
    """The MCAP half of a bag, written to an open binary stream; not thread-safe on its own."""

    def __init__(self, stream: BinaryIO, chunk_size_bytes: int = CHUNK_SIZE_BYTES, compress: bool = True):
        self._writer = McapWriter(
            stream,
            chunk_size=chunk_size_bytes,
            compression=CompressionType.ZSTD if compress else CompressionType.NONE,
        )
        self._writer.start(profile="ros2", library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.topics: dict[str, BagTopic] = {}
        self.stats = BagStats()

    def add_topic(self, topic: BagTopic) -> None:
        """Register a topic (once); its schema is registered with the first topic of its type."""
        if topic.name in self.topics:
            if self.topics[topic.name].msgtype != topic.msgtype:
                raise ValueError(f"topic {topic.name} already recorded as {self.topics[topic.name].msgtype}")
            return
        if topic.msgtype not in self._schemas:
            self._schemas[topic.msgtype] = self._writer.register_schema(
                topic.msgtype, "ros2msg", topic.msgdef.encode()
            )
        self._channels[topic.name] = self._writer.register_channel(
            topic.name, topic.serialization_format, self._schemas[topic.msgtype], topic.channel_metadata()
        )
        self.topics[topic.name] = topic

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        """Add one serialized message of a registered topic."""
        try:
            channel = self._channels[topic]
        except KeyError:
            raise ValueError(f"topic {topic} was not added to the bag") from None
        seq = self.stats.counts.get(topic, 0)
        publish = log_time_ns if publish_time_ns is None else publish_time_ns
        self._writer.add_message(channel, log_time_ns, bytes(data), publish, sequence=seq % 2**32)
        self.stats.add(topic, log_time_ns)

    def flush(self) -> None:
        """Close the chunk in progress and hand it to the operating system."""
        self._writer.flush()

    def finish(self, metadata_text: str) -> None:
        """Write rosbag2's metadata record, the summary section and the footer."""
        self._writer.add_metadata("rosbag2", {"serialized_metadata": metadata_text})
        self._writer.finish()


class BagWriter:
    """Writes a rosbag2 MCAP bag directory; safe to call from several threads.

    ``flush_interval_s`` bounds how much a SIGKILL loses: a chunk is flushed by the first
    :meth:`write` or :meth:`flush_if_due` after it has been open that long.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        flush_interval_s: float = FLUSH_INTERVAL_S,
        chunk_size_bytes: int = CHUNK_SIZE_BYTES,
        compress: bool = True,
        overwrite: bool = False,
    ):
        if flush_interval_s <= 0:
            raise ValueError(f"flush_interval_s must be positive, got {flush_interval_s}")
        self.path = Path(path)
        if self.path.exists() and (not overwrite or not self.path.is_dir()):
            raise FileExistsError(f"bag {self.path} already exists; choose another path or remove it")
        if self.path.exists():
            for old in (*self.path.glob("*.mcap"), self.path / METADATA_FILE):
                old.unlink(missing_ok=True)
        self.path.mkdir(parents=True, exist_ok=True)
        self.mcap_name = f"{self.path.name}_0.mcap"
        self.flush_interval_s = flush_interval_s
        self._stream = (self.path / self.mcap_name).open("xb")
        self._file = McapBagFile(self._stream, chunk_size_bytes, compress)
        self._lock = threading.Lock()
        self._last_flush = time.monotonic()
        self.closed = False
        #: String pairs for ``metadata.yaml``'s ``custom_data`` (provenance, say), set before close.
        self.custom_data: dict[str, str] = {}

    @property
    def stats(self) -> BagStats:
        return self._file.stats

    @property
    def topics(self) -> dict[str, BagTopic]:
        return self._file.topics

    def add_topic(self, topic: BagTopic) -> None:
        with self._lock:
            self._check_open()
            self._file.add_topic(topic)

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        with self._lock:
            self._check_open()
            self._file.write(topic, log_time_ns, data, publish_time_ns)
            self._flush_if_due_locked()

    def flush_if_due(self) -> None:
        """Flush if the open chunk is older than the flush interval (call from a timer)."""
        with self._lock:
            if not self.closed:
                self._flush_if_due_locked()

    def _flush_if_due_locked(self) -> None:
        now = time.monotonic()
        if now - self._last_flush >= self.flush_interval_s:
            self._file.flush()
            self._last_flush = now

    def close(self) -> Path:
        """Finish the MCAP file and write ``metadata.yaml``; the bag is then complete."""
        with self._lock:
            if self.closed:
                return self.path
            self.closed = True
            meta = bag_metadata(
                self._file.topics.values(), self._file.stats, self.mcap_name, self.custom_data
            )
            text = _dump(meta)
            self._file.finish(text)
            self._stream.close()
            atomic_write_text(self.path / METADATA_FILE, text)
        return self.path

    def _check_open(self) -> None:
        if self.closed:
            raise ValueError(f"bag {self.path} is closed")

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class BagMessage:
    """One message as stored: topic, type, log time and the CDR bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


@dataclass(frozen=True)
class BagInfo:
    """What ``metadata.yaml`` says about a bag."""

    path: Path
    topics: tuple[BagTopic, ...]
    counts: dict[str, int]
    start_ns: int
    duration_ns: int
    message_count: int


def _open_reader(path: str | Path) -> Reader:
    path = Path(path)
    if not (path / METADATA_FILE).is_file():
        hint = " (an interrupted recording? run `dosoc bag recover`)" if any(path.glob("*.mcap")) else ""
        raise FileFormatError(f"bag {path}: no {METADATA_FILE}{hint}")
    try:
        reader = Reader(path)
        reader.open()
    except (ReaderError, OSError, McapError) as exc:
        raise FileFormatError(f"bag {path}: cannot read ({exc})") from exc
    return reader


def _topic_of(connection) -> BagTopic:
    return BagTopic(
        connection.topic,
        connection.msgtype,
        connection.msgdef.data,
        connection.digest,
        tuple(connection.ext.offered_qos_profiles),
        connection.ext.serialization_format,
    )


def bag_info(path: str | Path) -> BagInfo:
    """Topics (with QoS), counts and time span of a bag."""
    reader = _open_reader(path)
    try:
        topics = tuple(_topic_of(c) for c in reader.connections)
        counts = {c.topic: c.msgcount for c in reader.connections}
        return BagInfo(Path(path), topics, counts, reader.start_time, reader.duration, reader.message_count)
    finally:
        reader.close()


def read_messages(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """Messages of a bag (optionally of some topics only) in log-time order."""
    reader = _open_reader(path)
    try:
        wanted = None if topics is None else set(topics)
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not connections:
            return
        try:
            for conn, log_time_ns, data in reader.messages(connections=connections):
                yield BagMessage(conn.topic, conn.msgtype, log_time_ns, bytes(data))
        except (ReaderError, McapError) as exc:
            raise FileFormatError(f"bag {path}: cannot read messages ({exc})") from exc
    finally:
        reader.close()


def deserialize(message: BagMessage):
    """The message as a ``rosbags`` object (fields as attributes, arrays as numpy)."""
    return typestore().deserialize_cdr(message.data, message.msgtype)


def serialize(msg, msgtype: str) -> bytes:
    """CDR bytes of a ``rosbags`` message object."""
    return bytes(typestore().serialize_cdr(msg, msgtype))


def starts_with_header(msgtype: str) -> bool:
    """Whether the type's first field is a ``std_msgs/msg/Header`` (so its CDR opens with the stamp)."""
    try:
        fields = typestore().fielddefs[msgtype][1]
    except KeyError:
        return False
    return bool(fields) and fields[0][1][1] == "std_msgs/msg/Header"


def header_stamp_ns(data: bytes) -> int:
    """The header stamp of a CDR message whose first field is a Header, without deserialising it.

    CDR opens with a 4-byte encapsulation (second byte odd: little endian), then the
    stamp's int32 seconds and uint32 nanoseconds.
    """
    if len(data) < 12:
        raise FileFormatError(f"a {len(data)}-byte message is too short to hold a header stamp")
    sec, nanosec = struct.unpack_from("<iI" if data[1] & 1 else ">iI", data, 4)
    return sec * NS_PER_S + nanosec


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover_bag` found and kept."""

    path: Path
    was_complete: bool
    chunks: int
    messages: int
    counts: dict[str, int]
    last_log_time_ns: int | None
    dropped_bytes: int
    stop_reason: str


def _mcap_file(path: Path) -> Path:
    files = sorted(path.glob("*.mcap"))
    if len(files) != 1:
        raise FileFormatError(f"bag {path}: expected exactly one .mcap file, found {len(files)}")
    return files[0]


def _topic_from_records(channel: Channel, schema: Schema | None) -> BagTopic:
    if schema is None:
        raise FileFormatError(f"channel {channel.topic}: its schema was not recovered")
    qos = parse_qos(channel.metadata.get("offered_qos_profiles", ""))
    return BagTopic(
        channel.topic,
        schema.name,
        schema.data.decode(),
        channel.metadata.get("topic_type_hash", ""),
        tuple(qos),
        channel.message_encoding,
    )


class _Salvage:
    """Copies every complete chunk of a (possibly truncated) MCAP stream into a new file."""

    def __init__(self, out: McapBagFile):
        self.out = out
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, BagTopic] = {}
        self.chunks = 0
        self.complete = False
        self.good_offset = 0
        self.stop_reason = "end of file"

    def run(self, handle: BinaryIO) -> None:
        reader = StreamReader(handle, emit_chunks=True, validate_crcs=True)
        try:
            for record in reader.records:
                self._take(record)
                self.good_offset = handle.tell()
        except (EndOfFile, struct.error):
            self.stop_reason = "the file ends inside a record (truncated)"
        except (McapError, ValueError) as exc:
            self.stop_reason = f"damaged record ({type(exc).__name__}: {exc})"

    def _take(self, record) -> None:
        if isinstance(record, Chunk):
            for inner in breakup_chunk(record, validate_crc=True):
                self._take(inner)
            self.chunks += 1
        elif isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel) and record.id not in self.channels:
            topic = _topic_from_records(record, self.schemas.get(record.schema_id))
            self.channels[record.id] = topic
            self.out.add_topic(topic)
        elif isinstance(record, Message) and record.channel_id in self.channels:
            self.out.write(
                self.channels[record.channel_id].name, record.log_time, record.data, record.publish_time
            )
        elif isinstance(record, Footer):
            self.complete = True


def recover_bag(path: str | Path) -> RecoveryReport:
    """Make a bag whose recorder was killed readable again.

    Keeps every message of every complete, CRC-valid chunk; rewrites the MCAP file and
    ``metadata.yaml`` atomically. A bag that is already complete is left as it is, except
    that a missing ``metadata.yaml`` is regenerated.
    """
    path = Path(path)
    if not path.is_dir():
        raise FileFormatError(f"bag {path}: not a directory")
    source = _mcap_file(path)
    name = source.name
    fd, tmp = tempfile.mkstemp(dir=path, prefix=f".{name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as out_stream, source.open("rb") as handle:
            out = McapBagFile(out_stream)
            salvage = _Salvage(out)
            salvage.run(handle)
            size = os.fstat(handle.fileno()).st_size
            text = _dump(bag_metadata(out.topics.values(), out.stats, name))
            out.finish(text)
            out_stream.flush()
            os.fsync(out_stream.fileno())
        complete = salvage.complete and (path / METADATA_FILE).is_file()
        if complete:
            Path(tmp).unlink()
        else:
            os.replace(tmp, path / name)
            atomic_write_text(path / METADATA_FILE, text)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return RecoveryReport(
        path,
        complete,
        salvage.chunks,
        out.stats.message_count,
        dict(out.stats.counts),
        out.stats.end_ns,
        0 if salvage.complete else size - salvage.good_offset,
        "complete" if salvage.complete else salvage.stop_reason,
    )
